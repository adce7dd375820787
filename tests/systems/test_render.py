"""State files (collect --images none) and sdp-drake render, against a camera-on collection of
the same jobs: the frames must be the very frames the cameras rendered while collecting."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from sdp_drake.demos import num_demos, read_demos
from sdp_drake.state_files import is_state_file, read_state_demos, state_file_lengths
from sdp_drake.systems.render import frames_file, with_frames

RECIPE = """\
description: a plain and a randomised start, as the recipes collect them
jobs:
  - group: starts
    tasks: [pick_block]
    episodes: 2
    seed: 3
    max_seconds: 1
  - group: random
    tasks: [block_in_bin]
    episodes: 2
    seed: 22
    from_skill: yaw
    max_seconds: 1
    action_noise: 0.02
    randomize: {colours: true, distractors: 2, camera_jitter_m: 0.03, camera_jitter_deg: 3, lighting: true, phrasings: true}
"""
FILES = ("starts/pick_block.hdf5", "random/block_in_bin.hdf5")


def sdp_drake(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """The CLI in a fresh process, as a user runs it (rendering depends on the process's history)."""
    done = subprocess.run([sys.executable, "-m", "sdp_drake.cli", *args], capture_output=True, text=True)
    if check and done.returncode != 0:
        raise AssertionError(f"sdp-drake {' '.join(args)} failed:\n{done.stderr}")
    return done


@pytest.fixture(scope="module")
def collected(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("render")
    recipe = root / "recipe.yaml"
    recipe.write_text(RECIPE)
    sdp_drake("collect", "--recipe", str(recipe), "--out", str(root / "rgb"), "--no-progress")
    sdp_drake("collect", "--recipe", str(recipe), "--out", str(root / "states"), "--images", "none", "--no-progress")
    sdp_drake("render", str(root / "states"), "--out", str(root / "rendered"), "--no-progress")
    return root


def test_rendered_frames_are_the_frames_of_a_camera_on_collection(collected: Path) -> None:
    for name in FILES:
        rgb, rendered = collected / "rgb" / name, collected / "rendered" / name
        keys = ("agentview_rgb", "eye_in_hand_rgb", "ee_pos", "ee_ori", "joint_states")
        want, got = list(read_demos(rgb, keys)), list(read_demos(rendered, keys))
        assert len(got) == len(want) == 2, name
        for w, g in zip(want, got):
            for key in ("agentview_rgb", "eye_in_hand_rgb"):
                assert w.obs[key].any(), (name, key)  # a scene was rendered, not a blank image
                np.testing.assert_array_equal(g.obs[key], w.obs[key], err_msg=f"{name} {w.key} {key}")
            for key in ("actions", "skills", "dones"):
                np.testing.assert_array_equal(g.datasets[key], w.datasets[key], err_msg=f"{name} {key}")
            # joints stored as float32: forward kinematics from them agrees to well under a micrometre
            np.testing.assert_allclose(g.obs["ee_pos"], w.obs["ee_pos"], atol=1e-6)
            np.testing.assert_allclose(g.obs["joint_states"], w.obs["joint_states"], atol=1e-6)
            assert g.instruction == w.instruction
            # states: the positions the frames render from, 4 ms before the recorded tick's
            nq = g.datasets["states"].shape[1]
            assert nq < w.datasets["states"].shape[1]
            assert np.abs(g.datasets["states"] - w.datasets["states"][:, :nq]).max() < 0.05


def test_a_state_file_is_packed_small_and_holds_no_image(collected: Path) -> None:
    for name in FILES:
        states, rgb = collected / "states" / name, collected / "rgb" / name
        assert is_state_file(states) and not is_state_file(rgb)
        assert state_file_lengths(states) == [len(d.datasets["actions"]) for d in read_demos(rgb, ())]
        assert num_demos(states) == 2
        with h5py.File(states) as f:
            names: list[str] = []
            f.visit(names.append)
        assert not any("rgb" in n for n in names), names
        assert states.stat().st_size < rgb.stat().st_size / 4  # of it ~35 kB are HDF5 headers, whatever the length
        for demo in read_state_demos(states):
            scene = json.loads(demo.attrs["scene"])
            assert {c["name"] for c in scene["cameras"]} == {"static", "wrist"}


def test_render_refuses_what_it_cannot_render_as_recorded(collected: Path, tmp_path: Path) -> None:
    state = collected / "states" / FILES[1]
    exists = tmp_path / "exists.hdf5"
    exists.write_bytes(b"")
    done = sdp_drake("render", str(state), "--out", str(exists), check=False)
    assert done.returncode == 2 and "already exists" in done.stderr and exists.stat().st_size == 0

    moved = tmp_path / "moved.hdf5"
    shutil.copy(state, moved)
    with h5py.File(moved, "r+") as f:
        env_args = json.loads(f["data"].attrs["env_args"])
        env_args["collection"]["station"] = "0123456789abcdef"
        f["data"].attrs["env_args"] = json.dumps(env_args)
    done = sdp_drake("render", str(moved), "--out", str(tmp_path / "a.hdf5"), check=False)
    assert done.returncode == 2 and "station 0123456789abcdef" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "a.hdf5").exists()

    repainted = tmp_path / "repainted.hdf5"
    shutil.copy(state, repainted)
    with h5py.File(repainted, "r+") as f:
        episodes = json.loads(f["data/episodes"][()].tobytes().decode())
        scene = json.loads(episodes[1]["scene"])
        scene["light_intensity"] += 0.1
        episodes[1]["scene"] = json.dumps(scene, sort_keys=True)
        del f["data/episodes"]
        f["data"].create_dataset("episodes", data=np.frombuffer(json.dumps(episodes).encode(), np.uint8))
    done = sdp_drake("render", str(repainted), "--out", str(tmp_path / "b.hdf5"), check=False)
    assert done.returncode == 2 and "episode 1's scene" in done.stderr and not (tmp_path / "b.hdf5").exists()

    truncated = tmp_path / "truncated.hdf5"
    truncated.write_bytes(state.read_bytes()[: state.stat().st_size // 2])
    done = sdp_drake("render", str(truncated), "--out", str(tmp_path / "c.hdf5"), check=False)
    assert done.returncode == 2 and "truncated.hdf5" in done.stderr and "Traceback" not in done.stderr

    done = sdp_drake("render", str(collected / "rgb" / FILES[0]), "--out", str(tmp_path / "d.hdf5"), check=False)
    assert done.returncode == 2 and "not a state file" in done.stderr


def test_render_speed_times_a_folder_and_a_file_as_one_render(collected: Path) -> None:
    """benchmarks/render_speed.py over the recipes' folders: the ticks it times are the frames a
    camera-on collection of the same jobs wrote."""
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "render_speed.py"
    done = subprocess.run([sys.executable, str(script), str(collected / "states"), str(collected / "states" / FILES[0]),
                           "--engines", "vtk", "--workers", "1"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    frames = {name: sum(len(d.obs["agentview_rgb"]) for d in read_demos(collected / "rgb" / name, ("agentview_rgb",)))
              for name in FILES}
    assert result["files"] == 3 and result["ticks"] == sum(frames.values()) + frames[FILES[0]]
    assert set(result) >= {"vtk"} and "gl" not in result and result["vtk"]["ticks_per_s"] > 0


def test_training_renders_state_files_once_and_again_when_they_change(collected: Path, tmp_path: Path,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    state = Path("data.hdf5")
    shutil.copy(collected / "states" / FILES[0], state)
    (first,) = with_frames([state], progress=False)
    assert first == frames_file(state) and first.is_file()
    want = next(read_demos(collected / "rendered" / FILES[0], ("agentview_rgb",)))
    got = next(read_demos(first, ("agentview_rgb",)))
    np.testing.assert_array_equal(got.obs["agentview_rgb"], want.obs["agentview_rgb"])
    stamp = first.stat().st_mtime_ns
    assert with_frames([state], progress=False) == [first] and first.stat().st_mtime_ns == stamp  # kept
    with h5py.File(state, "r+") as f:  # another version of the file: rendered again
        f["data"].attrs["note"] = "changed"
    with_frames([state], progress=False)
    assert first.stat().st_mtime_ns != stamp
    assert with_frames([collected / "rgb" / FILES[0]], progress=False) == [collected / "rgb" / FILES[0]]


def test_gl_frames_of_a_state_file_are_a_gl_collections_frames(tmp_path: Path) -> None:
    """The same under RenderEngineGl (--renderer gl, Xvfb started by the command itself)."""
    job = ["--task", "pick_block", "--episodes", "2", "--max-seconds", "1", "--seed", "3", "--renderer", "gl",
           "--no-progress"]
    sdp_drake("collect", *job, "--out", str(tmp_path / "rgb.hdf5"))
    sdp_drake("collect", *job, "--out", str(tmp_path / "states.hdf5"), "--images", "none")
    sdp_drake("render", str(tmp_path / "states.hdf5"), "--out", str(tmp_path / "rendered.hdf5"), "--renderer", "gl",
              "--no-progress")
    vtk = next(read_demos(collected_vtk_start(tmp_path), ("agentview_rgb",)))
    for want, got in zip(read_demos(tmp_path / "rgb.hdf5", ("agentview_rgb", "eye_in_hand_rgb")),
                         read_demos(tmp_path / "rendered.hdf5", ("agentview_rgb", "eye_in_hand_rgb"))):
        for key in ("agentview_rgb", "eye_in_hand_rgb"):
            assert want.obs[key].any()
            np.testing.assert_array_equal(got.obs[key], want.obs[key], err_msg=key)
    gl = next(read_demos(tmp_path / "rgb.hdf5", ("agentview_rgb",))).obs["agentview_rgb"].astype(int)
    difference = np.abs(gl - vtk.obs["agentview_rgb"].astype(int))
    assert 0 < difference.mean() < 3  # another engine: the same scene, outlines a little apart


def collected_vtk_start(tmp_path: Path) -> Path:
    out = tmp_path / "vtk.hdf5"
    sdp_drake("collect", "--task", "pick_block", "--episodes", "1", "--max-seconds", "1", "--seed", "3",
              "--no-progress", "--out", str(out))
    return out


def test_gl_without_a_display_or_xvfb_says_what_to_install(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                             capsys: pytest.CaptureFixture) -> None:
    from sdp_drake.cli import main
    from sdp_drake.systems import renderer

    monkeypatch.setenv(renderer.ENV, "vtk")  # restored afterwards: the command sets it
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr(renderer.shutil, "which", lambda name: None)
    code = main(["render", str(tmp_path / "any.hdf5"), "--out", str(tmp_path / "out.hdf5"), "--renderer", "gl"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "apt-get install xvfb" in err[0] and "--renderer vtk" in err[0], err
