"""Published numbers from Keller (1997), as printed (imperial, percent, microstrain).

``thesis_tables.json`` is a verbatim copy of the project's reference tables so that the package and
its tests do not depend on files outside the repository.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

__all__ = ["thesis_tables"]


# read at import (an FMU host may delete the folder this package was imported from)
_TEXT = resources.files(__package__).joinpath("thesis_tables.json").read_text()


@lru_cache(maxsize=1)
def thesis_tables() -> dict:
    """The thesis tables (Table 3-1 to 3-4, published drop-test peaks, H-46 notes) as a dict."""
    return json.loads(_TEXT)
