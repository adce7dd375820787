"""``collect``: determinism across worker counts, failures, crash safety and the CLI."""

from __future__ import annotations

import functools
import importlib.util
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from sdp_drake.data_recipe import CollectJob
from sdp_drake import cli
from sdp_drake.demos import Episode, num_demos, parts_dir, read_episode
from sdp_drake.skills import NUM_SKILLS
from sdp_drake.systems.collect import collect_demos
from sdp_drake.systems.scene import episode_seed

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parents[1]


def fake_episode(
    task: str,
    seed: int,
    fail_rate: float = 0.0,
    raise_rate: float = 0.0,
    delay: float = 0.0,
    hang_seeds: frozenset[int] = frozenset(),
    slow_seeds: frozenset[int] = frozenset(),
    **kwargs: Any,
) -> Episode | None:
    """A stand-in expert: random arrays of the right shapes, a pure function of ``seed``."""
    rng = np.random.default_rng(seed)
    if seed in hang_seeds:
        if kwargs.get("pid_file"):
            Path(kwargs["pid_file"]).write_text(str(os.getpid()))
        time.sleep(3600)
    if seed in slow_seeds:
        time.sleep(2.0)
    if delay:  # jittered (by a separate stream) so that pooled attempts finish out of order
        time.sleep(delay * (0.2 + 2.0 * np.random.default_rng([seed, 1]).random()))
    if kwargs.get("meshcat_html"):
        Path(kwargs["meshcat_html"]).write_text(f"<html>{seed}</html>")
    draw = rng.random()
    if draw < raise_rate:
        raise FloatingPointError(f"simulation diverged (seed {seed})")
    if draw < raise_rate + fail_rate:
        return None
    T, S = int(rng.integers(3, 9)), 11
    return Episode(
        task=task,
        instruction=f"do {task} ({seed % 2})",
        seed=seed,
        actions=rng.normal(size=(T, 7)),
        skills=rng.integers(0, NUM_SKILLS, size=T),
        agentview_rgb=rng.integers(0, 256, size=(T, 10, 12, 3), dtype=np.uint8),
        eye_in_hand_rgb=rng.integers(0, 256, size=(T, 10, 12, 3), dtype=np.uint8),
        joint_states=rng.normal(size=(T, 6)),
        gripper_states=rng.normal(size=(T, 2)),
        ee_pos=rng.normal(size=(T, 3)),
        ee_ori=rng.normal(size=(T, 3)),
        states=rng.normal(size=(T, S)),
        rewards=np.r_[np.zeros(T - 1), 1.0],
        dones=np.r_[np.zeros(T - 1), 1],
        init_state=rng.normal(size=S),
    )


def fake_episode_slow(task: str, seed: int, **kwargs: Any) -> Episode | None:
    """For the CLI (MODULE:FUNCTION): a third of attempts fail, each takes a while."""
    return fake_episode(task, seed, fail_rate=0.3, delay=0.15, **kwargs)


def fake_episode_cli(task: str, seed: int, **kwargs: Any) -> Episode | None:
    return fake_episode(task, seed, fail_rate=0.3, **kwargs)


def fake_episode_needs_noise(task: str, seed: int, action_noise: float = 0.0, grasp_offset: float = 0.0,
                             **kwargs: Any) -> Episode | None:
    """Succeeds only when collect passed ``action_noise=0.02`` and ``grasp_offset=0.012``
    through to the episode function."""
    return fake_episode(task, seed, **kwargs) if (action_noise, grasp_offset) == (0.02, 0.012) else None


WIDE_REGION = [0.34, 0.565, -0.16, 0.18]


def fake_episode_needs_region(task: str, seed: int, block_region: list[float] | None = None,
                              **kwargs: Any) -> Episode | None:
    """Succeeds only when collect passed ``block_region=WIDE_REGION`` through to the episode."""
    return fake_episode(task, seed, **kwargs) if block_region == WIDE_REGION else None


def file_arrays(path: Path) -> dict[str, bytes]:
    """Every dataset and attr of the file, as bytes: equal dicts mean the same stored data."""
    out: dict[str, bytes] = {}

    def visit(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset):
            a = obj[()]
            out[name] = a.dtype.str.encode() + str(a.shape).encode() + a.tobytes()
        for k, v in obj.attrs.items():
            out[f"{name}@{k}"] = np.asarray(v).tobytes() if not isinstance(v, str) else v.encode()

    with h5py.File(path, "r") as f:
        for k, v in f["data"].attrs.items():
            out[f"data@{k}"] = str(v).encode()
        f["data"].visititems(visit)
    return out


