"""Shipped checkpoints by name: ``--checkpoint sdp_default`` is ``checkpoints/sdp_default.safetensors``
of the installed ``sdp_drake.models`` package, so that a name works after a non-editable install
too (the package data ships every ``*.safetensors`` there, whatever ships next)."""

from __future__ import annotations

from pathlib import Path

import sdp_drake.models

SUFFIX = ".safetensors"


def shipped_checkpoints() -> dict[str, Path]:
    """Name -> file of every checkpoint shipped in the installed package, names sorted."""
    folder = Path(sdp_drake.models.__file__).resolve().parent / "checkpoints"  # read at call time: tests move it
    return {p.name[: -len(SUFFIX)]: p for p in sorted(folder.glob(f"*{SUFFIX}"))}


def resolve_checkpoint(value: str | Path) -> Path:
    """The policy file ``value`` names: an existing file as it is, else a shipped name (an
    existing file wins over a name). FileNotFoundError, one line listing the shipped names, otherwise."""
    path = Path(value)
    if path.is_file():
        return path
    shipped = shipped_checkpoints()
    if str(value) in shipped:
        return shipped[str(value)]
    raise FileNotFoundError(f"checkpoint {value} does not exist: give a policy {SUFFIX} file or a shipped name "
                            f"({', '.join(shipped) or 'none shipped in this install'})")
