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

import argparse
import dataclasses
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

import numpy as np
from tqdm import tqdm

from sdp_drake.demos import EPISODE_FIELDS, DemoWriter, Episode, parts_dir, read_progress
from sdp_drake.gym import ENV_ID
from sdp_drake.parallel import add_ray_argument, check_workers, run_unordered
from sdp_drake.skills import SKILL_INDEX, SKILLS
from sdp_drake.systems.renderer import current_renderer

RunEpisode = Callable[..., Any]
"""``(task: str, seed: int, **kwargs) -> Episode | None``; must pickle to run in worker processes."""

DEFAULT_RUN_EPISODE = "sdp_drake.systems.rollout:run_expert_episode"
ROBOMIMIC_GYM_TYPE = 2  # robomimic's EnvType.GYM_TYPE (robomimic.envs.env_base)


def episode_seed(seed: int, index: int) -> int:
    """The simulation seed of attempt ``index`` of a run seeded ``seed`` (a 32-bit int).

    Hashing (seed, index) through SeedSequence keeps runs with nearby seeds from sharing
    episodes, which ``seed + index`` would do.
    """
    if seed < 0 or index < 0:
        raise ValueError(f"seed and index must be non-negative, got seed={seed}, index={index}")
    return int(np.random.SeedSequence([seed, index]).generate_state(1, dtype=np.uint32)[0])


def check_excursions(excursions: int, from_skill: str | None) -> int:
    """``excursions`` if valid: an integer >= 0, not with a mid-task scene (whose rows start at a
    skill's onset, not at the tick the expert counts excursions from)."""
    from sdp_drake.systems.expert import check_excursion_count

    if check_excursion_count(excursions) and from_skill is not None:
        raise ValueError("excursions cannot be combined with from_skill (mid-task scenes)")
    return excursions


def check_after_tasks(after_tasks: int, task: str, **others: Any) -> int:
    """``after_tasks`` if valid: an integer >= 0; when > 0, ``task`` is chainable and none of
    the other collection options ``others`` (given as their values) is set."""
    from sdp_drake.systems.chains import CHAIN_TASKS

    if not isinstance(after_tasks, int) or after_tasks < 0:
        raise ValueError(f"after-tasks must be an integer >= 0, got {after_tasks!r}")
    if after_tasks:
        if task not in CHAIN_TASKS:
            raise ValueError(f"after-tasks: {task!r} cannot follow a chain; chainable: {', '.join(CHAIN_TASKS)}")
        given = sorted(k for k, v in others.items() if v not in (None, 0, 0.0, False, {}, []))
        if given:
            raise ValueError(f"after-tasks cannot be combined with {', '.join(given)}")
    return after_tasks


def check_block_region(region: list[float]) -> list[float]:
    """``region`` as four floats [x_min, x_max, y_min, y_max] (m, world); ValueError otherwise."""
    values = [float(v) for v in region]
    if len(values) != 4 or not (values[0] < values[1] and values[2] < values[3]):
        raise ValueError(f"block region must be [x_min, x_max, y_min, y_max] with min < max, got {list(region)}")
    return values


def resolve_run_episode(spec: str) -> RunEpisode:
    """Import ``"package.module:function"``."""
    module, sep, name = spec.partition(":")
    if not sep or not module or not name:
        raise ValueError(f"episode function must be given as MODULE:FUNCTION, got {spec!r}")
    fn = getattr(importlib.import_module(module), name, None)
    if not callable(fn):
        raise ValueError(f"{spec!r}: {module} has no function {name}")
    return fn


def _default_run_episode(task: str, seed: int, **kwargs: Any) -> Any:
    """The scripted expert of ``sdp_drake.systems.rollout``, imported on first use."""
    from sdp_drake.systems.rollout import run_expert_episode

    return run_expert_episode(task, seed, **kwargs)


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