def expected(task: str, seed: int, n: int, **kw: Any) -> list[Episode]:
    eps = [fake_episode(task, episode_seed(seed, i), **kw) for i in range(n)]
    return [e for e in eps if e is not None]


def test_episode_seed_is_deterministic_and_distinct() -> None:
    seeds = [episode_seed(s, i) for s in range(5) for i in range(50)]
    assert len(set(seeds)) == len(seeds)
    assert episode_seed(3, 7) == episode_seed(3, 7)
    assert all(0 <= s < 2**32 for s in seeds)


def test_same_seed_same_arrays_whatever_the_worker_count(tmp_path: Path) -> None:
    # episode 0 is slow: with two workers the others finish first, and must still come after it
    fn = functools.partial(fake_episode, fail_rate=0.3, delay=0.03, slow_seeds=frozenset([episode_seed(4, 0)]))
    fast = functools.partial(fake_episode, fail_rate=0.3)  # same arrays, no waiting
    s1 = collect_demos(CollectJob("", "fake", 10, seed=4), tmp_path / "w1.hdf5", workers=1, run_episode=fast, progress=False)
    s2 = collect_demos(CollectJob("", "fake", 10, seed=4), tmp_path / "w2.hdf5", workers=2, run_episode=fn, progress=False)
    a1, a2 = file_arrays(tmp_path / "w1.hdf5"), file_arrays(tmp_path / "w2.hdf5")
    assert a1.keys() == a2.keys() and a1 == a2
    assert s1.successes == s2.successes == num_demos(tmp_path / "w1.hdf5") > 0
    # in episode-index order, with the seeds derived from (seed, index)
    want = expected("fake", 4, 10, fail_rate=0.3)
    assert [read_episode(tmp_path / "w2.hdf5", i)["seed"] for i in range(len(want))] == [e.seed for e in want]
    s3 = collect_demos(CollectJob("", "fake", 10, seed=5), tmp_path / "other.hdf5", workers=1, run_episode=fast, progress=False)
    assert file_arrays(tmp_path / "other.hdf5") != a1 or s3.successes == 0


def test_failures_are_dropped_and_counted(tmp_path: Path) -> None:
    fn = functools.partial(fake_episode, fail_rate=0.4, raise_rate=0.2)
    out = tmp_path / "d.hdf5"
    summary = collect_demos(CollectJob("", "fake", 20, seed=1), out, run_episode=fn, progress=False)
    want = expected("fake", 1, 20, fail_rate=0.6)  # the same draw decides raise or fail
    draws = [np.random.default_rng(episode_seed(1, i)).random() for i in range(20)]
    assert summary.attempts == 20
    assert summary.successes == len(want) == num_demos(out)
    assert summary.failures == 20 - len(want)
    assert summary.errors == sum(d < 0.2 for d in draws) > 0
    assert "FloatingPointError" in (summary.first_error or "")
    assert summary.success_rate == pytest.approx(len(want) / 20)
    assert summary.wall_time_s > 0 and summary.demos_per_minute_per_worker > 0
    assert f"{len(want)}/20" in summary.line()
    for i, ep in enumerate(want):
        assert read_episode(out, i)["seed"] == ep.seed


def test_every_attempt_raising_is_an_error_and_leaves_no_file(tmp_path: Path) -> None:
    out = tmp_path / "d.hdf5"
    with pytest.raises(RuntimeError, match="FloatingPointError"):
        collect_demos(CollectJob("", "fake", 3), out, run_episode=functools.partial(fake_episode, raise_rate=1.0),
                      progress=False)
    assert not out.exists() and not parts_dir(out).exists()  # a recipe run collects it again


def test_meshcat_html_goes_to_the_first_episode_only(tmp_path: Path) -> None:
    html = tmp_path / "first.html"
    collect_demos(CollectJob("", "fake", 3, seed=2), tmp_path / "d.hdf5", run_episode=fake_episode, progress=False, meshcat_html=html)
    assert html.read_text() == f"<html>{episode_seed(2, 0)}</html>"


def test_unpicklable_episode_function_is_refused_up_front(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="pickle"):
        collect_demos(CollectJob("", "fake", 2), tmp_path / "d.hdf5", workers=2, run_episode=lambda t, s: None, progress=False)
    assert not (tmp_path / "d.hdf5").exists()


