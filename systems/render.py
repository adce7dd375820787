"""Camera frames from state files: ``sdp-drake render``.

A state file (``sdp-drake collect --images none``, :mod:`sdp_drake.state_files`) keeps, per
tick, the plant positions that the cameras render from and, per episode, the scene (colours,
objects, camera poses, light). Rendering sets each tick's positions into the station of its scene
and reads both cameras, then writes a LIBERO file as a camera-on collection of the same job
writes it: the same frames, the proprioception recomputed from the joints (``ee_pos``,
``ee_ori`` by the station's forward kinematics), ``states`` the rendered positions (velocities
are not kept).

The station is built as collection builds it, inside a closed loop: a station built on its own
renders a pixel or two differently where two faces lie at equal depth (docs/decisions.md).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from tqdm import tqdm

from sdp_drake.data_recipe import SceneRandomization
from sdp_drake.demos import CAMERA_FILE_KEYS, DemoWriter, Episode, collection_options, data_attrs
from sdp_drake.errors import CliError
from sdp_drake.parallel import check_workers
from sdp_drake.state_files import StateDemo, StateFileError, is_state_file, read_state_demos, state_file_attrs
from sdp_drake.systems.arm import instance_state_indices
from sdp_drake.systems.frame_hold import render_images
from sdp_drake.systems.renderer import add_renderer_argument, apply_renderer, current_renderer
from sdp_drake.systems.rollout import build_closed_loop
from sdp_drake.systems.scenario import load_scenario, scenario_from_json, scenario_json
from sdp_drake.systems.scene import random_scene, station_fingerprint
from sdp_drake.systems.station import rgb_pixels

# the file's key of each camera's frames -> the station's port of them
CAMERA_PORTS: dict[str, str] = {key: f"{camera}_rgb" for camera, key in CAMERA_FILE_KEYS.items()}


class RenderMismatch(ValueError):
    """A state file that this checkout's station cannot render as it was recorded."""


@dataclass
class RenderSummary:
    source: Path
    out: Path
    episodes: int
    ticks: int
    wall_time_s: float

    def line(self) -> str:
        rate = self.ticks / max(self.wall_time_s, 1e-9)
        return f"{self.source} -> {self.out}: {self.episodes} episodes, {self.ticks} ticks, {self.wall_time_s:.1f} s ({rate:.0f} ticks/s)"


def check_station(path: Path, attrs: dict[str, Any]) -> None:
    """RenderMismatch, in one line, when ``path`` was collected on another station than the one
    this checkout builds from its scenario."""

    options = collection_options(attrs.get("env_args", {}))
    recorded = options.get("station")
    now = station_fingerprint(options.get("scenario"))
    if recorded is not None and recorded != now:
        raise RenderMismatch(f"{path} was collected on station {recorded}, this checkout builds {now} "
                             "(a camera, an object or a step changed): collect it again")


def expected_scene(options: dict[str, Any], demo: StateDemo) -> str:
    """The scene JSON that collection draws for ``demo`` under ``options`` today."""

    base = load_scenario(options["scenario"]) if options.get("scenario") else load_scenario()
    randomize = SceneRandomization(**(options.get("randomize") or {}))
    if not randomize.active:
        return scenario_json(base)
    return scenario_json(random_scene(str(demo.attrs["task"]), int(demo.attrs["seed"]), base, randomize).scenario)


class SceneRenderer:
    """One scene's station, built as collection builds it, and a context to render in."""

    def __init__(self, scene_json: str):
        self.loop = build_closed_loop(scenario_from_json(scene_json))
        st = self.loop.station
        self.context = st.diagram.CreateDefaultContext()  # forward kinematics; frames render in the hold's
        self.plant_context = st.diagram.GetMutableSubsystemContext(st.plant, self.context)
        self.q_index, _ = instance_state_indices(st.plant, st.arm.instance, st.arm.joint_names)
        missing = [port for port in CAMERA_PORTS.values() if port not in st.frame_holds]
        if missing:
            raise RenderMismatch(f"the scene renders no {', '.join(missing)} (render_cameras off?)")

    def episode(self, demo: StateDemo) -> dict[str, np.ndarray]:
        """The frames and forward kinematics of every tick of ``demo``."""

        st, ctx, pc = self.loop.station, self.context, self.plant_context
        render_q = demo.arrays["render_positions"]
        if render_q.shape[1] != st.plant.num_positions():
            raise RenderMismatch(f"episode {demo.index} holds {render_q.shape[1]} positions a tick; its scene's plant "
                                 f"has {st.plant.num_positions()}")
        joints = np.concatenate([demo.arrays["obs/joint_states"], demo.arrays["obs/gripper_states"]], axis=1)
        frames = {key: np.empty((len(render_q), *self._shape(port), 3), np.uint8) for key, port in CAMERA_PORTS.items()}
        ee = np.empty((len(render_q), 6))
        ee_port = st.diagram.GetOutputPort("ee_pose")
        sensors = [st.frame_holds[port].sensor for port in CAMERA_PORTS.values()]
        for t, q in enumerate(render_q):
            for key, image in zip(CAMERA_PORTS, render_images(st, sensors, q)):  # as the holds render a tick
                frames[key][t] = rgb_pixels(image)
            st.plant.SetPositions(pc, q)
            arm_q = st.plant.GetPositions(pc, st.arm.instance)
            arm_q[self.q_index] = joints[t]  # the recorded tick's joints, not the render's
            st.plant.SetPositions(pc, st.arm.instance, arm_q)
            ee[t] = ee_port.Eval(ctx)
        return {**frames, "ee_pos": ee[:, :3], "ee_ori": ee[:, 3:]}

    def _shape(self, port: str) -> tuple[int, int]:
        cam = next(c for c in self.loop.station.scenario.cameras if f"{c.name}_rgb" == port)
        return cam.height, cam.width


