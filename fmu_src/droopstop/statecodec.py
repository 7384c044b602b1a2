"""Serialised simulation states as data: JSON with base64 float arrays and a SHA-256 checksum.

Format (bytes)::

    b"DROOPSTOP-STATE 1\\n" + sha256(body).hexdigest() + b"\\n" + body      (body = UTF-8 JSON)

Arrays are encoded as {"__array__": "<f8"|"<i8", "shape": [...], "b64": "..."}; nothing else but JSON
scalars, lists and dicts is accepted.  Decoding never evaluates code (no pickle); any corruption,
wrong header, checksum mismatch, unknown dtype, bad shape or oversized input raises
:class:`StateError` with the reason.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json

import numpy as np

__all__ = ["StateError", "encode_state", "decode_state", "MAGIC", "MAX_BYTES"]

MAGIC = b"DROOPSTOP-STATE 1\n"
MAX_BYTES = 64 * 1024 * 1024
_DTYPES = {"<f8": np.float64, "<i8": np.int64}


class StateError(ValueError):
    """A serialised state that cannot be trusted or does not fit."""


def _encode(obj):
    if isinstance(obj, np.ndarray):
        dt = np.dtype(obj.dtype)
        key = "<f8" if dt.kind == "f" else "<i8" if dt.kind in "iub" else None
        if key is None:
            raise TypeError(f"cannot serialise array of dtype {dt}")
        arr = np.ascontiguousarray(obj, dtype=_DTYPES[key])
        return {"__array__": key, "shape": list(arr.shape), "b64": base64.b64encode(arr.tobytes()).decode("ascii")}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"cannot serialise {type(obj).__name__}")


def _decode_array(d):
    key = d.get("__array__")
    if key not in _DTYPES:
        raise StateError(f"unknown array dtype {key!r}; allowed: {sorted(_DTYPES)}")
    shape = d.get("shape")
    if not (isinstance(shape, list) and all(isinstance(s, int) and 0 <= s <= 10**7 for s in shape)):
        raise StateError(f"bad array shape {shape!r}")
    try:
        raw = base64.b64decode(d.get("b64", ""), validate=True)
    except (binascii.Error, ValueError, TypeError) as exc:
        raise StateError(f"bad array data: {exc}") from None
    n = int(np.prod(shape)) if shape else 1
    if len(raw) != 8 * n:
        raise StateError(f"array data has {len(raw)} bytes, shape {shape} needs {8 * n}")
    return np.frombuffer(raw, dtype=_DTYPES[key]).reshape(shape).copy()


def _hook(d):
    if "__array__" in d:
        return _decode_array(d)
    return d


def encode_state(state: dict) -> bytes:
    """Bytes of a state dict (JSON-compatible values and numpy arrays).  NaN/inf are allowed in floats."""
    body = json.dumps(state, default=_encode, sort_keys=True, allow_nan=True).encode("utf-8")
    return MAGIC + hashlib.sha256(body).hexdigest().encode("ascii") + b"\n" + body


def decode_state(data) -> dict:
    """State dict from :func:`encode_state` bytes; raises :class:`StateError` on anything untrusted."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise StateError(f"state must be bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) > MAX_BYTES:
        raise StateError(f"state of {len(data)} bytes exceeds the {MAX_BYTES}-byte limit")
    if not data.startswith(MAGIC):
        raise StateError("not a droopstop state (bad header)")
    rest = data[len(MAGIC) :]
    digest, sep, body = rest[:64], rest[64:65], rest[65:]
    if sep != b"\n" or hashlib.sha256(body).hexdigest().encode("ascii") != digest:
        raise StateError("checksum mismatch (corrupted state)")
    try:
        obj = json.loads(body.decode("utf-8"), object_hook=_hook, parse_constant=lambda c: float(c))
    except StateError:
        raise
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise StateError(f"unreadable state: {type(exc).__name__}: {exc}") from None
    if not isinstance(obj, dict):
        raise StateError(f"state must be a JSON object, got {type(obj).__name__}")
    return obj
