"""State files: demonstrations without images, packed small enough to commit.

``sdp-drake collect --images none`` records no camera frame. Each tick keeps what rendering and
training need (LIBERO's and robomimic's pattern: states in the file, observations generated from
them again by ``sdp-drake render``, :mod:`sdp_drake.systems.render`). While a collection runs,
its episodes are shards as any :class:`~sdp_drake.demos.DemoWriter`'s; consolidation packs them
into one file whose per-tick arrays are concatenated over episodes (Diffusion Policy's replay
buffer layout), because HDF5 spends about 27 kB of headers on each episode's group of datasets,
more than a 2 s start scene's data::

    data                      attrs as a LIBERO file's (env_name, problem_info, env_args, ...)
                                    + layout = STATE_LAYOUT, num_demos, total, block_columns
        episode_ends   (N,)   int64, the cumulative tick count after each episode
        actions        (ΣT, 7)      float64, the recorded actions
        render_positions (ΣT, nq)   float64, the plant positions each tick's frames render from
                                    (sampled before that instant's plant update, as the cameras are),
                                    rounded to RENDER_MANTISSA_BITS
        rewards, dones, skills, forced_skills (ΣT,)  as in a LIBERO file (forced_skills -1: none)
        obs/joint_states (ΣT, 6), obs/gripper_states (ΣT, 2)  float32, at the recorded tick
        init_states    (N, S)  float64, each episode's full first state (positions and velocities)
        episodes       ()     JSON text (gzip): per episode its task, seed, language_instruction,
                                    named_blocks and scene (its scenario: colours, objects, cameras, light)

Every dataset is byte-shuffled and gzipped. An array of two dimensions is stored transposed, time
last (layout 2): one column's run of slowly changing values then compresses together, a fifth
smaller than row by row (docs/decisions.md#demonstrations-are-kept-as-states). Layout 1 files,
row by row, read as they are; ``pack_file`` rewrites one in layout 2 with the same values.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from sdp_drake.demo_layout import demo_keys, py_value

STATE_LAYOUT = "sdp_drake-states-2"
_ROW_MAJOR_LAYOUT = "sdp_drake-states-1"  # read as well: the same arrays, 2-D ones not transposed
_READABLE_LAYOUTS = (STATE_LAYOUT, _ROW_MAJOR_LAYOUT)
# per-tick arrays of an episode: its group's dataset name -> the packed file's
PER_TICK: tuple[str, ...] = ("actions", "render_positions", "rewards", "dones", "skills", "forced_skills",
                             "obs/joint_states", "obs/gripper_states")
EPISODE_ATTRS: tuple[str, ...] = ("task", "seed", "language_instruction", "named_blocks", "scene")
_GZIP_LEVEL = 4
# Mantissa bits kept of the render positions (of float64's 52): a relative error of 1e-12, which
# changed no frame of 2,232 rendered (30 bits changed 6), at 70% of the exact values' size: the
# noisy low bits of a double are most of a file (docs/decisions.md#state-files).
RENDER_MANTISSA_BITS = 40


class StateFileError(ValueError):
    """A file that is not a readable state file; the message names the file."""


@dataclass
class StateDemo:
    """One episode of a state file."""

    index: int
    arrays: dict[str, np.ndarray]  # PER_TICK name -> (T, ...) (forced_skills absent where none)
    init_state: np.ndarray  # (S,)
    attrs: dict[str, Any]  # EPISODE_ATTRS that it has

    @property
    def num_samples(self) -> int:
        return int(self.arrays["actions"].shape[0])


def is_state_group(group: h5py.Group) -> bool:
    """Whether a ``data/demo_i`` group (a shard's) was recorded without images."""
    return "render_positions" in group


def is_state_file(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a packed state file (False for a LIBERO file, or an unreadable one)."""
    try:
        with h5py.File(path, "r") as f:
            return "data" in f and f["data"].attrs.get("layout") in _READABLE_LAYOUTS
    except OSError:
        return False


def round_mantissa(values: np.ndarray, bits: int = RENDER_MANTISSA_BITS) -> np.ndarray:
    """``values`` (float64) rounded to the nearest number with ``bits`` mantissa bits."""
    if not 0 < bits <= 52:
        raise ValueError(f"bits must be in 1..52, got {bits}")
    raw = np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)
    drop = np.uint64(52 - bits)
    if drop == 0:
        return raw.view(np.float64).copy()
    half, mask = np.uint64(1) << (drop - np.uint64(1)), ~((np.uint64(1) << drop) - np.uint64(1))
    return ((raw + half) & mask).view(np.float64)


def _dataset(group: h5py.Group, name: str, data: np.ndarray) -> None:
    if data.ndim == 2:  # time last: each column's run compresses together
        data = np.ascontiguousarray(data.T)
        chunks = None if data.size == 0 else (data.shape[0], min(data.shape[1], 65536))
    else:
        chunks = None if data.size == 0 else (min(len(data), 8192), *data.shape[1:]) if data.ndim else None
    group.create_dataset(name, data=data, chunks=chunks, compression="gzip" if chunks else None,
                         compression_opts=_GZIP_LEVEL if chunks else None, shuffle=bool(chunks))


def demo_from_group(index: int, group: h5py.Group) -> StateDemo:
    """The state episode of a ``data/demo_i`` group (a shard's, or an unpacked file's)."""
    arrays = {name: group[name][()] for name in PER_TICK if name in group}
    attrs = {k: py_value(group.attrs[k]) for k in EPISODE_ATTRS if k in group.attrs}
    return StateDemo(index, arrays, np.asarray(group.attrs["init_state"]), attrs)


def write_packed(dst: h5py.File, data_attrs: dict[str, Any], demos: list[StateDemo]) -> None:
    """Pack the state episodes ``demos`` (in order) into the empty file ``dst`` with the file
    attrs ``data_attrs``."""
    data = dst.create_group("data")
    for key, value in data_attrs.items():
        data.attrs[key] = value
    data.attrs["layout"] = STATE_LAYOUT
    lengths = [d.num_samples for d in demos]
    data.attrs["num_demos"] = len(demos)
    data.attrs["total"] = int(sum(lengths))
    _dataset(data, "episode_ends", np.cumsum(lengths, dtype=np.int64))
    for name in PER_TICK:
        if name == "forced_skills":
            if not any(name in d.arrays for d in demos):
                continue
            parts = [d.arrays.get(name, np.full(n, -1, np.int64)) for d, n in zip(demos, lengths)]
        else:
            parts = [d.arrays[name] for d in demos]
        widths = {p.shape[1:] for p in parts}
        if len(widths) > 1:
            raise StateFileError(f"episodes of one state file must share {name}'s width, got {sorted(widths)}")
        joined = np.concatenate(parts) if parts else np.zeros((0,))
        _dataset(data, name, round_mantissa(joined) if name == "render_positions" else joined)
    init = [d.init_state for d in demos]
    _dataset(data, "init_states", np.stack(init) if init else np.zeros((0, 0)))
    text = np.frombuffer(json.dumps([d.attrs for d in demos]).encode(), dtype=np.uint8)
    _dataset(data, "episodes", text)


def _open(path: str | os.PathLike[str]) -> h5py.File:
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise StateFileError(f"{path}: no such file") from None
    except OSError as exc:
        raise StateFileError(f"{path}: not a readable HDF5 file (truncated or damaged?): {exc}") from None
    if "data" not in f or f["data"].attrs.get("layout") not in _READABLE_LAYOUTS:
        f.close()
        raise StateFileError(f"{path}: not a state file (collected with `sdp-drake collect --images none`)")
    return f


def state_file_attrs(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``data`` attrs of a state file, ``problem_info``, ``env_args`` and ``block_columns``
    decoded from JSON."""
    with _open(path) as f:
        attrs = {k: py_value(v) for k, v in f["data"].attrs.items()}
    for key in ("problem_info", "env_args", "block_columns"):
        if isinstance(attrs.get(key), str):
            attrs[key] = json.loads(attrs[key])
    return attrs


def read_state_demos(path: str | os.PathLike[str]) -> Iterator[StateDemo]:
    """The episodes of the state file ``path`` in order; StateFileError names a bad file."""
    with _open(path) as f:
        data = f["data"]
        try:
            ends = data["episode_ends"][()]
            episodes = json.loads(data["episodes"][()].tobytes().decode())
            transposed = data.attrs["layout"] == STATE_LAYOUT
            arrays = {name: _read(data[name], transposed) for name in PER_TICK if name in data}
            init = _read(data["init_states"], transposed)
        except (KeyError, OSError, ValueError) as exc:
            raise StateFileError(f"{path}: a damaged state file: {exc}") from None
    if len(episodes) != len(ends) or len(init) != len(ends):
        raise StateFileError(f"{path}: a damaged state file ({len(ends)} episode ends, {len(episodes)} episodes)")
    starts = np.r_[0, ends[:-1]] if len(ends) else np.zeros(0, np.int64)
    for i, (a, b) in enumerate(zip(starts, ends)):
        per_tick = {name: arr[a:b] for name, arr in arrays.items()}
        if "forced_skills" in per_tick and not (per_tick["forced_skills"] >= 0).any():
            del per_tick["forced_skills"]
        yield StateDemo(i, per_tick, init[i], episodes[i])


def _read(dataset: h5py.Dataset, transposed: bool) -> np.ndarray:
    """A packed array as it was written: a 2-D one of a layout-2 file transposed back."""
    values = dataset[()]
    return np.ascontiguousarray(values.T) if transposed and values.ndim == 2 else values


def state_file_lengths(path: str | os.PathLike[str]) -> list[int]:
    """Each episode's tick count, reading only ``episode_ends``."""
    with _open(path) as f:
        ends = f["data"]["episode_ends"][()]
    return np.diff(np.r_[0, ends]).astype(int).tolist()


def pack_file(path: str | os.PathLike[str]) -> bool:
    """Write, in place, a state file packed as consolidation packs it today (either layout in,
    e.g. one group per episode, or positions rounded otherwise); False (nothing done) for a
    file of camera images."""
    path = Path(path)
    with h5py.File(path, "r") as src:
        attrs = dict(src["data"].attrs)
        if attrs.get("layout") in _READABLE_LAYOUTS:
            demos = list(read_state_demos(path))
        else:
            keys = demo_keys(src)
            if not keys or not is_state_group(src["data"][keys[0]]):
                return False
            demos = [demo_from_group(i, src["data"][k]) for i, k in enumerate(keys)]
    tmp = path.with_name(path.name + ".packing")
    with h5py.File(tmp, "w") as dst:
        write_packed(dst, attrs, demos)
    os.replace(tmp, path)
    return True
