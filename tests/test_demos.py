"""The demonstration file format: layout, round trip, refusals and crash safety."""

from __future__ import annotations

import functools
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from sdp_drake.demos import (
    EPISODE_FIELDS,
    DemoWriter,
    Episode,
    consolidate,
    data_attrs,
    load_episode,
    num_demos,
    parts_dir,
    read_episode,
)
from sdp_drake.skills import NUM_SKILLS

REPO = Path(__file__).resolve().parents[1]


def make_episode(seed: int, T: int | None = None, hw: tuple[int, int] = (12, 16), S: int = 9) -> Episode:
    rng = np.random.default_rng(seed)
    T = int(rng.integers(3, 8)) if T is None else T
    H, W = hw
    return Episode(
        task="stack_blocks",
        instruction=f"phrasing {seed % 3}: stack the red block on the blue block",
        seed=seed,
        actions=rng.normal(size=(T, 7)),
        skills=rng.integers(0, NUM_SKILLS, size=T),
        agentview_rgb=rng.integers(0, 256, size=(T, H, W, 3), dtype=np.uint8),
        eye_in_hand_rgb=rng.integers(0, 256, size=(T, H + 2, W - 2, 3), dtype=np.uint8),
        joint_states=rng.normal(size=(T, 6)),
        gripper_states=rng.normal(size=(T, 2)).astype(np.float32),
        ee_pos=rng.normal(size=(T, 3)),
        ee_ori=rng.normal(size=(T, 3)),
        states=rng.normal(size=(T, S)),
        rewards=np.r_[np.zeros(T - 1), 1.0],
        dones=np.r_[np.zeros(T - 1, bool), True],
        init_state=rng.normal(size=S),
    )


def assert_episode_equal(got: dict, want: Episode) -> None:
    assert set(got) == set(EPISODE_FIELDS)
    for name in EPISODE_FIELDS:
        w, g = getattr(want, name), got[name]
        if isinstance(w, np.ndarray):
            assert g.dtype == w.dtype, name
            np.testing.assert_array_equal(g, w, err_msg=name)
        else:
            assert g == w, name


def write(path: Path, episodes: list[Episode]) -> None:
    with DemoWriter(path, "stack_blocks", {"problem_name": "stack_blocks"}, {"type": "sdp_drake"}) as w:
        for ep in episodes:
            w.add(ep)


def test_round_trip_has_the_libero_layout(tmp_path: Path) -> None:
    path = tmp_path / "demos.hdf5"
    eps = [make_episode(s) for s in (1, 2, 3)]
    write(path, eps)
    assert not parts_dir(path).exists()
    assert sorted(os.listdir(tmp_path)) == ["demos.hdf5"]

    with h5py.File(path, "r") as f:
        data = f["data"]
        assert data.attrs["env_name"] == "stack_blocks"
        info = json.loads(data.attrs["problem_info"])
        assert info["language_instruction"] == eps[0].instruction
        assert json.loads(data.attrs["env_args"]) == {"type": "sdp_drake"}
        assert data.attrs["num_demos"] == 3
        assert data.attrs["total"] == sum(e.num_samples for e in eps)
        assert sorted(data) == ["demo_0", "demo_1", "demo_2"]
        for i, ep in enumerate(eps):
            assert not isinstance(data.get(f"demo_{i}", getlink=True), h5py.ExternalLink)
            g = data[f"demo_{i}"]
            assert {"actions", "states", "robot_states", "rewards", "dones", "skills", "obs"} <= set(g)
            assert set(g["obs"]) == {
                "agentview_rgb", "eye_in_hand_rgb", "joint_states", "gripper_states", "ee_states", "ee_pos", "ee_ori",
            }
            assert g.attrs["num_samples"] == ep.num_samples
            np.testing.assert_array_equal(g.attrs["init_state"], ep.init_state)
            assert g.attrs["language_instruction"] == ep.instruction
            assert g.attrs["task"] == ep.task and g.attrs["seed"] == ep.seed
            np.testing.assert_array_equal(
                g["robot_states"], np.concatenate([ep.gripper_states, ep.ee_pos, ep.ee_ori], axis=1)
            )
            np.testing.assert_array_equal(g["obs/ee_states"], np.concatenate([ep.ee_pos, ep.ee_ori], axis=1))
            assert g["skills"].dtype == np.int64
            for name in ("agentview_rgb", "eye_in_hand_rgb"):
                d = g["obs"][name]
                assert d.dtype == np.uint8 and d.compression == "gzip"
                assert d.chunks == (1, *d.shape[1:])
            assert_episode_equal(read_episode(path, i), ep)
            assert_episode_equal(vars(load_episode(path, i)), ep)

    assert num_demos(path) == 3
    assert data_attrs(path)["problem_info"]["language_instruction"] == eps[0].instruction
    assert "agentview_rgb" not in read_episode(path, 0, images=False)
    with pytest.raises(IndexError):
        read_episode(path, 3)


