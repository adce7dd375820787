"""Names of the LIBERO layout that every reader shares: the ``demo_*`` keys in order, and HDF5
attributes as plain Python values."""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np


def demo_index(key: str) -> int:
    try:
        return int(key.split("_", 1)[1])
    except (IndexError, ValueError):
        return -1


def demo_keys(f: h5py.File) -> list[str]:
    """``demo_*`` keys of ``f["data"]`` in numeric order (demo_2 before demo_10)."""
    return sorted((k for k in f["data"] if k.startswith("demo_")), key=demo_index)


def py_value(value: Any) -> Any:
    """An HDF5 attribute as plain Python: bytes decoded, numpy scalars unwrapped."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value
