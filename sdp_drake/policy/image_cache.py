"""Resized camera frames of a demo file, kept on disk and memory-mapped by training.

Training samples any tick of any episode, so it needs every frame at hand; held in memory,
the frames of the full recipe (~400,000 ticks, two 96 x 96 cameras) need ~20 GB, nearly all a
24 GB machine has. The cache holds them resized once, as uint8 ``.npy`` files
beside the demo file (``FILE.hdf5.cache/``), and :func:`cached_frames` maps them read-only:
the pages live in the OS page cache, which two trainings on the same data share and which is
dropped under pressure instead of killing the run. The frames are exactly those that
:func:`sdp_drake.policy.data.resize_image` gives (a test compares them), so a run does not
change with the cache; later loads also skip decoding the images in the HDF5 file.

A cache names the file's size and modification time it was made from and is rebuilt when
either changes (a re-collected file). Where the folder is read-only, None says: load as before.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

CACHE_SUFFIX = ".cache"
FORMAT = 1  # bump when the layout below changes: older caches are then rebuilt

Frames = dict[str, dict[str, np.ndarray]]  # demo key -> camera key -> (T, S, S, 3) uint8


def cache_dir(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    return p.with_name(p.name + CACHE_SUFFIX)


def _source_stamp(path: Path) -> dict[str, int]:
    st = path.stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _index_name(cameras: Sequence[str], size: int) -> str:
    return f"index_{'-'.join(cameras)}_{size}.json"


def _read_index(folder: Path, name: str, stamp: dict[str, int]) -> dict | None:
    try:
        index = json.loads((folder / name).read_text())
    except (OSError, ValueError):
        return None
    return index if index.get("format") == FORMAT and index.get("source") == stamp else None


def _mapped(folder: Path, index: dict) -> Frames:
    arrays = {cam: np.load(folder / file, mmap_mode="r") for cam, file in index["arrays"].items()}
    return {key: {cam: a[start:start + length] for cam, a in arrays.items()}
            for key, start, length in index["demos"]}


def cached_frames(path: str | os.PathLike[str], cameras: Sequence[str], size: int,
                  demo_frames: Callable[[], Iterator[tuple[str, dict[str, np.ndarray]]]],
                  lengths: dict[str, int]) -> Frames | None:
    """Every demo's frames of ``cameras`` at ``size``, memory-mapped from the cache of ``path``,
    building it first if it is missing or stale: ``demo_frames()`` yields ``(demo key, {camera:
    resized frames})`` in file order and ``lengths`` gives each demo's tick count. None where
    the cache cannot be written (the caller keeps the frames in memory instead)."""
    path = Path(path)
    folder, name, stamp = cache_dir(path), _index_name(cameras, size), _source_stamp(path)
    index = _read_index(folder, name, stamp)
    if index is not None:
        return _mapped(folder, index)
    try:
        if folder.exists() and not any(_read_index(folder, n.name, stamp) for n in folder.glob("index_*.json")):
            shutil.rmtree(folder)  # made from an older version of the file
        folder.mkdir(exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".building-", dir=folder))
    except OSError:
        return None
    try:
        total = sum(lengths.values())
        files = {cam: f"{cam}_{size}.npy" for cam in cameras}
        out = {cam: np.lib.format.open_memmap(staging / files[cam], "w+", np.uint8, (total, size, size, 3))
               for cam in cameras}
        demos, start = [], 0
        for key, frames in demo_frames():
            n = lengths[key]
            for cam in cameras:
                out[cam][start:start + n] = frames[cam]
            demos.append((key, start, n))
            start += n
        for a in out.values():
            a.flush()
        del out
        index = {"format": FORMAT, "source": stamp, "arrays": files, "demos": demos}
        (staging / name).write_text(json.dumps(index))
        for file in files.values():  # arrays first, index last: an index names only whole arrays
            os.replace(staging / file, folder / file)
        os.replace(staging / name, folder / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return _mapped(folder, index)
