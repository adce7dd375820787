"""What produced a results file: the checkpoint's sha256 and training step, the command line, and
the versions of sdp-drake, drake and torch. ``sdp-drake eval`` and ``sdp-drake sim`` store it as
their results' ``provenance`` entry, so that a number can be traced to the exact weights and code."""

from __future__ import annotations

import hashlib
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from sdp_drake.policy.checkpoint import read_metadata

PACKAGES: tuple[str, ...] = ("sdp-drake", "drake", "torch")


def project_relative(path: str | Path | None) -> str | None:
    """``path`` relative to the working directory (the project root, where commands run) when it
    lies below it, so that results name no absolute path of the machine; otherwise as given."""
    if path is None:
        return None
    p = Path(path)
    if not p.is_absolute():
        return str(path)
    try:
        return p.relative_to(Path.cwd()).as_posix()
    except ValueError:
        return str(path)


def file_sha256(path: str | Path) -> str:
    """The hex sha256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def package_versions() -> dict[str, str | None]:
    """The installed version of each of PACKAGES (None where it is not installed)."""
    out: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def provenance(checkpoint: str | Path | None) -> dict[str, Any]:
    """The ``provenance`` entry of a results file. ``checkpoint`` is a policy file (its sha256
    and the step of its metadata are recorded) or something else that names the policy
    ("expert", a callable's MODULE:FUNCTION; sha256 and step are then None)."""

    entry: dict[str, Any] = {"checkpoint_sha256": None, "checkpoint_step": None,
                             "command": [Path(sys.argv[0]).name, *sys.argv[1:]],  # the program, not where it lives
                             "versions": package_versions()}
    if checkpoint is not None and Path(checkpoint).is_file():
        entry["checkpoint_sha256"] = file_sha256(checkpoint)
        entry["checkpoint_step"] = int(read_metadata(checkpoint).get("step", 0))
    return entry