# Episodes a rendering worker renders before it is replaced, in a file whose scenes vary: building
# a station leaks about 6 MB (a reference cycle through pybind11 that Python's collector cannot
# see), and such a file builds one an episode (docs/decisions.md#demonstrations-are-kept-as-states).
# A file of one scene builds one a worker, so its workers are kept: a new one costs 2 s of imports.
EPISODES_PER_WORKER = 20
_WORKER_RENDERER: dict[str, SceneRenderer] = {}


def _render_episode(demo: StateDemo) -> dict[str, np.ndarray]:
    """One episode's frames and kinematics, in a worker that keeps the station of its last scene."""
    scene = str(demo.attrs["scene"])
    if scene not in _WORKER_RENDERER:
        _WORKER_RENDERER.clear()
        _WORKER_RENDERER[scene] = SceneRenderer(scene)
    return _WORKER_RENDERER[scene].episode(demo)


def render_file(source: str | os.PathLike[str], out: str | os.PathLike[str], workers: int = 1,
                progress: bool = True) -> RenderSummary:
    """Render the state file ``source`` into the LIBERO file ``out`` (which must not exist), its
    episodes on ``workers`` processes, written in order by this one.

    Every check runs before anything is written: the station's fingerprint, and each episode's
    scene against the one collection draws for it today; RenderMismatch names the first mismatch."""

    source, out = Path(source), Path(out)
    if out.exists():
        raise FileExistsError(f"{out} already exists; refusing to render over it")
    attrs = state_file_attrs(source)
    check_station(source, attrs)
    options = collection_options(attrs.get("env_args", {}))
    demos = list(read_state_demos(source))
    for demo in demos:
        if demo.attrs.get("scene") != expected_scene(options, demo):
            raise RenderMismatch(f"{source}: episode {demo.index}'s scene is not the one collection draws for it "
                                 "today (the randomisation or the scenario changed): collect it again")
    start = time.perf_counter()
    env_args = attrs.get("env_args", {})

    env_args.setdefault("collection", {}).update(images="rendered", renderer=current_renderer())
    out.parent.mkdir(parents=True, exist_ok=True)
    ctx = multiprocessing.get_context("spawn")  # Drake is not fork-safe
    one_scene = len({demo.attrs["scene"] for demo in demos}) == 1
    replace_after = None if one_scene else EPISODES_PER_WORKER
    with ctx.Pool(max(1, min(workers, len(demos))), maxtasksperchild=replace_after) as pool, \
            DemoWriter(out, str(attrs.get("env_name", "sdp_drake")), attrs.get("problem_info", {}), env_args,
                       attrs.get("block_columns")) as writer:
        rendered = pool.imap(_render_episode, demos)  # in order
        for demo, frames in tqdm(zip(demos, rendered), total=len(demos), desc=f"render {source.name}", unit="ep",
                                 disable=not progress, dynamic_ncols=True):
            writer.add(_episode(demo, frames))
    return RenderSummary(source, out, len(demos), sum(d.num_samples for d in demos), time.perf_counter() - start)


def _episode(demo: StateDemo, rendered: dict[str, np.ndarray]):
    a = demo.arrays
    return Episode(
        task=str(demo.attrs["task"]), instruction=str(demo.attrs["language_instruction"]), seed=int(demo.attrs["seed"]),
        actions=a["actions"], skills=a["skills"], agentview_rgb=rendered["agentview_rgb"],
        eye_in_hand_rgb=rendered["eye_in_hand_rgb"], joint_states=a["obs/joint_states"].astype(np.float64),
        gripper_states=a["obs/gripper_states"].astype(np.float64), ee_pos=rendered["ee_pos"], ee_ori=rendered["ee_ori"],
        states=a["render_positions"], rewards=a["rewards"], dones=a["dones"], init_state=demo.init_state,
        named_blocks=tuple(json.loads(demo.attrs["named_blocks"])) if "named_blocks" in demo.attrs else (),
        forced_skills=a.get("forced_skills"),
    )


