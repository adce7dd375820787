"""``sdp-drake export --format lerobot``: demonstration files as a LeRobotDataset (v3).

The dataset is written through ``lerobot`` or the standalone ``lerobot-dataset`` (``ledataset``).
Both pin older huggingface-hub, av and numpy than this project's environment, so they live in
an environment of their own, ``.venv-interop`` (``bash scripts/install.sh --interop``), and the
command runs itself there when neither imports here. This module therefore imports only h5py,
numpy, tqdm and yaml (never Drake, torch or transformers) until the dataset is written.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import yaml
from tqdm import tqdm

from sdp_drake.demos import collection_options, data_attrs, demo_keys, num_demos, read_episode
from sdp_drake.errors import CliError
from sdp_drake.models import MODELS_DIR
from sdp_drake.skills import SKILLS

INTEROP_VENV: Path = Path(__file__).resolve().parents[1] / ".venv-interop"
INSTALL_HINT = "bash scripts/install.sh --interop"
# our obs/ image key -> the LeRobot feature (LeRobot's observation.images.* convention)
CAMERAS: dict[str, str] = {"agentview_rgb": "observation.images.agentview",
                           "eye_in_hand_rgb": "observation.images.eye_in_hand"}
ACTION_NAMES = ["x", "y", "z", "rx", "ry", "rz", "opening"]
STATE_NAMES = [f"joint_{i}" for i in range(1, 7)] + ["left_finger", "right_finger"]


def input_files(paths: list[Path]) -> list[Path]:
    """The HDF5 files named, a folder standing for its ``**/*.hdf5`` in sorted order; raises
    FileNotFoundError / ValueError for a missing file, one that is not HDF5, or no demos."""
    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = sorted(path.rglob("*.hdf5"))
            if not found:
                raise FileNotFoundError(f"{path} holds no .hdf5 files")
            files += found
        elif not path.is_file():
            raise FileNotFoundError(f"{path} does not exist")
        else:
            files.append(path)
    for f in files:
        if not h5py.is_hdf5(f):
            raise ValueError(f"{f} is not an HDF5 file")
        with h5py.File(f, "r") as h:
            if "data" not in h or not demo_keys(h):
                raise ValueError(f"{f} holds no data/demo_* (not a demonstration file)")
    return files


def _policy_period(path: Path) -> float:
    """Seconds between recorded frames: the policy period of the scenario the file was collected in."""
    scenario = collection_options(data_attrs(path).get("env_args", {})).get("scenario")
    scenario_file = Path(scenario) if scenario else MODELS_DIR / "scenarios" / "default.yaml"
    try:
        # read as plain YAML: the typed loader needs Drake, which this environment may lack
        return float(yaml.safe_load(scenario_file.read_text()).get("policy_period", 0.1))
    except (OSError, AttributeError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot read the frame rate from its scenario {scenario_file} ({exc}); "
                         "give --fps") from None


def frame_rate(files: list[Path]) -> int:
    """Frames per second shared by ``files`` (LeRobot keeps one rate per dataset)."""
    rates = {f: 1.0 / _policy_period(f) for f in files}
    first = next(iter(rates.values()))
    if any(abs(r - first) > 1e-6 for r in rates.values()) or abs(first - round(first)) > 1e-6:
        raise ValueError(f"the files' frame rates differ or are not whole ({sorted(set(rates.values()))} Hz); "
                         "export them separately or give --fps")
    return round(first)


def features(image_sizes: dict[str, tuple[int, int]]) -> dict[str, dict[str, Any]]:
    """The dataset's features: a video per camera (its (height, width)), proprioception, TCP pose,
    action, skill, reward and done."""
    return {
        **{CAMERAS[cam]: {"dtype": "video", "shape": (h, w, 3), "names": ["height", "width", "channels"]}
           for cam, (h, w) in image_sizes.items()},
        "observation.state": {"dtype": "float32", "shape": (8,), "names": STATE_NAMES},
        "observation.ee_pose": {"dtype": "float32", "shape": (6,), "names": ACTION_NAMES[:6]},
        "action": {"dtype": "float32", "shape": (7,), "names": ACTION_NAMES},
        "skill": {"dtype": "int64", "shape": (1,), "names": ["skill_id"]},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
    }


def image_sizes(files: list[Path]) -> dict[str, tuple[int, int]]:
    """Each camera's (height, width), which must be the same in every demo (one feature shape)."""
    sizes: dict[str, set[tuple[int, int]]] = {cam: set() for cam in CAMERAS}
    for f in files:
        with h5py.File(f, "r") as h:
            for key in demo_keys(h):
                for cam in CAMERAS:
                    sizes[cam].add(tuple(h["data"][key]["obs"][cam].shape[1:3]))
    for cam, found in sizes.items():
        if len(found) != 1:
            raise ValueError(f"the demos' {cam} images differ in size ({sorted(found)}); export them separately")
    return {cam: next(iter(found)) for cam, found in sizes.items()}


_TORCHVISION_OPS: list[Any] = []  # the torch.library that defines nms, kept alive


def import_torchvision() -> Any:
    """torchvision, also where its C ops do not load (LeRobot needs only its Python parts).

    PyPI's torchvision is built against CUDA torch; beside the CPU torch its ``_C`` does not load
    and its import then fails registering a fake ``torchvision::nms`` on an undefined operator.
    Defining that one schema first lets it import.
    """
    # its warning that torchvision.io's image codecs did not load says the same: expected here
    warnings.filterwarnings("ignore", message="Failed to load image Python extension")
    try:
        import torchvision
    except RuntimeError as exc:
        if "torchvision::nms" not in str(exc):
            raise
        import torch  # lazy: optional dependency (LeRobot's torchvision, in .venv-interop)

        for name in [m for m in sys.modules if m == "torchvision" or m.startswith("torchvision.")]:
            del sys.modules[name]
        lib = torch.library.Library("torchvision", "DEF")
        lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
        _TORCHVISION_OPS.append(lib)
        import torchvision
    return torchvision


def lerobot_dataset_class() -> Any:
    """LeRobotDataset from ``lerobot``, else from ``ledataset``; None when neither imports."""
    if importlib.util.find_spec("lerobot") is None and importlib.util.find_spec("ledataset") is None:
        return None
    import_torchvision()
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError:
        try:
            from ledataset.datasets.lerobot_dataset import LeRobotDataset
        except ImportError:
            return None
    return LeRobotDataset


def _quiet_libraries() -> None:
    """Errors only from SVT-AV1 and FFmpeg (some 20 lines of settings per video), no progress bar
    per episode from datasets, and not numpy's note on histogramming next.done's bools."""
    import av
    import datasets

    os.environ.setdefault("SVT_LOG", "1")
    av.logging.set_libav_level(av.logging.ERROR)  # FFmpeg's own level: kept when LeRobot resets the callback
    datasets.disable_progress_bars()
    warnings.filterwarnings("ignore", message="Converting input from bool", category=RuntimeWarning)


def export_lerobot(files: list[Path], out: Path, fps: int, repo_id: str, progress: bool = True) -> int:
    """Write every demo of ``files`` as one episode of a LeRobotDataset at ``out``; returns the
    number of episodes. Written into a hidden folder beside ``out`` and renamed at the end, so
    ``out`` is either whole or absent."""
    LeRobotDataset = lerobot_dataset_class()
    _quiet_libraries()
    sizes = image_sizes(files)
    episodes = [(f, i) for f in files for i in range(num_demos(f))]
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        ds = LeRobotDataset.create(repo_id=repo_id, fps=fps, features=features(sizes),
                                   root=work / "dataset", robot_type="ur5e", use_videos=True, video_backend="pyav")
        sources = []
        for f, i in tqdm(episodes, desc=f"export {out.name}", unit="ep", disable=not progress, dynamic_ncols=True):
            ep = read_episode(f, i)
            state = np.concatenate([ep["joint_states"], ep["gripper_states"]], axis=1).astype(np.float32)
            pose = np.concatenate([ep["ee_pos"], ep["ee_ori"]], axis=1).astype(np.float32)
            skills = ep.get("skills", np.full(len(ep["actions"]), -1))
            for t in range(len(ep["actions"])):
                ds.add_frame({
                    **{feat: ep[cam][t] for cam, feat in CAMERAS.items()},
                    "observation.state": state[t], "observation.ee_pose": pose[t],
                    "action": ep["actions"][t].astype(np.float32),
                    "skill": np.array([skills[t]], dtype=np.int64),
                    "next.reward": np.array([ep["rewards"][t]], dtype=np.float32),
                    "next.done": np.array([bool(ep["dones"][t])]),
                    "task": ep["instruction"],
                })
            # one process: a pool per episode costs more than two 128-pixel videos take to encode
            ds.save_episode(parallel_encoding=False)
            sources.append({"episode_index": len(sources), "file": str(f), "demo": f"demo_{i}",
                            "task": ep.get("task"), "seed": ep.get("seed")})
        ds.finalize()
        shutil.rmtree(work / "dataset" / "images", ignore_errors=True)  # the frames' PNGs, now in the videos
        # what LeRobot's meta has no field for: where each episode came from, the skill ids' names
        (work / "dataset" / "meta" / "sdp_drake.json").write_text(json.dumps(
            {"skills": list(SKILLS), "action": "absolute TCP target: position (m), rotation vector from "
             "fingers-down (rad), opening (m); docs/data.md", "episodes": sources}, indent=1))
        os.rename(work / "dataset", out)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return len(episodes)


def _run(args: argparse.Namespace) -> int:
    if args.out.exists():
        raise FileExistsError(f"{args.out} already exists; refusing to overwrite it")
    if not args.out.parent.is_dir():
        raise FileNotFoundError(f"folder {args.out.parent} does not exist")
    files = input_files(args.data)
    fps = args.fps if args.fps is not None else frame_rate(files)
    if fps < 1:
        raise CliError(f"--fps must be >= 1, got {fps}")
    if lerobot_dataset_class() is None:
        python = INTEROP_VENV / "bin" / "python"
        if not python.is_file():
            raise CliError(f"writing a LeRobotDataset needs lerobot-dataset, which conflicts with this "
                           f"environment and lives in {INTEROP_VENV}: make it with {INSTALL_HINT}")
        # the same command in the environment that has the library
        return subprocess.run([str(python), "-m", "sdp_drake.cli", *_argv(args, fps)]).returncode
    n = export_lerobot(files, args.out, fps, args.repo_id or f"local/{args.out.name}", progress=args.progress)
    print(f"{args.out}: {n} episodes from {len(files)} files, {fps} fps (LeRobotDataset v3)")
    return 0


def _argv(args: argparse.Namespace, fps: int) -> list[str]:
    return ["export", "--format", args.format, *map(str, args.data), "--out", str(args.out), "--fps", str(fps),
            *(["--repo-id", args.repo_id] if args.repo_id else []), *([] if args.progress else ["--no-progress"])]


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("export",
                              description="Write HDF5 demonstrations as a LeRobotDataset (v3: parquet, "
                                          "videos, meta/), one episode per demo.")
    p.add_argument("--format", choices=["lerobot"], required=True, help="the format to write")
    p.add_argument("data", type=Path, nargs="+", metavar="DATA",
                   help="HDF5 demonstration files, or folders of them (read in sorted order)")
    p.add_argument("--out", type=Path, required=True, help="the dataset folder to write (must not exist)")
    p.add_argument("--fps", type=int, default=None,
                   help="frames per second (default: 1 / the policy period of the files' scenario, 10)")
    p.add_argument("--repo-id", default=None, help="the dataset's repo_id in meta/info.json (default local/OUT)")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.set_defaults(run=_run)
