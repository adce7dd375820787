"""The finished jobs of a long run, kept on disk as they finish, so that a run killed part-way
(a session ending, Ctrl-C) goes on with the jobs it had not finished.

A :class:`JobJournal` is a folder, ``OUT/.jobs/``: ``key.json`` names what the run is (its
job list and whatever else decides the results, such as the weights' hash), and each finished
job's result is one pickle, written to a temporary name and renamed, so a file there is
whole. Opening it again with another key is refused: the results of two runs never mix.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
from pathlib import Path
from typing import Any

FOLDER = ".jobs"


class JobJournal:
    """The journal of the run ``key`` in ``out``; see the module docstring."""

    def __init__(self, out: str | Path, key: str) -> None:
        self.folder = Path(out) / FOLDER
        self.key = hashlib.sha256(key.encode()).hexdigest()

    def open(self) -> dict[int, Any]:
        """Start the journal, or open the one there (ValueError if it is another run's); returns
        the results it holds by job index."""
        key_file = self.folder / "key.json"
        if key_file.exists():
            if json.loads(key_file.read_text())["key"] != self.key:
                raise ValueError(f"{self.folder.parent} was started with other options or weights; "
                                 "resume it with the same command, or use another --out")
        else:
            self.folder.mkdir(parents=True, exist_ok=True)
            key_file.write_text(json.dumps({"key": self.key}) + "\n")
        done = {}
        for path in self.folder.glob("job_*.pkl"):
            with open(path, "rb") as f:
                done[int(path.stem[4:])] = pickle.load(f)
        return done

    def record(self, index: int, result: Any) -> None:
        """Keep job ``index``'s result."""
        path = self.folder / f"job_{index:06d}.pkl"
        tmp = path.with_suffix(".tmp")
        with open(tmp, "wb") as f:
            pickle.dump(result, f)
        os.replace(tmp, path)

    def remove(self) -> None:
        """The run is complete: its results are written elsewhere."""
        shutil.rmtree(self.folder, ignore_errors=True)
