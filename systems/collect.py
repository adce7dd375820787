"""Collect expert demonstrations into a LIBERO-layout HDF5 file: ``sdp-drake collect``.

Episode ``i`` of a run with seed ``s`` always uses the seed :func:`episode_seed` ``(s, i)``
and successful episodes are written in episode-index order, so a seed gives the same file
(the same arrays) whatever the number of workers. With ``workers > 1`` the attempts run in a
``spawn`` multiprocessing pool, and with ``ray_address`` on Ray actors, locally or on a cluster
(:mod:`sdp_drake.parallel`); the episode function builds its own simulation inside the
worker, since Drake diagrams do not pickle.

The file is written by :class:`sdp_drake.demos.DemoWriter`: killed at any moment, it still
opens and holds every episode written so far; interrupted with Ctrl-C, it is consolidated
before the command exits.
"""

from __future__ import annotations

import importlib
import pickle
import sys
import time
import traceback
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from sdp_drake.data_recipe import CollectJob
from sdp_drake.demos import EPISODE_FIELDS, DemoWriter, Episode, read_progress
from sdp_drake.gym import ENV_ID
from sdp_drake.parallel import check_workers, run_unordered
from sdp_drake.systems.excursions import EXCURSION_SECONDS
from sdp_drake.systems.expert_episode import run_expert_episode
from sdp_drake.systems.renderer import current_renderer
from sdp_drake.systems.scenario import load_scenario
from sdp_drake.systems.scene import episode_seed, station_fingerprint
from sdp_drake.systems.station import block_state_layout

RunEpisode = Callable[..., Any]
"""``(task: str, seed: int, **kwargs) -> Episode | None``; must pickle to run in worker processes."""

DEFAULT_RUN_EPISODE = "sdp_drake.systems.expert_episode:run_expert_episode"
ROBOMIMIC_GYM_TYPE = 2  # robomimic's EnvType.GYM_TYPE (robomimic.envs.env_base)


def resolve_run_episode(spec: str) -> RunEpisode:
    """Import ``"package.module:function"``."""
    module, sep, name = spec.partition(":")
    if not sep or not module or not name:
        raise ValueError(f"episode function must be given as MODULE:FUNCTION, got {spec!r}")
    fn = getattr(importlib.import_module(module), name, None)
    if not callable(fn):
        raise ValueError(f"{spec!r}: {module} has no function {name}")
    return fn


def _as_episode(result: Any) -> Episode | None:
    """Normalise what an episode function returned; None means a failed attempt.

    Accepted: None; an Episode; an object or dict with a false ``success`` (failed); an object
    with an ``episode`` attribute (a rollout result); a dict of Episode fields.
    """
    if result is None:
        return None
    success = result.get("success", True) if isinstance(result, dict) else getattr(result, "success", True)
    if not success:
        return None
    if isinstance(result, Episode):
        return result
    inner = getattr(result, "episode", None)
    if inner is not None:
        return _as_episode(inner)
    if isinstance(result, dict):
        return Episode(**{k: result[k] for k in EPISODE_FIELDS if k in result})
    raise TypeError(f"episode function returned {type(result).__name__}, expected Episode or None")


@dataclass(frozen=True)
class _Attempt:
    index: int
    episode: Episode | None
    error: str | None = None  # formatted traceback when the episode function raised


def _run_attempt(job: tuple[RunEpisode, str, int, int, dict[str, Any]]) -> _Attempt:
    """One attempt; module-level so the pool can pickle it. Exceptions become failed attempts."""
    fn, task, seed, index, kwargs = job
    try:
        return _Attempt(index, _as_episode(fn(task, episode_seed(seed, index), **kwargs)))
    except Exception:  # a diverging simulation must not end a long run; counted and reported
        return _Attempt(index, None, traceback.format_exc())


@dataclass
class CollectSummary:
    task: str
    out: Path
    seed: int
    workers: int
    attempts: int
    successes: int
    failures: int  # includes errors
    errors: int  # attempts whose episode function raised
    wall_time_s: float
    first_error: str | None = field(default=None, repr=False)

    @property
    def success_rate(self) -> float:
        return self.successes / self.attempts if self.attempts else 0.0

    @property
    def demos_per_minute_per_worker(self) -> float:
        return self.successes / max(self.wall_time_s, 1e-9) * 60.0 / self.workers

    def line(self) -> str:
        errors = f" ({self.errors} raised)" if self.errors else ""
        return (
            f"{self.task}: {self.successes}/{self.attempts} successful ({self.success_rate:.0%}), "
            f"{self.failures} failed{errors}, {self.wall_time_s:.1f} s, "
            f"{self.demos_per_minute_per_worker:.2f} demos/min/worker -> {self.out}"
        )


def episode_options(job: CollectJob, images: bool = True) -> dict[str, Any]:
    """The keywords every attempt of ``job`` passes its episode function: only the options set
    (a custom function need not know the rest), the scene randomisation as its dataclass."""
    options: dict[str, Any] = {"scenario": job.scenario, "action_noise": job.action_noise,
                               "grasp_offset": job.grasp_offset, "excursions": job.excursions,
                               "after_tasks": job.after_tasks, "max_seconds": job.max_seconds,
                               "block_region": None if job.block_region is None else list(job.block_region),
                               "randomize": job.randomize if job.randomize.active else None}
    options = {k: v for k, v in options.items() if v not in (None, 0, 0.0)}
    if job.excursion_seconds != EXCURSION_SECONDS:
        options["excursion_seconds"] = job.excursion_seconds
    if job.from_skill is not None:
        options.update(from_skill=job.from_skill, skill_onset=job.skill_onset)
    if not images:
        options["images"] = False
    return options