def collect_demos(
    task: str,
    episodes: int,
    out: str | Path,
    seed: int = 0,
    workers: int = 1,
    run_episode: RunEpisode | None = None,
    progress: bool = True,
    meshcat_html: str | Path | None = None,
    scenario: str | Path | None = None,
    action_noise: float = 0.0,
    grasp_offset: float = 0.0,
    max_seconds: float | None = None,
    from_skill: str | None = None,
    skill_onset: int = 1,
    block_region: list[float] | None = None,
    randomize: dict[str, Any] | None = None,
    excursions: int = 0,
    after_tasks: int = 0,
    ray_address: str | None = None,
    resume: bool = False,
    images: bool = True,
) -> CollectSummary:
    """Run ``episodes`` attempts of ``task`` and write the successful ones to ``out``.

    ``run_episode(task, seed, **kwargs)`` defaults to
    ``sdp_drake.systems.rollout.run_expert_episode``; ``meshcat_html`` is passed to the first
    attempt only, as ``meshcat_html=``; ``scenario`` (a scenario YAML) to every attempt, as
    ``scenario=``; ``action_noise`` and ``grasp_offset`` (m, > 0 only) as ``action_noise=`` and
    ``grasp_offset=``; ``max_seconds`` (only
    when given) as ``max_seconds=``: record only each episode's start, kept unless the expert
    gave up; ``from_skill`` (only when given, with ``max_seconds``) as ``from_skill=`` and
    ``skill_onset=``: record those seconds from the ``skill_onset``-th start of that skill
    instead (mid-task scenes); ``block_region`` (only when given) as ``block_region=``: draw the
    blocks from this [x_min, x_max, y_min, y_max] instead of the task file's region;
    ``randomize`` (only when given: the fields of ``SceneRandomization``) as ``randomize=``: each
    episode's scene drawn from its seed (systems/randomize.py); ``excursions`` (> 0 only) as
    ``excursions=``: single skills the expert executes from states along its plan
    (systems/excursions.py); ``after_tasks`` (> 0 only, alone) as ``after_tasks=``: each
    episode starts where that many chained tasks left the scene (systems/chains.py).
    ``ray_address`` (``"local"``, ``"auto"``, ``"HOST:6379"``,
    ``"ray://HOST:10001"``) runs the attempts on ``workers`` Ray actors instead of a local pool
    (:func:`sdp_drake.parallel.run_unordered`): the same file. ``out`` must not exist; its folder must.
    ``resume`` continues a collection of ``out`` that was interrupted (its ``OUT.parts`` left,
    with the same options: the caller checks them) from the first attempt it had not finished in
    order: the same file as an uninterrupted run. ``images=False`` (only when given, as
    ``images=False``) writes a state file: no camera renders, the positions they render from
    (``sdp-drake render`` makes the frames, :mod:`sdp_drake.systems.render`).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    check_workers(workers, ray_address)
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    if not action_noise >= 0.0:
        raise ValueError(f"action_noise must be >= 0, got {action_noise}")
    if not grasp_offset >= 0.0:
        raise ValueError(f"grasp_offset must be >= 0, got {grasp_offset}")
    check_excursions(excursions, from_skill)
    check_after_tasks(after_tasks, task, scenario=scenario, action_noise=action_noise, grasp_offset=grasp_offset,
                      max_seconds=max_seconds, from_skill=from_skill, block_region=block_region, randomize=randomize,
                      excursions=excursions)
    if max_seconds is not None and not max_seconds > 0.0:
        raise ValueError(f"max_seconds must be > 0, got {max_seconds}")
    if from_skill is not None:
        if from_skill not in SKILL_INDEX:
            raise ValueError(f"from_skill must be one of {list(SKILL_INDEX)}, got {from_skill!r}")
        if max_seconds is None:
            raise ValueError("from_skill needs max_seconds: how long to record from the skill's onset")
        if skill_onset < 1:
            raise ValueError(f"skill_onset must be >= 1, got {skill_onset}")
    region = None if block_region is None else check_block_region(block_region)
    out = Path(out)
    fn = _default_run_episode if run_episode is None else run_episode
    if workers > 1 or ray_address is not None:
        try:
            pickle.dumps(fn)
        except Exception as exc:  # a lambda or closure: fails late and obscurely in the pool
            raise ValueError(
                f"run_episode must pickle to run in worker processes (use a module-level function): {exc}"
            ) from None
    common: dict[str, Any] = {"scenario": str(scenario)} if scenario else {}
    if action_noise:
        common["action_noise"] = float(action_noise)
    if grasp_offset:
        common["grasp_offset"] = float(grasp_offset)
    if excursions:
        common["excursions"] = int(excursions)
    if after_tasks:
        common["after_tasks"] = int(after_tasks)
    if max_seconds is not None:
        common["max_seconds"] = float(max_seconds)
    if from_skill is not None:
        common.update(from_skill=from_skill, skill_onset=int(skill_onset))
    if region is not None:
        common["block_region"] = region
    if not images:
        common["images"] = False
    if randomize:
        from sdp_drake.data_recipe import SceneRandomization

        common["randomize"] = dataclasses.asdict(SceneRandomization(**randomize))  # checked here, not per worker
    mark = read_progress(out) if resume else None
    first = int(mark["next_index"]) if mark else 0  # every attempt before it is written or failed
    jobs = [
        (fn, task, seed, i, {**common, "meshcat_html": str(meshcat_html)} if (i == 0 and meshcat_html) else common)
        for i in range(first, episodes)
    ]
    problem_info = {"problem_name": task, "domain_name": "sdp_drake"}
    # robomimic's env metadata: its EnvGym makes our gymnasium env from env_name and env_kwargs;
    # the collection options, which no env takes, have their own key (read by collection_options)
    env_args = {"type": ROBOMIMIC_GYM_TYPE, "env_name": ENV_ID,
                "env_kwargs": {"task": task, **({"scenario": str(scenario)} if scenario else {})},
                "collection": {"task": task, "seed": seed, "action_noise": float(action_noise),
                               "grasp_offset": float(grasp_offset), "excursions": int(excursions),
                               "after_tasks": int(after_tasks),
                               "max_seconds": max_seconds, "from_skill": from_skill,
                               "skill_onset": skill_onset if from_skill is not None else None,
                               "block_region": region, "episodes": episodes, "randomize": common.get("randomize"),
                               "scenario": str(scenario) if scenario else None,
                               "images": "rgb" if images else "none",
                               "renderer": current_renderer() if images else None,  # the frames' engine
                               "station": station_fingerprint(scenario)}}

    block_columns = None
    if run_episode is None:  # the expert's station: record where its blocks sit in `states`
        from sdp_drake.systems.scenario import load_scenario
        from sdp_drake.systems.station import block_state_layout

        block_columns = block_state_layout(load_scenario(scenario) if scenario else None)

    start = time.perf_counter()
    attempts, successes, errors = first, int(mark["demos"]) if mark else 0, int(mark["errors"]) if mark else 0
    first_error: str | None = None
    pending: dict[int, _Attempt] = {}  # finished out of order, waiting for their turn
    next_index, written_errors = first, errors
    bar = tqdm(total=episodes, initial=first, desc=f"collect {task}", unit="ep", disable=not progress,
               dynamic_ncols=True)
    try:
        finished = run_unordered(_run_attempt, jobs, workers, ray_address=ray_address)  # starts on first use
        # closing(): the workers are stopped before the writer consolidates, on any exception too
        with DemoWriter(out, task, problem_info, env_args, block_columns, resume=mark is not None) as writer, \
                closing(finished) as results:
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
    summary = CollectSummary(
        task=task,
        out=out,
        seed=seed,
        workers=workers,
        attempts=attempts,
        successes=successes,
        failures=attempts - successes,
        errors=errors,
        wall_time_s=time.perf_counter() - start,
        first_error=first_error,
    )
    if errors == attempts:
        raise RuntimeError(f"all {attempts} attempts raised; the first:\n{first_error}")
    return summary


# -- command line -----------------------------------------------------------------------------


def station_fingerprint(scenario: str | Path | None) -> str:
    """:func:`~sdp_drake.systems.scenario.scenario_fingerprint` of the station collection
    builds from ``scenario`` (None: the default scene); a recipe refuses a finished file whose
    station differs (a camera moved, an object changed)."""
    from sdp_drake.systems.scenario import load_scenario, scenario_fingerprint

    return scenario_fingerprint(load_scenario(scenario) if scenario else load_scenario())


def _check_task(task: str) -> None:
    """Ask the task registry whether ``task`` exists (imported lazily: it pulls in Drake)."""
    from sdp_drake.errors import CliError

    try:
        tasks = importlib.import_module("sdp_drake.systems.tasks")
    except ModuleNotFoundError as exc:
        raise CliError(f"the task registry is not available ({exc})") from None
    try:
        tasks.load_task(task)
    except KeyError as exc:
        raise CliError(exc.args[0] if exc.args else f"unknown task {task!r}") from None


def _check_workers_cli(args: argparse.Namespace) -> None:
    """--workers and --ray, checked before any work (both modes)."""
    from sdp_drake.errors import CliError

    try:
        check_workers(args.workers, args.ray)
    except ValueError as exc:
        raise CliError(f"--{exc}" if args.workers < 1 else str(exc)) from None


def _run_recipe_cli(args: argparse.Namespace) -> int:
    from sdp_drake.errors import CliError
    from sdp_drake.data_recipe import format_status, load_recipe, recipe_status, run_recipe
    from sdp_drake.systems.tasks import task_names

    given = [f"--{k.replace('_', '-')}" for k in ("task", "episodes", "scenario", "max_seconds", "from_skill",
                                                  "block_region", "meshcat_html")
             if getattr(args, k) is not None]
    given += [f"--{k.replace('_', '-')}" for k in ("action_noise", "grasp_offset", "excursions", "after_tasks")
              if getattr(args, k)]
    if given:
        raise CliError(f"--recipe sets every collection option itself; drop {', '.join(given)}")
    _check_workers_cli(args)
    if args.out.exists() and not args.out.is_dir():
        raise CliError(f"--out {args.out} is a file; a recipe collects into a folder")
    if args.run_episode is None:
        fn: RunEpisode | None = None
        known: list[str] | None = task_names()
    else:  # a custom episode function owns its task names
        fn, known = resolve_run_episode(args.run_episode), None
    recipe = load_recipe(args.recipe, known_tasks=known)
    images = args.images == "rgb"
    if args.status:
        print(format_status(recipe, args.out, recipe_status(recipe, args.out, images)))
        return 0
    summaries = run_recipe(recipe, args.out, workers=args.workers, progress=not args.no_progress, run_episode=fn,
                           ray_address=args.ray, images=images)
    done = sum(s["skipped"] for s in summaries)
    print(f"{recipe.path}: {len(summaries)} files in {args.out} ({done} already collected, "
          f"{len(summaries) - done} collected now)")
    return 0


def _run_cli(args: argparse.Namespace) -> int:
    from sdp_drake.errors import CliError
    from sdp_drake.systems.renderer import apply_renderer

    apply_renderer(args)

    if args.recipe is not None:
        return _run_recipe_cli(args)
    if args.status:
        raise CliError("--status reads a recipe's files; give --recipe FILE")
    if args.task is None or args.episodes is None:
        raise CliError("give --recipe FILE, or --task and --episodes")
    if args.episodes < 1:
        raise CliError(f"--episodes must be >= 1, got {args.episodes}")
    _check_workers_cli(args)
    if args.seed < 0:
        raise CliError(f"--seed must be >= 0, got {args.seed}")
    if not args.action_noise >= 0.0:
        raise CliError(f"--action-noise must be >= 0, got {args.action_noise}")
    if not args.grasp_offset >= 0.0:
        raise CliError(f"--grasp-offset must be >= 0, got {args.grasp_offset}")
    try:
        check_excursions(args.excursions, args.from_skill)
        check_after_tasks(args.after_tasks, args.task, scenario=args.scenario, action_noise=args.action_noise,
                          grasp_offset=args.grasp_offset, max_seconds=args.max_seconds, from_skill=args.from_skill,
                          block_region=args.block_region, excursions=args.excursions)
    except ValueError as exc:
        raise CliError(f"--{exc}") from None
    if args.max_seconds is not None and not args.max_seconds > 0.0:
        raise CliError(f"--max-seconds must be > 0, got {args.max_seconds}")
    if args.from_skill is not None and args.from_skill not in SKILL_INDEX:
        raise CliError(f"--from-skill: unknown skill {args.from_skill!r}; one of {', '.join(SKILLS)}")
    if args.from_skill is not None and args.max_seconds is None:
        raise CliError("--from-skill needs --max-seconds: how long to record from the skill's onset")
    if args.skill_onset < 1:
        raise CliError(f"--skill-onset must be >= 1, got {args.skill_onset}")
    if args.block_region is not None:
        try:
            check_block_region(args.block_region)
        except ValueError as exc:
            raise CliError(f"--block-region: {exc}") from None
    out: Path = args.out
    if out.exists():
        raise FileExistsError(f"{out} already exists; refusing to overwrite it")
    if parts_dir(out).exists():
        raise FileExistsError(f"{parts_dir(out)} already exists (left by an interrupted run?); remove it first")
    if args.meshcat_html is not None and args.meshcat_html.exists():
        raise FileExistsError(f"{args.meshcat_html} already exists; refusing to overwrite it")
    if args.run_episode is None:
        fn: RunEpisode | None = None
        _check_task(args.task)  # a custom episode function owns its task names
    else:
        try:
            fn = resolve_run_episode(args.run_episode)
        except ImportError as exc:
            raise CliError(f"--run-episode {args.run_episode}: {exc}") from None
    if args.scenario is not None:
        from sdp_drake.systems.scenario import load_scenario

        load_scenario(args.scenario)  # a bad file fails here, before any work, with one line
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.meshcat_html is not None:
        args.meshcat_html.parent.mkdir(parents=True, exist_ok=True)
    summary = collect_demos(
        args.task,
        args.episodes,
        out,
        seed=args.seed,
        workers=args.workers,
        run_episode=fn,
        progress=not args.no_progress,
        meshcat_html=args.meshcat_html,
        scenario=args.scenario,
        action_noise=args.action_noise,
        grasp_offset=args.grasp_offset,
        max_seconds=args.max_seconds,
        from_skill=args.from_skill,
        skill_onset=args.skill_onset,
        block_region=args.block_region,
        excursions=args.excursions,
        after_tasks=args.after_tasks,
        ray_address=args.ray,
        images=args.images == "rgb",
    )
    print(summary.line())
    return 0 if summary.successes else 1


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "collect",
        help="collect expert demonstrations into an HDF5 file (LIBERO layout)",
        description="Collect expert demonstrations into a LIBERO-layout HDF5 file.",
    )
    p.add_argument("--recipe", type=Path, default=None, metavar="YAML",
                   help="run a data recipe (configs/data/NAME.yaml) into the folder --out, skipping files "
                   "already collected; sets every option below itself")
    p.add_argument("--status", action="store_true",
                   help="with --recipe: print which of its files in --out are done, going on or to do, "
                   "and the attempts made, and collect nothing")
    p.add_argument("--task", default=None, help="task name (see `sdp-drake tasks`)")
    p.add_argument("--episodes", type=int, default=None, help="number of attempts; failures are dropped")
    p.add_argument("--out", type=Path, required=True, help="output FILE.hdf5 (must not exist), or with --recipe a folder")
    p.add_argument("--seed", type=int, default=0, help="run seed; episode seeds derive from it (default 0)")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes (default 1)")
    add_ray_argument(p)
    p.add_argument("--scenario", type=Path, default=None, help="scenario YAML (default: the packaged default scene)")
    p.add_argument(
        "--action-noise",
        type=float,
        default=0.0,
        metavar="METRES",
        help="perturb the expert's executed free-space chunks by a random walk of this std per "
        "horizontal axis; the recorded actions stay on the plan (DART-style; default 0)",
    )
    p.add_argument(
        "--grasp-offset",
        type=float,
        default=0.0,
        metavar="METRES",
        help="execute each descent, grasp and release off the plan by a horizontal offset drawn "
        "uniformly from the disc of this radius; the recorded actions stay on the plan (off-centre "
        "grasps with the labels that lift them; default 0)",
    )
    p.add_argument(
        "--max-seconds",
        type=float,
        default=None,
        metavar="S",
        help="record only the first S simulated seconds of each episode (start scenes, marked "
        "unfinished: dones all 0); kept unless the expert gave up (default: whole episodes, "
        "kept when successful)",
    )
    p.add_argument(
        "--from-skill",
        default=None,
        metavar="SKILL",
        help="with --max-seconds: record the S seconds from the moment the expert starts SKILL "
        "(mid-task scenes, e.g. 'move up' in stack_blocks: the lift before the move to the base; "
        "nothing before it is recorded)",
    )
    p.add_argument("--skill-onset", type=int, default=1, metavar="N",
                   help="with --from-skill: the N-th time the expert starts that skill (default 1)")
    p.add_argument("--excursions", type=int, default=0, metavar="N",
                   help="per episode, N single skills the expert executes from states along its plan and "
                   "undoes, recorded with their skill in forced_skills (teaches each skill everywhere; default 0)")
    p.add_argument("--after-tasks", type=int, default=0, metavar="N",
                   help="start each episode where N chained tasks (drawn from its seed, as `eval --chains` draws "
                   "them) left the scene: the arm, drawer and blocks as the last one left them; a chainable "
                   "task, with no other option (default 0)")
    p.add_argument(
        "--block-region",
        type=float,
        nargs=4,
        default=None,
        metavar=("X_MIN", "X_MAX", "Y_MIN", "Y_MAX"),
        help="draw the blocks from this region (m, world) instead of the task file's, e.g. wider "
        "than the evaluation's so that its edge is not the data's (default: the task file's)",
    )
    p.add_argument("--images", choices=("rgb", "none"), default="rgb",
                   help="rgb: render and store both cameras' frames; none: a state file, no rendering "
                   "(positions, actions, labels and each episode's scene; `sdp-drake render` makes the frames)")
    p.add_argument("--meshcat-html", type=Path, default=None, help="save a Meshcat recording of the first episode")
    p.add_argument(
        "--run-episode",
        default=None,
        metavar="MODULE:FUNCTION",
        help=f"episode function (task, seed, **kwargs) -> Episode | None (default {DEFAULT_RUN_EPISODE})",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    from sdp_drake.systems.renderer import add_renderer_argument

    add_renderer_argument(p)
    p.set_defaults(run=_run_cli)
