"""``sdp_drake.parallel``: Ray actors give what the local pool gives (collect's files, evaluate's
episodes), each actor one process reused across jobs; bad input is one line.

One local two-worker Ray instance serves the module (started once: about 10 s). Ray missing: a
failure when ``CI=true`` (``bash scripts/install.sh --test`` installs it), a skip otherwise.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
sys.path.insert(0, str(TESTS / "systems"))  # test_collect's helpers, imported, not copied
from test_collect import expected, fake_episode, file_arrays  # noqa: E402

from sdp_drake.systems.eval_job import EvalJob
from sdp_drake.data_recipe import CollectJob
from sdp_drake import cli  # noqa: E402
from sdp_drake.demos import read_episode  # noqa: E402
from sdp_drake.parallel import run_unordered  # noqa: E402
from sdp_drake.systems.collect import collect_demos
from sdp_drake.systems.scene import episode_seed  # noqa: E402


def _pid(job: int) -> tuple[int, int]:
    """A job that says which process ran it."""
    return job, os.getpid()


@pytest.fixture(scope="module")
def ray_local() -> Iterator[Any]:
    """A local Ray instance with 2 CPUs for the module; run_unordered reuses it (and leaves it up)."""
    if importlib.util.find_spec("ray") is None:
        message = "ray is not installed (pip install 'sdp-drake[ray]'; `bash scripts/install.sh --test`)"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{message}; CI must install it")
        pytest.skip(message)
    import ray

    with pytest.MonkeyPatch.context() as mp:
        # Ray's workers get the driver's cwd on sys.path, not pytest's additions: test_collect and
        # this module (the job functions) through the environment the local instance inherits
        mp.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), str(TESTS / "systems"), os.environ.get("PYTHONPATH", "")]))
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_collect_through_ray_writes_the_pools_file(ray_local: Any, tmp_path: Path) -> None:
    # episode 0 is slow: the others finish first on both backends, and must still come after it
    fn = functools.partial(fake_episode, fail_rate=0.3, raise_rate=0.1, delay=0.03,
                           slow_seeds=frozenset([episode_seed(4, 0)]))
    fast = functools.partial(fake_episode, fail_rate=0.3, raise_rate=0.1)  # same arrays, no waiting
    runs = {"w1": dict(workers=1, run_episode=fast), "pool": dict(workers=2, run_episode=fn),
            "ray": dict(workers=2, run_episode=fn, ray_address="local")}
    summaries = {k: collect_demos(CollectJob("", "fake", 10, seed=4), tmp_path / f"{k}.hdf5", progress=False, **kw)
                 for k, kw in runs.items()}
    arrays = {k: file_arrays(tmp_path / f"{k}.hdf5") for k in runs}
    assert arrays["ray"] == arrays["pool"] == arrays["w1"]
    s = summaries["ray"]
    assert (s.successes, s.failures, s.errors) == (summaries["w1"].successes, summaries["w1"].failures,
                                                    summaries["w1"].errors)
    assert s.errors > 0 and "FloatingPointError" in (s.first_error or "")
    want = expected("fake", 4, 10, fail_rate=0.4)  # the same draw decides raise or fail
    assert s.successes == len(want) > 0
    assert [read_episode(tmp_path / "ray.hdf5", i)["seed"] for i in range(len(want))] == [e.seed for e in want]
    assert ray_local.is_initialized()  # a session it did not start is left up


def test_collect_cli_takes_ray_in_both_modes(ray_local: Any, tmp_path: Path) -> None:
    fake = ["--run-episode", "test_collect:fake_episode_cli", "--no-progress"]
    single = ["collect", "--task", "fake", "--episodes", "5", "--seed", "3", *fake]
    assert cli.main(single + ["--out", str(tmp_path / "w1.hdf5")]) == 0
    assert cli.main(single + ["--out", str(tmp_path / "ray.hdf5"), "--workers", "2", "--ray"]) == 0
    assert file_arrays(tmp_path / "ray.hdf5") == file_arrays(tmp_path / "w1.hdf5")
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text("jobs:\n  - group: demos\n    tasks: [a, b]\n    episodes: 3\n    seed: 2\n")
    many = ["collect", "--recipe", str(recipe), *fake]
    assert cli.main(many + ["--out", str(tmp_path / "r1")]) == 0
    assert cli.main(many + ["--out", str(tmp_path / "ray"), "--workers", "2", "--ray", "local"]) == 0
    for name in ("demos/a.hdf5", "demos/b.hdf5"):
        assert file_arrays(tmp_path / "ray" / name) == file_arrays(tmp_path / "r1" / name)


def test_evaluate_through_ray_gives_the_pools_episodes(ray_local: Any, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    from sdp_drake.systems import evaluate as ev

    raw: dict[str | None, list] = {}  # the jobs' own records: results.json leaves the skills out
    run_jobs = ev._run_jobs

    def spy(jobs: list, workers: int, progress: bool, ray_address: str | None = None, journal: Any = None) -> list:
        raw[ray_address] = run_jobs(jobs, workers, progress, ray_address, journal)
        return raw[ray_address]

    monkeypatch.setattr(ev, "_run_jobs", spy)
    job = EvalJob("expert", tasks=["pick_block", "push_block"], episodes=2, seeds=[0], time_limit=2.0)
    res = {address: ev.evaluate(job, tmp_path / str(address), workers=2, progress=False, ray_address=address)
           for address in (None, "local")}
    keys = ("task", "seed", "index", "instance_seed", "instruction", "success", "duration_s", "ticks", "skills")
    episodes = {address: [(i, err, {k: rec[k] for k in keys}) for i, rec, err in done]
                for address, done in raw.items()}
    assert len(episodes[None]) == 4 and episodes["local"] == episodes[None]
    assert all(err is None and rec["ticks"] > 0 for _, err, rec in episodes[None])
    tables = {address: [{k: v for k, v in e.items() if k != "wall_s"} for t in r["tasks"].values()
                        for e in t["episodes"]] for address, r in res.items()}
    assert tables["local"] == tables[None]


def test_ray_workers_reuse_their_process(ray_local: Any) -> None:
    done = list(run_unordered(_pid, range(6), 2, ray_address="local"))
    assert sorted(job for job, _ in done) == list(range(6))
    pids = {pid for _, pid in done}
    assert len(pids) == 2 and os.getpid() not in pids


def test_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Needs no Ray: --workers 0, and Ray missing (hidden from import), before any work."""
    out = tmp_path / "d.hdf5"
    collect = ["collect", "--task", "pick_block", "--episodes", "2", "--out", str(out), "--no-progress"]
    evaluate = ["eval", "--checkpoint", "expert", "--tasks", "pick_block", "--episodes", "1",
                "--out", str(tmp_path / "e"), "--no-progress"]
    recipe = ["collect", "--recipe", str(REPO / "configs" / "data" / "sdp.yaml"), "--out", str(tmp_path / "r"), "--no-progress"]
    cases = [(collect + ["--ray", "--workers", "0"], "--workers must be >= 1"),
             (collect + ["--ray", ""], "Ray address must not be empty"),
             (recipe + ["--ray", "--workers", "0"], "--workers must be >= 1"),
             (evaluate + ["--ray", "--workers", "0"], "workers >= 1")]
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails, find_spec says it is missing
    cases += [(argv + ["--ray"], "pip install 'sdp-drake[ray]'") for argv in (collect, recipe, evaluate)]
    for argv, message in cases:
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    assert not out.exists() and not (tmp_path / "e").exists() and not (tmp_path / "r").exists()
    with pytest.raises(ValueError, match=r"pip install 'sdp-drake\[ray\]'"):
        next(run_unordered(_pid, [1], 1, ray_address="local"))