def _env_args(job: CollectJob, images: bool) -> dict[str, Any]:
    """robomimic's env metadata: its EnvGym makes our gymnasium env from env_name and env_kwargs;
    the collection options, which no env takes, have their own key (read by collection_options)."""
    scenario = {"scenario": job.scenario} if job.scenario else {}
    return {"type": ROBOMIMIC_GYM_TYPE, "env_name": ENV_ID, "env_kwargs": {"task": job.task, **scenario},
            "collection": {**job.recorded_options(), "scenario": job.scenario,
                           "images": "rgb" if images else "none",
                           "renderer": current_renderer() if images else None,  # the frames' engine
                           "station": station_fingerprint(job.scenario)}}


def collect_demos(job: CollectJob, out: str | Path, *, workers: int = 1, run_episode: RunEpisode | None = None,
                  progress: bool = True, meshcat_html: str | Path | None = None, ray_address: str | None = None,
                  resume: bool = False, images: bool = True) -> CollectSummary:
    """Run ``job``'s attempts and write the successful ones to ``out`` (which must not exist; its
    folder must).

    Attempt ``i`` calls ``run_episode(task, episode_seed(seed, i), **episode_options(job))``,
    by default the scripted expert (:func:`~sdp_drake.systems.expert_episode.run_expert_episode`);
    ``meshcat_html`` goes to the first attempt only. ``ray_address`` (``"local"``, ``"auto"``,
    ``"HOST:6379"``, ``"ray://HOST:10001"``) runs the attempts on ``workers`` Ray actors instead
    of a local pool (:func:`sdp_drake.parallel.run_unordered`): the same file. ``resume`` goes on
    with a collection of ``out`` that was interrupted (its ``OUT.parts`` left, by the same job:
    the caller checks) from the first attempt it had not finished in order: the same file as an
    uninterrupted run. ``images=False`` writes a state file: no camera renders, the positions
    they render from (``sdp-drake render`` makes the frames, :mod:`sdp_drake.systems.render`).
    """
    check_workers(workers, ray_address)
    out = Path(out)
    fn = run_expert_episode if run_episode is None else run_episode
    if workers > 1 or ray_address is not None:
        try:
            pickle.dumps(fn)
        except Exception as exc:  # a lambda or closure: fails late and obscurely in the pool
            raise ValueError(
                f"run_episode must pickle to run in worker processes (use a module-level function): {exc}"
            ) from None
    common = episode_options(job, images)
    mark = read_progress(out) if resume else None
    first = int(mark["next_index"]) if mark else 0  # every attempt before it is written or failed
    jobs = [(fn, job.task, job.seed, i, {**common, "meshcat_html": str(meshcat_html)} if (i == 0 and meshcat_html)
             else common) for i in range(first, job.episodes)]
    block_columns = None
    if run_episode is None:  # the expert's station: record where its blocks sit in `states`
        block_columns = block_state_layout(load_scenario(job.scenario) if job.scenario else None)
    problem_info = {"problem_name": job.task, "domain_name": "sdp_drake"}
    start = time.perf_counter()
    with DemoWriter(out, job.task, problem_info, _env_args(job, images), block_columns,
                    resume=mark is not None) as writer:
        tally = _write_attempts(writer, jobs, job, first, mark, workers, ray_address, progress)
    summary = CollectSummary(job.task, out, job.seed, workers, wall_time_s=time.perf_counter() - start, **tally)
    if summary.errors == summary.attempts:
        out.unlink()  # an empty file would read as a finished collection: a recipe run would skip it
        raise RuntimeError(f"all {summary.attempts} attempts raised, nothing written; the first:\n{summary.first_error}")
    return summary


def _write_attempts(writer: DemoWriter, jobs: list[tuple], job: CollectJob, first: int, mark: dict | None,
                    workers: int, ray_address: str | None, progress: bool) -> dict[str, Any]:
    """Run ``jobs`` and write their episodes in attempt order, marking after each where a resumed
    run goes on; returns the counts of :class:`CollectSummary`."""
    attempts, successes, errors = first, int(mark["demos"]) if mark else 0, int(mark["errors"]) if mark else 0
    first_error: str | None = None
    pending: dict[int, _Attempt] = {}  # finished out of order, waiting for their turn
    next_index, written_errors = first, errors
    bar = tqdm(total=job.episodes, initial=first, desc=f"collect {job.task}", unit="ep", disable=not progress,
               dynamic_ncols=True)
    try:
        # closing(): the workers are stopped before the writer consolidates, on any exception too
        with closing(run_unordered(_run_attempt, jobs, workers, ray_address=ray_address)) as results:
            for attempt in results:
                attempts += 1
                if attempt.error is not None:
                    errors += 1
                    if first_error is None:
                        first_error = attempt.error
                        bar.write(f"episode {attempt.index} raised:\n{attempt.error.rstrip()}", file=sys.stderr)
                successes += attempt.episode is not None
                pending[attempt.index] = attempt
                while next_index in pending:
                    done = pending.pop(next_index)
                    if done.episode is not None:
                        writer.add(done.episode)
                    written_errors += done.error is not None
                    next_index += 1
                    writer.mark(next_index=next_index, errors=written_errors)  # where a resumed run goes on
                bar.set_postfix_str(f"ok {successes}/{attempts}", refresh=False)
                bar.update(1)
    finally:
        bar.close()
    return {"attempts": attempts, "successes": successes, "failures": attempts - successes, "errors": errors,
            "first_error": first_error}
