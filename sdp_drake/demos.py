"""Demonstration files: one episode in memory, and HDF5 files in the LIBERO / robomimic layout.

The layout written (``i`` counts from 0, no zero padding, as in LIBERO)::

    data                        attrs env_name, problem_info (JSON, has language_instruction),
                                      env_args (JSON: robomimic's env metadata, see
                                      collection_options), num_demos, total (sum of num_samples)
                                      + ours: block_columns (JSON: each task block's colour
                                      and its xy / quaternion columns of states)
    data/demo_i                 attrs num_samples, init_state (S,),
                                      + ours: language_instruction, task, seed,
                                      named_blocks (JSON, when the instruction names blocks)
        actions        (T, 7)
        states         (T, S)   full simulator state
        robot_states   (T, 8)   concat(gripper_states, ee_pos, ee_ori)
        rewards        (T,)
        dones          (T,)     uint8
        skills         (T,)     int64, ours: ground-truth primitive skill id (sdp_drake.skills)
        obs/agentview_rgb    (T, H, W, 3) uint8, gzip, one chunk per frame
        obs/eye_in_hand_rgb  (T, H, W, 3) uint8, gzip, one chunk per frame
        obs/joint_states     (T, 6)
        obs/gripper_states   (T, 2)
        obs/ee_states        (T, 6)   concat(ee_pos, ee_ori)
        obs/ee_pos           (T, 3)
        obs/ee_ori           (T, 3)   rotation vector
    mask/TASK                   (N,) bytes: the demo keys of each task (robomimic's filter keys)

Crash safety of :class:`DemoWriter` (the file at ``path`` opens with h5py at every moment
after the writer is created, and holds every episode whose ``add`` returned):

- each episode is written to its own shard ``path + ".parts/demo_i.hdf5"``: first under a
  temporary name, flushed and fsynced, then ``os.replace``d to its final name, so a shard
  name only ever points at a complete file;
- ``path`` itself is a small index file whose ``data/demo_i`` are ``h5py.ExternalLink``s to
  the shards (relative, resolved next to the index, so the pair can be moved together). After
  every episode the whole index is rewritten to a temporary file inside the parts folder and
  ``os.replace``d onto ``path``. ``os.replace`` is atomic on POSIX, so a reader (or a crash)
  sees either the old index or the new one, never a torn one;
- on ``close`` (also on an exception such as ``KeyboardInterrupt``) the shards are copied into
  one self-contained file, again written to a temporary name and ``os.replace``d onto
  ``path``; only then is the parts folder removed. Killed during consolidation, ``path`` is
  still the valid linked index. :func:`consolidate` finishes that job for a file left linked;
- :meth:`DemoWriter.mark` records (``progress.json`` in the parts folder, fsynced and replaced
  like the rest) how far its caller got; ``DemoWriter(..., resume=True)`` on a killed writer's
  path keeps the shards up to the last mark and goes on from there.

Why shards rather than appending to one HDF5 file: HDF5 makes no promise that a file
killed mid-write opens again (its metadata cache is written lazily and the superblock can
point at unwritten structures); SWMR mode would help only for appending to existing
datasets, not for creating new groups. A file that is only ever replaced whole avoids that.
Temporary files live in the parts folder, so ``path``'s folder never holds half-written files.

Readers (:func:`num_demos`, :func:`read_demos`, which :func:`read_episode` and the policy's
training reader both use, :func:`demo_keys`) work on both the
consolidated file and the linked index, and on LIBERO files written by others.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator, Sequence
from dataclasses import MISSING, dataclass, fields
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from sdp_drake.demo_layout import demo_index, demo_keys, py_value
from sdp_drake.skills import NUM_SKILLS
from sdp_drake.state_files import demo_from_group, is_state_group, write_packed

# camera -> its key under obs/ (LIBERO's); the only place the file's names for the cameras appear
CAMERA_FILE_KEYS: dict[str, str] = {"static": "agentview_rgb", "wrist": "eye_in_hand_rgb"}
IMAGE_KEYS: tuple[str, ...] = tuple(CAMERA_FILE_KEYS.values())
# gzip level 4: most of level 9's size for a fraction of the time on rendered frames.
_GZIP_LEVEL = 4
_PARTS_SUFFIX = ".parts"

# Episode field -> required trailing shape (None: any length, checked elsewhere).
_FLOAT_FIELDS: dict[str, tuple[int | None, ...]] = {
    "actions": (7,),
    "joint_states": (6,),
    "gripper_states": (2,),
    "ee_pos": (3,),
    "ee_ori": (3,),
    "states": (None,),
    "rewards": (),
}


def _as_float(name: str, value: Any) -> np.ndarray:
    a = np.asarray(value)
    if a.dtype.kind == "f":
        return a
    if a.dtype.kind in "iub":
        return a.astype(np.float64)
    raise TypeError(f"Episode.{name} must be a real-valued array, got dtype {a.dtype}")


@dataclass
class Episode:
    """One demonstration, ``T`` steps. Arrays are validated and normalised on construction.

    Float arrays keep their float dtype (integer input becomes float64); ``skills`` becomes
    int64, ``dones`` uint8 (from 0/1 of any real dtype), images must already be uint8.
    """

    task: str
    instruction: str
    seed: int
    actions: np.ndarray  # (T, 7)
    skills: np.ndarray  # (T,) int64, ids in sdp_drake.skills order
    agentview_rgb: np.ndarray | None  # (T, H, W, 3) uint8, static camera; None in a state file
    eye_in_hand_rgb: np.ndarray | None  # (T, H, W, 3) uint8, wrist camera; None in a state file
    joint_states: np.ndarray  # (T, 6)
    gripper_states: np.ndarray  # (T, 2)
    ee_pos: np.ndarray  # (T, 3)
    ee_ori: np.ndarray  # (T, 3) rotation vector
    states: np.ndarray  # (T, S) full simulator state
    rewards: np.ndarray  # (T,)
    dones: np.ndarray  # (T,)
    init_state: np.ndarray  # (S,)
    # the task blocks the instruction names, in the order it names them (bodies); written so that
    # training need not parse colour words, which randomised scenes change
    named_blocks: tuple[str, ...] = ()
    # (T,) int64: the skill of each action the expert executed outside its plan (a skill
    # excursion, systems/excursions.py), -1 for the plan's; None: none were (all -1)
    forced_skills: np.ndarray | None = None
    # A state file's (no images): (T, nq) the plant positions each tick's frames render from
    # (sampled before that instant's plant update, as the cameras sample), and the episode's
    # scenario as JSON (colours, objects, camera poses, light); None where frames were rendered
    render_positions: np.ndarray | None = None
    scene: str | None = None

    def __post_init__(self) -> None:
        self.named_blocks = tuple(str(b) for b in self.named_blocks)
        for name in ("task", "instruction"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise TypeError(f"Episode.{name} must be a non-empty string")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise TypeError(f"Episode.seed must be an int, got {type(self.seed).__name__}")
        self.seed = int(self.seed)

        for name in _FLOAT_FIELDS:
            setattr(self, name, _as_float(name, getattr(self, name)))
        T = self.actions.shape[0] if self.actions.ndim >= 1 else 0
        if T < 1:
            raise ValueError(f"Episode.actions must have shape (T, 7) with T >= 1, got {self.actions.shape}")
        for name, trailing in _FLOAT_FIELDS.items():
            a = getattr(self, name)
            ok = a.ndim == 1 + len(trailing) and a.shape[0] == T and all(
                want is None or got == want for got, want in zip(a.shape[1:], trailing)
            )
            if not ok:
                want = ", ".join(["T"] + ["S" if w is None else str(w) for w in trailing])
                raise ValueError(f"Episode.{name} must have shape ({want}) with T={T}, got {a.shape}")

        skills = np.asarray(self.skills)
        if skills.dtype.kind not in "iu":
            raise TypeError(f"Episode.skills must be integer skill ids, got dtype {skills.dtype}")
        if skills.shape != (T,):
            raise ValueError(f"Episode.skills must have shape ({T},), got {skills.shape}")
        if skills.size and (skills.min() < 0 or skills.max() >= NUM_SKILLS):
            raise ValueError(f"Episode.skills must lie in [0, {NUM_SKILLS}), got {skills.min()}..{skills.max()}")
        self.skills = skills.astype(np.int64)
        if self.forced_skills is not None:
            forced = np.asarray(self.forced_skills)
            if forced.dtype.kind not in "iu" or forced.shape != (T,):
                raise ValueError(f"Episode.forced_skills must be ({T},) integer skill ids, got {forced.shape} {forced.dtype}")
            if not np.all((forced == -1) | (forced == self.skills)):
                raise ValueError("Episode.forced_skills must be -1 or the tick's own skill")
            self.forced_skills = forced.astype(np.int64)

        dones = np.asarray(self.dones)
        if dones.dtype.kind not in "iubf" or dones.shape != (T,) or not np.isin(dones, (0, 1)).all():
            raise ValueError(f"Episode.dones must be ({T},) of 0/1, got {dones.shape} {dones.dtype}")
        self.dones = dones.astype(np.uint8)

        stateful = [getattr(self, n) is None for n in IMAGE_KEYS] + [self.render_positions is not None,
                                                                      self.scene is not None]
        if any(stateful) and not all(stateful):
            raise ValueError("an Episode has both camera images, or neither and then render_positions and scene")
        if self.render_positions is not None:
            self.render_positions = _as_float("render_positions", self.render_positions)
            if self.render_positions.ndim != 2 or self.render_positions.shape[0] != T:
                raise ValueError(f"Episode.render_positions must have shape ({T}, nq), got {self.render_positions.shape}")
        for name in IMAGE_KEYS:
            if getattr(self, name) is None:
                continue
            img = np.asarray(getattr(self, name))
            if img.dtype != np.uint8:
                raise TypeError(f"Episode.{name} must be uint8, got {img.dtype}")
            if img.ndim != 4 or img.shape[0] != T or img.shape[3] != 3:
                raise ValueError(f"Episode.{name} must have shape ({T}, H, W, 3), got {img.shape}")
            setattr(self, name, img)

        self.init_state = _as_float("init_state", self.init_state)
        S = self.states.shape[1]
        # a rendered state file's states are the positions alone; init_state is still the full state
        if self.init_state.ndim != 1 or self.init_state.shape[0] < S:
            raise ValueError(
                f"Episode.init_state must have shape ({S},) like states' columns (or more), got {self.init_state.shape}"
            )

    @property
    def num_samples(self) -> int:
        return int(self.actions.shape[0])


EPISODE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Episode))
REQUIRED_EPISODE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Episode) if f.default is MISSING)


def _write_state_demo(group: h5py.Group, ep: Episode) -> None:
    """A state file's episode, as a shard: what rendering and training need, no images. Not
    compressed: consolidation packs and compresses the shards (sdp_drake.state_files)."""
    assert ep.render_positions is not None and ep.scene is not None
    for name, data in (("actions", ep.actions), ("render_positions", ep.render_positions), ("rewards", ep.rewards),
                       ("dones", ep.dones), ("skills", ep.skills)):
        group.create_dataset(name, data=data)
    if ep.forced_skills is not None:
        group.create_dataset("forced_skills", data=ep.forced_skills)
    # float32, as training reads them: the float64 noise of the mantissa is most of a file's size
    obs = group.create_group("obs")
    obs.create_dataset("joint_states", data=ep.joint_states.astype(np.float32))
    obs.create_dataset("gripper_states", data=ep.gripper_states.astype(np.float32))
    group.attrs["scene"] = ep.scene


def _write_demo(group: h5py.Group, ep: Episode) -> None:
    """Write one episode's datasets and attrs into ``group`` (a ``data/demo_i``)."""
    _write_attrs(group, ep)
    if ep.render_positions is not None:
        _write_state_demo(group, ep)
        return
    group.create_dataset("actions", data=ep.actions)
    group.create_dataset("states", data=ep.states)
    group.create_dataset("robot_states", data=np.concatenate([ep.gripper_states, ep.ee_pos, ep.ee_ori], axis=1))
    group.create_dataset("rewards", data=ep.rewards)
    group.create_dataset("dones", data=ep.dones)
    group.create_dataset("skills", data=ep.skills)
    if ep.forced_skills is not None:
        group.create_dataset("forced_skills", data=ep.forced_skills)
    obs = group.create_group("obs")
    for name in IMAGE_KEYS:
        img = getattr(ep, name)
        obs.create_dataset(
            name, data=img, chunks=(1, *img.shape[1:]), compression="gzip", compression_opts=_GZIP_LEVEL
        )
    obs.create_dataset("joint_states", data=ep.joint_states)
    obs.create_dataset("gripper_states", data=ep.gripper_states)
    obs.create_dataset("ee_states", data=np.concatenate([ep.ee_pos, ep.ee_ori], axis=1))
    obs.create_dataset("ee_pos", data=ep.ee_pos)
    obs.create_dataset("ee_ori", data=ep.ee_ori)


