"""Other tools read our files: ``sdp-drake export --format lerobot`` loaded back by LeRobot's
own ``LeRobotDataset``, and the HDF5 files read by robomimic's file helpers and SequenceDataset.
Both libraries live in ``.venv-interop`` (``bash scripts/install.sh --interop``); the readers run
there by subprocess and hand back what they read, compared here with the HDF5 source."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sdp_drake import cli, lerobot_export
from sdp_drake.demos import DemoWriter, Episode, read_episode

REPO = Path(__file__).resolve().parents[1]
INTEROP_PYTHON = lerobot_export.INTEROP_VENV / "bin" / "python"
interop = pytest.mark.skipif(not INTEROP_PYTHON.is_file(),
                             reason=f"no {lerobot_export.INTEROP_VENV}: bash scripts/install.sh --interop")


def smooth_episode(seed: int, task: str, T: int, hw: tuple[int, int] = (64, 64)) -> Episode:
    """Frames a video codec keeps (a gradient and a square that jumps each frame), so that decoded
    frames can be matched to their source; the other arrays random."""
    rng = np.random.default_rng(seed)
    H, W = hw
    yy, xx = np.mgrid[0:H, 0:W]
    frames = np.zeros((T, H, W, 3), np.uint8)
    for t in range(T):
        frames[t, ..., 0] = (xx * 255 // W).astype(np.uint8)
        frames[t, ..., 1] = (yy * 255 // H).astype(np.uint8)
        x0 = (13 * t + 5 * seed) % (W - 24)
        frames[t, 8:32, x0:x0 + 24, 2] = 255
    return Episode(task=task, instruction=f"{task.replace('_', ' ')}, take {seed}", seed=seed,
                   actions=rng.normal(size=(T, 7)), skills=rng.integers(0, 8, size=T),
                   agentview_rgb=frames, eye_in_hand_rgb=frames[:, ::-1].copy(),
                   joint_states=rng.normal(size=(T, 6)), gripper_states=rng.normal(size=(T, 2)),
                   ee_pos=rng.normal(size=(T, 3)), ee_ori=rng.normal(size=(T, 3)), states=rng.normal(size=(T, 5)),
                   rewards=np.r_[np.zeros(T - 1), 1.0], dones=np.r_[np.zeros(T - 1), 1], init_state=np.zeros(5))


def write_demos(path: Path, task: str, seeds: list[int], T: int = 12) -> Path:
    env_args = {"type": 2, "env_name": "sdp_drake/Station-v0", "env_kwargs": {"task": task},
                "collection": {"task": task, "seed": 0, "scenario": None}}
    with DemoWriter(path, task, {"problem_name": task}, env_args) as w:
        for s in seeds:
            w.add(smooth_episode(s, task, T + s))
    return path


def in_interop(script: str, *args: str) -> dict:
    """``script`` run by the interop environment's Python; the JSON of its last line (the
    libraries print their own lines before it)."""
    env = {"HF_HUB_OFFLINE": "1", "PATH": "/usr/bin:/bin"}
    r = subprocess.run([str(INTEROP_PYTHON), "-c", textwrap.dedent(script), *args], capture_output=True,
                       text=True, timeout=300, env=env, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.splitlines()[-1])


READ_LEROBOT = """\
    import json, sys
    import numpy as np
    from sdp_drake.lerobot_export import lerobot_dataset_class

    ds = lerobot_dataset_class()(sys.argv[1], root=sys.argv[2], video_backend="pyav")
    items = [ds[i] for i in range(len(ds))]
    out = {"fps": ds.fps, "num_episodes": ds.num_episodes, "codec": ds.meta.info["features"]["observation.images.agentview"]["info"]["video.codec"]}
    for key in ("episode_index", "frame_index", "timestamp", "observation.state", "observation.ee_pose", "action", "skill",
                "next.done"):
        out[key] = np.stack([np.asarray(it[key]) for it in items]).tolist()
    out["task"] = [it["task"] for it in items]
    for key in ("observation.images.agentview", "observation.images.eye_in_hand"):  # (C, H, W) floats in [0, 1]
        np.save(f"{sys.argv[3]}/{key}.npy", np.stack([np.asarray(it[key]) for it in items]))
    print(json.dumps(out))