def test_existing_output_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "d.hdf5"
    out.write_bytes(b"x")
    with pytest.raises(FileExistsError, match="d.hdf5"):
        collect_demos(CollectJob("", "fake", 2), out, run_episode=fake_episode, progress=False)
    assert out.read_bytes() == b"x" and not parts_dir(out).exists()


# -- crash safety in a subprocess ----------------------------------------------------------

KILL_CHILD = textwrap.dedent(
    """
    import functools, sys
    sys.path.insert(0, {tests!r})
    from test_collect import fake_episode
    from sdp_drake.data_recipe import CollectJob
    from sdp_drake.systems.collect import collect_demos
    from sdp_drake.systems.scene import episode_seed
    fn = functools.partial(fake_episode, fail_rate=0.3, hang_seeds=frozenset([episode_seed(9, 5)]),
                           pid_file=sys.argv[1] + ".hang.pid")
    if __name__ == "__main__":
        collect_demos(CollectJob("", "fake", 8, seed=9), sys.argv[1], workers=int(sys.argv[2]), run_episode=fn, progress=False)
    """
).format(tests=str(TESTS))


def _wait_for(pred: Any, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if pred():
                return
        except (OSError, KeyError):  # the file is being created
            pass
        time.sleep(0.05)
    raise AssertionError("timed out waiting")


def _check_prefix(path: Path, want: list[Episode]) -> None:
    assert num_demos(path) == len(want)
    for i, ep in enumerate(want):
        got = read_episode(path, i)
        assert got["seed"] == ep.seed
        np.testing.assert_array_equal(got["agentview_rgb"], ep.agentview_rgb)
        np.testing.assert_array_equal(got["actions"], ep.actions)


@pytest.mark.parametrize("workers", [1, 2])
def test_sigkill_keeps_exactly_the_completed_episodes(tmp_path: Path, workers: int) -> None:
    out = tmp_path / "d.hdf5"
    # episodes 0..4 finish, episode 5 hangs; with 2 workers 6 and 7 finish but must wait for 5
    want = expected("fake", 9, 5, fail_rate=0.3)
    script = tmp_path / "child.py"  # a file, not -c: spawned workers re-import the main script
    script.write_text(KILL_CHILD)
    proc = subprocess.Popen([sys.executable, str(script), str(out), str(workers)], cwd=REPO)
    try:
        _wait_for(lambda: num_demos(out) == len(want), 120)  # spawned workers import Drake: slow on a loaded machine
        time.sleep(0.3)  # nothing more arrives while episode 5 hangs
    finally:
        proc.kill()
        proc.wait(10)
    _check_prefix(out, want)
    # the process running the hanging episode (the parent itself, or an orphaned worker) ends
    pid = int(Path(str(out) + ".hang.pid").read_text())
    _wait_for(lambda: not _alive(pid), 10)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


CLI = [sys.executable, "-m", "sdp_drake.cli"]


def _cli_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")])
    return env


def test_sigint_stops_and_leaves_a_consolidated_file(tmp_path: Path) -> None:
    out = tmp_path / "d.hdf5"
    proc = subprocess.Popen(
        [*CLI, "collect", "--task", "fake", "--episodes", "200",
         "--out", str(out), "--seed", "3", "--workers", "2", "--run-episode", "test_collect:fake_episode_slow",
         "--no-progress"],
        cwd=REPO, env=_cli_env(), stderr=subprocess.PIPE, text=True,
        preexec_fn=functools.partial(signal.signal, signal.SIGINT, signal.SIG_DFL),  # see test_demos
    )
    try:
        _wait_for(lambda: num_demos(out) >= 2, 60)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert not parts_dir(out).exists()
    stored = num_demos(out)
    assert 2 <= stored < 200
    _check_prefix(out, expected("fake", 3, 200, fail_rate=0.3)[:stored])


# -- command line --------------------------------------------------------------------------


def _run_cli(args: list[str], cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "collect", *args],
                          cwd=cwd, env=_cli_env(), capture_output=True, text=True, timeout=120)


def test_cli_passes_the_noise_to_the_episodes_and_records_it(tmp_path: Path) -> None:
    out = tmp_path / "noisy.hdf5"
    r = _run_cli(["--task", "fake", "--episodes", "3", "--out", str(out), "--action-noise", "0.02",
                  "--grasp-offset", "0.012", "--run-episode", "test_collect:fake_episode_needs_noise",
                  "--no-progress"])
    assert r.returncode == 0 and "3/3 successful" in r.stdout, r.stderr
    with h5py.File(out) as f:
        kwargs = json.loads(f["data"].attrs["env_args"])["collection"]
    assert (kwargs["action_noise"], kwargs["grasp_offset"]) == (0.02, 0.012)


