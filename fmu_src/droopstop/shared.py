"""Operators shared by identical units in one process (the blades of a rotor, the cases of an
envelope on one worker).

Every operator of a unit -- the phases of a rotor-speed level, their output operators, the Newmark
step operators, their powers and stacked blocks, the compiled step's plans -- is a deterministic
function of the unit's parameters and of its key (phase key, step, block length).  Units with the
same parameters (but for their azimuth) therefore look an operator up here before building it, and
put what they build here.  Each unit keeps its own small least-recently-used tables, whose hits
and misses decide its step paths exactly as before: only the building is saved, never a decision
changed, so a blade's numbers do not depend on what ran before it in the process (tested, bit for
bit).
"""

from __future__ import annotations

from collections import OrderedDict

__all__ = ["Store", "store_for", "clear", "lookup"]

#: entries per table of one store, and stores per process (oldest dropped first)
TABLE_SIZE = 1024
STORES = 4
#: False: every unit builds its own operators (for tests and measurements)
ENABLED = True


class Store:
    """Tables of shared operators, each first-in first-out beyond :data:`TABLE_SIZE` entries."""

    def __init__(self):
        self.tables: dict = {}
        self.hits = 0

    def get(self, table: str, key):
        value = self.tables.get(table, {}).get(key)
        if value is not None:
            self.hits += 1
        return value

    def put(self, table: str, key, value):
        t = self.tables.setdefault(table, OrderedDict())
        t[key] = value
        if len(t) > TABLE_SIZE:
            t.popitem(last=False)
        return value


_STORES: OrderedDict = OrderedDict()


def lookup(store: Store | None, table: str, key, build):
    """The operator ``key`` of ``table``: the one an identical unit put into ``store``, else
    ``build()``, put there for the next ones (``store`` None: sharing is off, it is built)."""
    if store is None:
        return build()
    value = store.get(table, key)
    if value is None:
        value = store.put(table, key, build())
    return value


def store_for(fingerprint) -> Store | None:
    """The store of the units with this fingerprint (a hashable of their parameters); None when
    sharing is off (:data:`ENABLED`)."""
    if not ENABLED:
        return None
    s = _STORES.get(fingerprint)
    if s is None:
        s = _STORES[fingerprint] = Store()
        if len(_STORES) > STORES:
            _STORES.popitem(last=False)
    return s


def clear() -> None:
    """Drop every store (the next units build their operators again)."""
    _STORES.clear()