"""


@interop
def test_lerobot_reads_the_export_as_the_hdf5_source(tmp_path: Path) -> None:
    a = write_demos(tmp_path / "a.hdf5", "stack_blocks", [0, 1])
    b = write_demos(tmp_path / "b.hdf5", "pick_block", [2])
    out = tmp_path / "lerobot"
    r = subprocess.run([sys.executable, "-m", "sdp_drake.cli", "export", "--format", "lerobot", str(a), str(b),
                        "--out", str(out), "--no-progress"], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "3 episodes from 2 files, 10 fps" in r.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.hdf5", "b.hdf5", "lerobot"]  # no work folder left
    (tmp_path / "npy").mkdir()
    got = in_interop(READ_LEROBOT, "local/lerobot", str(out), str(tmp_path / "npy"))
    sources = [read_episode(a, 0), read_episode(a, 1), read_episode(b, 0)]
    assert (got["fps"], got["num_episodes"]) == (10, 3)
    ep_index = np.array(got["episode_index"])
    assert [int((ep_index == e).sum()) for e in range(3)] == [len(s["actions"]) for s in sources]
    want = {name: np.concatenate([s[key] for s in sources]) for name, key in
            (("action", "actions"), ("skill", "skills"), ("next.done", "dones"))}
    np.testing.assert_allclose(got["action"], want["action"], atol=1e-6)
    assert np.array_equal(np.ravel(got["skill"]), want["skill"])
    assert np.array_equal(np.ravel(got["next.done"]), want["next.done"].astype(bool))
    state = np.concatenate([np.c_[s["joint_states"], s["gripper_states"]] for s in sources])
    np.testing.assert_allclose(got["observation.state"], state, atol=1e-6)
    assert got["task"] == [s["instruction"] for s in sources for _ in s["actions"]]
    assert np.allclose(np.ravel(got["timestamp"]), np.ravel(got["frame_index"]) / 10.0)
    for key, cam in (("observation.images.agentview", "agentview_rgb"),
                     ("observation.images.eye_in_hand", "eye_in_hand_rgb")):
        frames = np.load(tmp_path / "npy" / f"{key}.npy").transpose(0, 2, 3, 1) * 255.0
        source = np.concatenate([s[cam] for s in sources]).astype(np.float64)
        err = np.abs(frames - source).mean(axis=(1, 2, 3))
        assert err.max() < 8.0, (key, err.max())  # lossy video (AV1, crf 30): each frame near its source ...
        shifted = np.abs(frames[1:] - source[:-1]).mean(axis=(1, 2, 3))
        assert np.all(err[1:] < shifted), key  # ... and closer to it than to the frame before
    sources_meta = json.loads((out / "meta" / "sdp_drake.json").read_text())["episodes"]
    assert [(e["demo"], e["task"], e["seed"]) for e in sources_meta] == [
        ("demo_0", "stack_blocks", 0), ("demo_1", "stack_blocks", 1), ("demo_0", "pick_block", 2)]


def _export(*args: str) -> int:
    return cli.main(["export", "--format", "lerobot", *args, "--no-progress"])


def test_bad_input_is_one_line_and_writes_nothing(tmp_path: Path, capsys, monkeypatch) -> None:
    good = write_demos(tmp_path / "good.hdf5", "pick_block", [0], T=3)
    (tmp_path / "text.hdf5").write_text("not hdf5")
    (tmp_path / "taken").mkdir()
    cases = [([str(tmp_path / "missing.hdf5")], "missing.hdf5 does not exist"),
             ([str(tmp_path / "text.hdf5")], "text.hdf5 is not an HDF5 file"),
             ([str(good), "--out", str(tmp_path / "taken")], "taken already exists")]
    for args, message in cases:
        out = [] if "--out" in args else ["--out", str(tmp_path / "out")]
        assert _export(*args, *out) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, err
    # without the library here and without its environment: the command that makes it
    monkeypatch.setattr(lerobot_export, "lerobot_dataset_class", lambda: None)
    monkeypatch.setattr(lerobot_export, "INTEROP_VENV", tmp_path / "no-venv")
    assert _export(str(good), "--out", str(tmp_path / "out")) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bash scripts/install.sh --interop" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.hdf5", "taken", "text.hdf5"]


READ_ROBOMIMIC = """\
    import json, sys
    import numpy as np
    from sdp_drake.lerobot_export import import_torchvision

    import_torchvision()  # robomimic.utils.file_utils imports its models, and so torchvision
    import robomimic.envs.env_base as EB
    import robomimic.utils.env_utils as EnvUtils
    import robomimic.utils.file_utils as FileUtils
    import robomimic.utils.obs_utils as ObsUtils
    from robomimic.utils.dataset import SequenceDataset

    path, task = sys.argv[1], sys.argv[2]
    low_dim, rgb = ["joint_states", "gripper_states", "ee_states"], ["agentview_rgb", "eye_in_hand_rgb"]
    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": low_dim, "rgb": rgb}})
    meta = FileUtils.get_env_metadata_from_dataset(path)
    shapes = FileUtils.get_shape_metadata_from_dataset(path, all_obs_keys=low_dim + rgb)
    ds = SequenceDataset(path, obs_keys=low_dim + rgb, dataset_keys=("actions", "rewards", "dones"),
                         filter_by_attribute=task, hdf5_use_swmr=False, load_next_obs=False)  # no next_obs, as LIBERO
    first = ds[0]
    ds.close_and_delete_hdf5_handle()
    FileUtils.create_hdf5_filter_key(path, ["demo_1"], "valid")  # robomimic's own split tool's call
    print(json.dumps({"gym": EnvUtils.get_env_type(env_meta=meta) == EB.EnvType.GYM_TYPE, "env_name": meta["env_name"],
                      "env_kwargs": meta["env_kwargs"], "ac_dim": shapes["ac_dim"],
                      "shapes": {k: list(v) for k, v in shapes["all_shapes"].items()},
                      "demos": FileUtils.get_demos_for_filter_key(path, task), "len": len(ds),
                      "actions0": np.asarray(first["actions"]).tolist(),
                      "joint_states0": np.asarray(first["obs"]["joint_states"]).tolist(),
                      "valid": FileUtils.get_demos_for_filter_key(path, "valid")}))