def state_files_under(data: Path) -> list[Path]:
    """``data`` itself, or the ``*.hdf5`` files under the folder ``data`` (sorted)."""
    if data.is_file():
        return [data]
    if not data.is_dir():
        raise FileNotFoundError(f"{data} does not exist")
    files = sorted(p for p in data.rglob("*.hdf5") if ".parts" not in p.parent.name)
    if not files:
        raise FileNotFoundError(f"{data} holds no .hdf5 files")
    return files


def render_data(data: str | os.PathLike[str], out: str | os.PathLike[str], workers: int = 1,
                progress: bool = True) -> list[RenderSummary]:
    """Render a state file, or every state file under a folder into the same tree under ``out``
    (which must not exist), each file's episodes on ``workers`` processes."""
    data, out = Path(data), Path(out)
    if out.exists():
        raise FileExistsError(f"{out} already exists; refusing to render over it")
    files = state_files_under(data)
    for f in files:  # every file checked before any is rendered (StateFileError: unreadable, or no state file)
        check_station(f, state_file_attrs(f))
    if data.is_file():
        return [render_file(data, out, workers, progress)]
    summaries = []
    for f in files:
        summaries.append(render_file(f, out / f.relative_to(data), workers, progress))
        if progress:
            tqdm.write(summaries[-1].line())
    return summaries


def _run_cli(args: argparse.Namespace) -> int:
    apply_renderer(args)
    try:
        check_workers(args.workers)
        summaries = render_data(args.data, args.out, args.workers, progress=not args.no_progress)
    except (StateFileError, RenderMismatch) as exc:
        raise CliError(str(exc)) from None
    ticks = sum(s.ticks for s in summaries)
    print(f"rendered {len(summaries)} files, {sum(s.episodes for s in summaries)} episodes, {ticks} ticks into {args.out}")
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "render",
        description="Render the camera frames of state files (sdp-drake collect --images none) into LIBERO-layout "
        "HDF5 files, as a camera-on collection of the same jobs writes them.")
    p.add_argument("data", type=Path, help="a state file, or a folder of them (e.g. data/sdp)")
    p.add_argument("--out", type=Path, required=True, help="the output file, or folder for a folder (must not exist)")
    p.add_argument("--workers", type=int, default=1, help="worker processes rendering a file's episodes (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    add_renderer_argument(p)
    p.set_defaults(run=_run_cli)


FRAMES_DIR = Path("frames")  # where training renders state files it is given (ignored by git)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def frames_file(state_file: Path, frames_dir: Path = FRAMES_DIR) -> Path:
    """Where :func:`with_frames` keeps the rendering of ``state_file``: its path below the working
    folder, under ``frames_dir`` (a file elsewhere: by its absolute path's hash and its name)."""
    path = state_file.resolve()
    try:
        return frames_dir / path.relative_to(Path.cwd().resolve())
    except ValueError:
        return frames_dir / "elsewhere" / f"{hashlib.sha256(str(path).encode()).hexdigest()[:12]}_{path.name}"


def with_frames(files: list[Path], workers: int = 1, frames_dir: Path = FRAMES_DIR, progress: bool = True) -> list[Path]:
    """``files`` with each state file replaced by its rendering under ``frames_dir``, rendered
    now where it is missing, or was rendered from another version of the file (sha256 recorded)
    or by another render engine than this process's (systems/renderer.py)."""

    out, jobs = [], []
    for path in map(Path, files):
        if not is_state_file(path):
            out.append(path)
            continue
        target, digest = frames_file(path, frames_dir), _sha256(path)
        made = collection_options(data_attrs(target).get("env_args", {})) if target.is_file() else {}
        if made.get("rendered_from") == digest and made.get("renderer", "vtk") == current_renderer():
            out.append(target)
            continue
        target.unlink(missing_ok=True)
        jobs.append((str(path), str(target), digest))
        out.append(target)
    if jobs:
        print(f"rendering the frames of {len(jobs)} state files into {frames_dir}/ ({workers} workers)", flush=True)
        for job in jobs:
            print(_render_cached(job, workers, progress).line(), flush=True)
    return out


def _render_cached(job: tuple[str, str, str], workers: int, progress: bool) -> RenderSummary:
    """Render into a temporary name, recording the source's sha256, then move it in place: a
    frames file that exists is complete."""

    source, target, digest = job
    tmp = Path(target + ".rendering")
    if tmp.exists():
        tmp.unlink()
    if Path(str(tmp) + ".parts").exists():
        shutil.rmtree(Path(str(tmp) + ".parts"))
    summary = render_file(source, tmp, workers, progress)
    with h5py.File(tmp, "r+") as f:
        env_args = json.loads(f["data"].attrs["env_args"])
        env_args.setdefault("collection", {})["rendered_from"] = digest
        f["data"].attrs["env_args"] = json.dumps(env_args)
    os.replace(tmp, target)
    return RenderSummary(Path(source), Path(target), summary.episodes, summary.ticks, summary.wall_time_s)