def _write_attrs(group: h5py.Group, ep: Episode) -> None:
    group.attrs["num_samples"] = ep.num_samples
    group.attrs["init_state"] = ep.init_state
    group.attrs["language_instruction"] = ep.instruction
    group.attrs["task"] = ep.task
    group.attrs["seed"] = ep.seed
    if ep.named_blocks:
        group.attrs["named_blocks"] = json.dumps(list(ep.named_blocks))


def _fsync(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def _json_attr(value: dict[str, Any] | str, what: str) -> dict[str, Any]:
    if isinstance(value, str):
        value = json.loads(value)
    if not isinstance(value, dict):
        raise TypeError(f"{what} must be a dict (or its JSON), got {type(value).__name__}")
    return dict(value)


_PROGRESS = "progress.json"


def parts_dir(path: str | os.PathLike[str]) -> Path:
    """The sibling folder holding the shards of a file being written."""
    p = Path(path)
    return p.with_name(p.name + _PARTS_SUFFIX)


class DemoWriter:
    """Writes episodes to ``path`` crash-safely (see the module docstring for how).

    ``problem_info`` (dict or JSON) should hold ``language_instruction``; if it does not,
    the first added episode's instruction is used. Use as a context manager::

        with DemoWriter(out, "my_task", {"problem_name": "my_task"}, {"type": "sdp_drake"}) as w:
            w.add(episode)
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        env_name: str,
        problem_info: dict[str, Any] | str,
        env_args: dict[str, Any] | str,
        block_columns: list[dict[str, Any]] | None = None,
        resume: bool = False,
    ) -> None:
        self.path = Path(path)
        self.block_columns = block_columns
        self.env_name = str(env_name)
        self.problem_info = _json_attr(problem_info, "problem_info")
        self.env_args = _json_attr(env_args, "env_args")
        self._parts = parts_dir(self.path)
        self._num_samples: list[int] = []
        self._closed = False
        self.progress: dict[str, Any] = {}  # what the caller marked last (mark()); restored by resume
        if resume and self._parts.is_dir():
            self._adopt()
            return
        if self.path.exists():
            raise FileExistsError(f"{self.path} already exists; refusing to overwrite it")
        if not self.path.parent.is_dir():
            raise FileNotFoundError(f"folder {self.path.parent} does not exist")
        try:
            # mkdir is atomic and exclusive: it also keeps two writers off the same path.
            self._parts.mkdir()
        except FileExistsError:
            raise FileExistsError(
                f"{self._parts} already exists (left by an interrupted run, or another writer); remove it first"
            ) from None
        try:
            self._write_index()
        except BaseException:
            shutil.rmtree(self._parts, ignore_errors=True)
            raise

    # -- public -------------------------------------------------------------------------------
    @property
    def num_demos(self) -> int:
        return len(self._num_samples)

    def add(self, episode: Episode) -> int:
        """Store one episode durably; returns its index ``i`` (``data/demo_i``)."""
        if self._closed:
            raise RuntimeError(f"DemoWriter for {self.path} is closed")
        if not isinstance(episode, Episode):
            raise TypeError(f"add() takes an Episode, got {type(episode).__name__}")
        i = self.num_demos
        shard, tmp = self._shard(i), self._parts / f"demo_{i}.hdf5.tmp"
        with h5py.File(tmp, "w") as f:
            _write_demo(f.create_group(f"data/demo_{i}"), episode)
        _fsync(tmp)
        os.replace(tmp, shard)
        if "language_instruction" not in self.problem_info:
            self.problem_info["language_instruction"] = episode.instruction
        self._num_samples.append(episode.num_samples)
        try:
            self._write_index()
        except BaseException:
            self._num_samples.pop()
            raise
        return i

    def mark(self, **progress: Any) -> None:
        """Record, durably, how far the caller got with the episodes added so far (e.g. the next
        attempt's index): ``resume=True`` on the same path continues from this mark, keeping
        these episodes and dropping any added after it."""
        self.progress = {**progress, "demos": self.num_demos}
        tmp = self._parts / f"{_PROGRESS}.tmp"
        tmp.write_text(json.dumps(self.progress))
        _fsync(tmp)
        os.replace(tmp, self._parts / _PROGRESS)

    def close(self) -> None:
        """Consolidate into one self-contained file at ``path`` and remove the shards."""
        if self._closed:
            return
        self._closed = True
        consolidate(self.path)

    def __enter__(self) -> DemoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        # Also on exceptions (KeyboardInterrupt included): what was added is kept, consolidated.
        self.close()

    # -- internals ----------------------------------------------------------------------------
    def _adopt(self) -> None:
        """Continue an interrupted writer's shards, up to its last mark."""
        progress = read_progress(self.path)
        if progress is None:
            raise FileExistsError(f"{self._parts} holds no progress mark to resume from; remove it first")
        kept = int(progress["demos"])
        for i in range(kept):
            with h5py.File(self._shard(i), "r") as f:
                self._num_samples.append(int(f[f"data/demo_{i}"].attrs["num_samples"]))
        for stray in self._parts.glob("demo_*"):  # added after the mark, or half-written: collected again
            if stray.name.endswith(".tmp") or demo_index(stray.name.split(".")[0]) >= kept:
                stray.unlink()
        if self.path.exists():  # the instruction the first episode gave the index
            self.problem_info = data_attrs(self.path).get("problem_info", self.problem_info)
        self.progress = progress
        self._write_index()

    def _shard(self, i: int) -> Path:
        return self._parts / f"demo_{i}.hdf5"

    def _write_index(self) -> None:
        tmp = self._parts / "index.hdf5.tmp"
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            _set_data_attrs(data, self.env_name, self.problem_info, self.env_args, self._num_samples)
            if self.block_columns is not None:
                data.attrs["block_columns"] = json.dumps(self.block_columns)
            for i in range(self.num_demos):
                data[f"demo_{i}"] = h5py.ExternalLink(f"{self._parts.name}/{self._shard(i).name}", f"/data/demo_{i}")
        _fsync(tmp)
        os.replace(tmp, self.path)


def _set_data_attrs(
    data: h5py.Group, env_name: str, problem_info: dict[str, Any], env_args: dict[str, Any], num_samples: list[int]
) -> None:
    data.attrs["env_name"] = env_name
    data.attrs["problem_info"] = json.dumps(problem_info)
    data.attrs["env_args"] = json.dumps(env_args)
    data.attrs["num_demos"] = len(num_samples)
    data.attrs["total"] = int(sum(num_samples))


def _is_linked(path: Path) -> bool:
    with h5py.File(path, "r") as f:
        data = f.get("data")
        if data is None:
            return False
        return any(isinstance(data.get(k, getlink=True), h5py.ExternalLink) for k in data)


def _write_task_masks(f: h5py.File) -> None:
    """``mask/TASK``: robomimic's filter keys (``filter_by_attribute``), one per task in ``f``."""
    by_task: dict[str, list[str]] = {}
    for key in demo_keys(f):
        task = py_value(f["data"][key].attrs.get("task", ""))
        if task:
            by_task.setdefault(str(task), []).append(key)
    for task, keys in by_task.items():
        f.create_dataset(f"mask/{task}", data=np.array(keys, dtype="S"))


def _pack_states(path: Path, tmp: Path) -> bool:
    """Write the linked index ``path``'s episodes packed as a state file into ``tmp``, if they
    were recorded without images (:mod:`sdp_drake.state_files`); False when they were not."""
    with h5py.File(path, "r") as src:
        demos = []
        for i, key in enumerate(demo_keys(src)):
            link = src["data"].get(key, getlink=True)
            with h5py.File(path.parent / link.filename, "r") as shard:
                if not is_state_group(shard[link.path]):
                    return False
                demos.append(demo_from_group(i, shard[link.path]))
        if not demos:
            return False
        with h5py.File(tmp, "w") as dst:
            write_packed(dst, dict(src["data"].attrs), demos)
    return True


def consolidate(path: str | os.PathLike[str]) -> None:
    """Turn a linked index (written by :class:`DemoWriter`) into one self-contained file.

    Safe to call on a file left by a killed run, and a no-op on a file already self-contained
    (apart from removing a leftover parts folder).
    """
    path = Path(path)
    parts = parts_dir(path)
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist")
    tmp = parts / "consolidated.hdf5.tmp"
    if _is_linked(path):
        if not _pack_states(path, tmp):  # episodes with images: copied as they are
            _copy_linked(path, tmp)
        _fsync(tmp)
        os.replace(tmp, path)
    if parts.is_dir():
        shutil.rmtree(parts)


def _copy_linked(path: Path, tmp: Path) -> None:
    """The linked index ``path``'s episodes copied, as they are, into one file at ``tmp``."""
    with h5py.File(path, "r") as src, h5py.File(tmp, "w") as dst:
        data = dst.create_group("data")
        for key, value in src["data"].attrs.items():
            data.attrs[key] = value
        for key in demo_keys(src):
            link = src["data"].get(key, getlink=True)
            if isinstance(link, h5py.ExternalLink):
                # Copy from the shard itself: h5py's copy does not follow external links
                # of the parent file when given the link's target.
                with h5py.File(path.parent / link.filename, "r") as shard:
                    shard.copy(shard[link.path], data, name=key)
            else:
                src.copy(src["data"][key], data, name=key)
        _write_task_masks(dst)


# -- reading ---------------------------------------------------------------------------------


def check_readable(path: str | os.PathLike[str]) -> None:
    """ValueError, in one line naming ``path``, unless it opens as HDF5 and every dataset's
    last element reads (a truncated or damaged file fails here, not mid-training)."""
    def last(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset) and obj.size:
            obj[(-1,) + (slice(None),) * (obj.ndim - 1)] if obj.ndim else obj[()]

    try:
        with h5py.File(path, "r") as f:
            if "data" not in f:
                raise ValueError(f"{path}: no 'data' group (expected the LIBERO/robomimic layout)")
            f.visititems(last)
    except (OSError, KeyError, RuntimeError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: unreadable HDF5 file (truncated or damaged?): {reason}") from None


def num_demos(path: str | os.PathLike[str]) -> int:
    """Number of demonstrations stored in ``path``."""
    with h5py.File(path, "r") as f:
        if "episode_ends" in f.get("data", {}):  # a packed state file (sdp_drake.state_files)
            return len(f["data"]["episode_ends"])
        return len(demo_keys(f))


def read_progress(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The last :meth:`DemoWriter.mark` of an interrupted writer of ``path``, or None."""
    try:
        return json.loads((parts_dir(path) / _PROGRESS).read_text())
    except (OSError, ValueError):
        return None


def demo_lengths(path: str | os.PathLike[str]) -> dict[str, int]:
    """Each demo's tick count (the rows of its actions), in numeric order, reading no arrays."""
    with h5py.File(path, "r") as f:
        return {key: int(f["data"][key]["actions"].shape[0]) for key in demo_keys(f)} if "data" in f else {}


def data_attrs(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``data`` attrs, with ``problem_info``, ``env_args`` and ``block_columns`` decoded from JSON."""
    with h5py.File(path, "r") as f:
        attrs = {k: py_value(v) for k, v in f["data"].attrs.items()}
    for key in ("problem_info", "env_args", "block_columns"):
        if isinstance(attrs.get(key), str):
            attrs[key] = json.loads(attrs[key])
    return attrs


def collection_options(env_args: dict[str, Any]) -> dict[str, Any]:
    """The options a file was collected with (``sdp-drake collect``'s, by name).

    They are ``env_args["collection"]``; files written before env_args became robomimic's gym
    metadata (``type`` "sdp_drake") kept them in ``env_kwargs``.
    """
    if "collection" in env_args:
        return dict(env_args["collection"])
    return dict(env_args.get("env_kwargs", {})) if env_args.get("type") == "sdp_drake" else {}


@dataclass
class StoredDemo:
    """One demo of a file as stored, read by :func:`read_demos` (the one reader of demo groups)."""

    key: str  # data/<key>
    datasets: dict[str, np.ndarray]  # those of actions, skills, forced_skills, states, rewards, dones it has
    obs: dict[str, np.ndarray]  # obs/<name> for the names asked for that it has
    obs_names: tuple[str, ...]  # every name under its obs/
    attrs: dict[str, Any]  # its attrs, decoded (bytes to str, numpy scalars to Python)
    instruction: str | None  # its language_instruction, else the file's problem_info's (stripped)


def read_demos(path: str | os.PathLike[str], obs_names: Sequence[str],
               indices: Sequence[int] | None = None) -> Iterator[StoredDemo]:
    """The demos of ``path`` (all in numeric order, or demo_i for i in ``indices``), with the
    ``obs_names`` arrays each has, the file opened once. FileNotFoundError, KeyError (no
    ``data`` group) or IndexError (no such demo) name the file."""
    if not Path(path).is_file():
        raise FileNotFoundError(f"dataset file {path} does not exist")
    with h5py.File(path, "r") as f:
        if "data" not in f:
            raise KeyError(f"{path}: no 'data' group (expected the LIBERO/robomimic layout)")
        keys = demo_keys(f)
        wanted = keys if indices is None else [f"demo_{i}" for i in indices]
        info = f["data"].attrs.get("problem_info")
        file_instruction = json.loads(py_value(info)).get("language_instruction") if info is not None else None
        for key in wanted:
            if key not in keys:
                raise IndexError(f"{path} has no data/{key} ({len(keys)} demos)")
            g = f["data"][key]
            attrs = {k: py_value(v) for k, v in g.attrs.items()}
            instruction = attrs.get("language_instruction")
            if instruction is None and file_instruction is not None:
                instruction = str(file_instruction).strip()
            yield StoredDemo(key, {n: g[n][()] for n in _DEMO_DATASETS if n in g},
                             {n: g["obs"][n][()] for n in obs_names if n in g.get("obs", {})}, tuple(g.get("obs", ())), attrs,
                             None if instruction is None else str(instruction))


_DEMO_DATASETS = ("actions", "skills", "forced_skills", "states", "rewards", "dones")


def read_episode(path: str | os.PathLike[str], i: int, images: bool = True) -> dict[str, Any]:
    """Demo ``i`` of ``path`` as a dict keyed like :class:`Episode`'s fields.

    For files written here, ``Episode(**read_episode(path, i))`` rebuilds the episode. For
    LIBERO files from elsewhere, keys that the file lacks (``skills``, ``task``, ``seed``) are
    left out, and ``ee_pos``/``ee_ori`` come from ``ee_states`` if needed. ``images=False``
    skips the (large) camera arrays.
    """
    names = ["joint_states", "gripper_states", "ee_pos", "ee_ori", "ee_states"] + (list(IMAGE_KEYS) if images else [])
    (demo,) = read_demos(path, names, [i])
    out: dict[str, Any] = {}
    if "task" in demo.attrs:
        out["task"] = demo.attrs["task"]
    if demo.instruction is not None:
        out["instruction"] = demo.instruction
    if "seed" in demo.attrs:
        out["seed"] = int(demo.attrs["seed"])
    out["named_blocks"] = tuple(json.loads(demo.attrs["named_blocks"])) if "named_blocks" in demo.attrs else ()
    out |= demo.datasets
    out.setdefault("forced_skills", None)  # written only where the expert made skill excursions
    out.update(render_positions=None, scene=None)  # a LIBERO file's episodes hold their frames
    ee = demo.obs.pop("ee_states", None)
    out |= demo.obs
    if ee is not None:
        out.setdefault("ee_pos", ee[:, :3])
        out.setdefault("ee_ori", ee[:, 3:6])
    if "init_state" in demo.attrs:
        out["init_state"] = np.asarray(demo.attrs["init_state"])
    return out


def load_episode(path: str | os.PathLike[str], i: int) -> Episode:
    """Demo ``i`` as a validated :class:`Episode` (needs a file with our additions)."""
    d = read_episode(path, i)
    missing = [name for name in REQUIRED_EPISODE_FIELDS if name not in d]
    if missing:
        raise KeyError(f"{path} demo_{i} lacks {', '.join(missing)} (not written by sdp-drake?)")
    return Episode(**{name: d[name] for name in EPISODE_FIELDS if name in d})