def test_cli_passes_the_block_region_to_the_episodes_and_records_it(tmp_path: Path) -> None:
    out = tmp_path / "wide.hdf5"
    r = _run_cli(["--task", "fake", "--episodes", "3", "--out", str(out), "--block-region",
                  *map(str, WIDE_REGION), "--run-episode", "test_collect:fake_episode_needs_region",
                  "--no-progress"])
    assert r.returncode == 0 and "3/3 successful" in r.stdout, r.stderr
    with h5py.File(out) as f:
        assert json.loads(f["data"].attrs["env_args"])["collection"]["block_region"] == WIDE_REGION


def test_cli_refuses_an_empty_block_region(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "d.hdf5"
    r = _run_cli(["--task", "fake", "--episodes", "2", "--out", str(out), "--block-region", "0.5", "0.4",
                  "-0.1", "0.1", "--run-episode", "test_collect:fake_episode_cli"])
    assert r.returncode == 2 and "--block-region" in r.stderr and "min < max" in r.stderr, r.stderr
    assert not out.parent.exists()


def test_cli_collects_into_a_new_folder(tmp_path: Path) -> None:
    out = tmp_path / "new" / "deeper" / "d.hdf5"
    r = _run_cli(["--task", "fake", "--episodes", "6", "--out", str(out), "--seed", "2",
                  "--run-episode", "test_collect:fake_episode_cli", "--no-progress"])
    assert r.returncode == 0, r.stderr
    want = expected("fake", 2, 6, fail_rate=0.3)
    assert f"{len(want)}/6 successful" in r.stdout
    _check_prefix(out, want)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--episodes", "0"], "--episodes must be >= 1"),
        (["--workers", "0"], "--workers must be >= 1"),
        (["--seed", "-1"], "--seed must be >= 0"),
        (["--action-noise", "-0.1"], "--action-noise must be >= 0"),
        (["--grasp-offset", "-0.1"], "--grasp-offset must be >= 0"),
        (["--max-seconds", "0"], "--max-seconds must be > 0"),
        (["--from-skill", "move up"], "--from-skill needs --max-seconds"),
        (["--from-skill", "move up", "--max-seconds", "1", "--skill-onset", "0"], "--skill-onset must be >= 1"),
        (["--from-skill", "jump", "--max-seconds", "1"], "unknown skill 'jump'"),
        (["--run-episode", "no_such_module_xyz:f"], "no_such_module_xyz"),
        (["--run-episode", "test_collect"], "MODULE:FUNCTION"),
        (["--run-episode", "test_collect:nope"], "no function nope"),
    ],
)
def test_cli_user_errors_are_one_line(tmp_path: Path, args: list[str], message: str) -> None:
    out = tmp_path / "sub" / "d.hdf5"
    base = {"--task": "fake", "--episodes": "2", "--out": str(out), "--run-episode": "test_collect:fake_episode_cli"}
    for flag, value in zip(args[::2], args[1::2]):
        base[flag] = value
    r = _run_cli([x for kv in base.items() for x in kv])
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sdp-drake collect: error:") and message in lines[0], r.stderr
    assert not out.parent.exists()  # validated before any work


def test_cli_refuses_existing_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d.hdf5"
    out.write_bytes(b"x")
    sys.path.insert(0, str(TESTS))
    try:
        rc = cli.main(["collect", "--task", "fake", "--episodes", "2", "--out", str(out),
                       "--run-episode", "test_collect:fake_episode_cli", "--no-progress"])
    finally:
        sys.path.remove(str(TESTS))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and str(out) in err[0]
    assert out.read_bytes() == b"x"


@pytest.mark.skipif(importlib.util.find_spec("sdp_drake.systems.tasks") is None,
                    reason="the task registry (sdp_drake.systems.tasks) is not written yet")
def test_cli_unknown_task_is_one_line(tmp_path: Path) -> None:
    out = tmp_path / "d.hdf5"
    r = _run_cli(["--task", "no_such_task_xyz", "--episodes", "2", "--out", str(out)])
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sdp-drake collect: error:"), r.stderr
    assert not out.exists() and not parts_dir(out).exists()