"""


@interop
def test_robomimic_reads_a_collected_file(tmp_path: Path) -> None:
    path = tmp_path / "demos.hdf5"
    assert cli.main(["collect", "--task", "fake", "--episodes", "3", "--out", str(path), "--seed", "4",
                     "--run-episode", "tests.systems.test_collect:fake_episode", "--no-progress"]) == 0
    got = in_interop(READ_ROBOMIMIC, str(path), "fake")
    episodes = [read_episode(path, i) for i in range(3)]
    assert got["gym"] and got["env_name"] == "sdp_drake/Station-v0" and got["env_kwargs"] == {"task": "fake"}
    assert got["ac_dim"] == 7 and got["shapes"]["joint_states"] == [6]
    assert got["shapes"]["agentview_rgb"] == [3, 10, 12]  # robomimic's channels-first view of (T, 10, 12, 3)
    assert got["demos"] == ["demo_0", "demo_1", "demo_2"] and got["valid"] == ["demo_1"]
    assert got["len"] == sum(len(e["actions"]) for e in episodes)
    np.testing.assert_array_equal(np.ravel(got["actions0"]), episodes[0]["actions"][0])
    np.testing.assert_array_equal(np.ravel(got["joint_states0"]), episodes[0]["joint_states"][0])
    # robomimic's filter key written into our file: our readers still read it the same
    assert np.array_equal(read_episode(path, 1)["actions"], episodes[1]["actions"])