def test_given_problem_info_instruction_is_kept(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    with DemoWriter(path, "t", {"language_instruction": "canonical"}, "{}") as w:
        w.add(make_episode(5))
    assert data_attrs(path)["problem_info"] == {"language_instruction": "canonical"}
    assert read_episode(path, 0)["instruction"] == make_episode(5).instruction


def test_partial_file_is_readable_while_writing(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    eps = [make_episode(s) for s in range(3)]
    with DemoWriter(path, "t", {}, {}) as w:
        assert num_demos(path) == 0  # the file exists and opens before the first episode
        for k, ep in enumerate(eps):
            w.add(ep)
            assert num_demos(path) == k + 1
            with h5py.File(path, "r") as f:
                assert isinstance(f["data"].get(f"demo_{k}", getlink=True), h5py.ExternalLink)
                assert f["data"].attrs["num_demos"] == k + 1
            assert_episode_equal(read_episode(path, k), ep)
        # links are relative to the index: readable from another folder and after a move
        moved = tmp_path / "elsewhere"
        moved.mkdir()
        cwd = os.getcwd()
        os.chdir(moved)
        try:
            assert_episode_equal(read_episode(path, 1), eps[1])
        finally:
            os.chdir(cwd)
    assert_episode_equal(read_episode(path, 2), eps[2])


def test_empty_writer_leaves_an_empty_valid_file(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    write(path, [])
    assert num_demos(path) == 0 and data_attrs(path)["total"] == 0
    assert not parts_dir(path).exists()


def test_writer_refuses_an_existing_file_and_leaves_nothing(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    path.write_bytes(b"precious")
    with pytest.raises(FileExistsError, match="d.hdf5"):
        DemoWriter(path, "t", {}, {})
    assert path.read_bytes() == b"precious"
    assert sorted(os.listdir(tmp_path)) == ["d.hdf5"]


def test_writer_refuses_a_leftover_parts_folder(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    parts_dir(path).mkdir()
    with pytest.raises(FileExistsError, match=r"d\.hdf5\.parts"):
        DemoWriter(path, "t", {}, {})
    assert not path.exists()


def test_writer_needs_the_folder(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        DemoWriter(tmp_path / "missing" / "d.hdf5", "t", {}, {})


def test_consolidate_recovers_a_linked_file(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    eps = [make_episode(s) for s in range(2)]
    w = DemoWriter(path, "t", {}, {})
    for ep in eps:
        w.add(ep)
    # as if the process died here: never closed
    consolidate(path)
    assert not parts_dir(path).exists()
    with h5py.File(path, "r") as f:
        assert not any(isinstance(f["data"].get(k, getlink=True), h5py.ExternalLink) for k in f["data"])
    for i, ep in enumerate(eps):
        assert_episode_equal(read_episode(path, i), ep)


@pytest.mark.parametrize(
    "change, error",
    [
        ({"actions": np.zeros((4, 6))}, ValueError),
        ({"skills": np.zeros(4)}, TypeError),
        ({"skills": np.full(4, NUM_SKILLS)}, ValueError),
        ({"agentview_rgb": np.zeros((4, 8, 8, 3), np.float32)}, TypeError),
        ({"eye_in_hand_rgb": np.zeros((4, 8, 8), np.uint8)}, ValueError),
        ({"joint_states": np.zeros((3, 6))}, ValueError),
        ({"init_state": np.zeros(3)}, ValueError),  # fewer entries than a tick's state
        ({"agentview_rgb": None}, ValueError),  # one camera's frames without the other's
        ({"agentview_rgb": None, "eye_in_hand_rgb": None}, ValueError),  # no frames, nothing to render them from
        ({"render_positions": np.zeros((4, 5))}, ValueError),  # frames and render positions both
        ({"dones": np.full(4, 2)}, ValueError),
        ({"instruction": ""}, TypeError),
        ({"seed": 1.5}, TypeError),
        ({"states": np.zeros((4, 9), complex)}, TypeError),
        ({"forced_skills": np.full(3, -1)}, ValueError),
        ({"forced_skills": np.full(4, NUM_SKILLS + 1)}, ValueError),  # neither -1 nor the tick's skill
    ],
)
def test_episode_validation(change: dict, error: type) -> None:
    fields = vars(make_episode(0, T=4))
    fields.update(change)
    with pytest.raises(error, match="Episode"):
        Episode(**fields)


def test_forced_skills_round_trip_and_default_to_none(tmp_path: Path) -> None:
    ep = make_episode(1, T=5)
    forced = np.where(np.arange(5) % 2 == 0, ep.skills, -1)
    marked = Episode(**(vars(ep) | {"forced_skills": forced}))
    write(tmp_path / "d.hdf5", [marked, make_episode(2, T=4)])
    assert_episode_equal(read_episode(tmp_path / "d.hdf5", 0), marked)
    assert read_episode(tmp_path / "d.hdf5", 1)["forced_skills"] is None


# -- crash safety --------------------------------------------------------------------------

CHILD = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {tests!r})
    from test_demos import make_episode
    from sdp_drake.demos import DemoWriter
    n, hang = int(sys.argv[2]), sys.argv[3] == "hang"
    with DemoWriter(sys.argv[1], "t", {{}}, {{}}) as w:
        print("open", flush=True)
        for i in range(n):
            w.add(make_episode(i, T=6, hw=(48, 64)))
            print("added", i, flush=True)
        if hang:
            time.sleep(60)
    """
).format(tests=str(Path(__file__).parent))


def _start_child(path: Path, n: int, hang: bool) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), str(n), "hang" if hang else "go"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO,
        # A shell without job control starts background jobs with SIGINT ignored, and Python
        # keeps it ignored: undo that, so the test does not depend on how pytest was started.
        preexec_fn=functools.partial(signal.signal, signal.SIGINT, signal.SIG_DFL),
    )


def _check_prefix(path: Path, count: int) -> None:
    assert num_demos(path) == count
    for i in range(count):
        assert_episode_equal(read_episode(path, i), make_episode(i, T=6, hw=(48, 64)))


def test_sigkill_after_adds_keeps_exactly_those(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    proc = _start_child(path, 3, hang=True)
    lines = [proc.stdout.readline() for _ in range(4)]
    assert lines[-1].startswith("added 2")
    proc.kill()
    proc.wait(10)
    _check_prefix(path, 3)
    assert parts_dir(path).is_dir()  # linked, not consolidated
    assert sorted(os.listdir(tmp_path)) == ["d.hdf5", "d.hdf5.parts"]


@pytest.mark.parametrize("delay", [0.05, 0.17, 0.31, 0.53])
def test_sigkill_at_any_moment_leaves_a_valid_file(tmp_path: Path, delay: float) -> None:
    path = tmp_path / "d.hdf5"
    proc = _start_child(path, 400, hang=False)
    assert proc.stdout.readline() == "open\n"
    time.sleep(delay)
    proc.kill()
    out, _ = proc.communicate(timeout=10)
    added = out.count("added")
    stored = num_demos(path)
    # add() may have returned without its "added" line being printed yet
    assert stored in (added, added + 1)
    _check_prefix(path, stored)
    leftovers = set(os.listdir(tmp_path))
    assert leftovers <= {"d.hdf5", "d.hdf5.parts"}


def test_sigint_consolidates_what_was_added(tmp_path: Path) -> None:
    path = tmp_path / "d.hdf5"
    proc = _start_child(path, 2, hang=True)
    for _ in range(3):
        proc.stdout.readline()
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=20)
    assert proc.returncode != 0
    _check_prefix(path, 2)
    assert not parts_dir(path).exists()


def test_readers_never_see_a_torn_file(tmp_path: Path) -> None:
    """Poll the file while a child writes: every open after the first must succeed."""
    path = tmp_path / "d.hdf5"
    proc = _start_child(path, 40, hang=False)
    assert proc.stdout.readline() == "open\n"
    seen, counts = 0, []
    while proc.poll() is None:
        try:
            counts.append(num_demos(path))
        except (OSError, KeyError) as exc:  # pragma: no cover - the failure this test looks for
            if proc.poll() is None:
                proc.kill()
                raise AssertionError(f"torn read after {seen} good ones: {exc!r}")
        seen += 1
    proc.communicate(timeout=10)
    assert proc.returncode == 0
    assert len(counts) > 20 and counts == sorted(counts)
    _check_prefix(path, 40)
