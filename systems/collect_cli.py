"""``sdp-drake collect``: one collection job from flags, or a data recipe into a folder."""

from __future__ import annotations

import argparse
import re
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

from sdp_drake.data_recipe import CollectJob, load_recipe
from sdp_drake.demos import parts_dir
from sdp_drake.errors import CliError
from sdp_drake.parallel import add_ray_argument, check_workers
from sdp_drake.systems.collect import DEFAULT_RUN_EPISODE, RunEpisode, collect_demos, resolve_run_episode
from sdp_drake.systems.recipe_run import format_status, recipe_status, run_recipe
from sdp_drake.systems.renderer import add_renderer_argument, apply_renderer
from sdp_drake.systems.scenario import load_scenario
from sdp_drake.systems.tasks import load_task, task_names

# the CollectJob fields a flag sets (the rest come from a recipe)
JOB_FLAGS = ("task", "episodes", "seed", "scenario", "action_noise", "grasp_offset", "max_seconds", "from_skill",
             "skill_onset", "block_region", "excursions", "excursion_seconds", "after_tasks")
_FIELDS = {f.name for f in fields(CollectJob)}
# a flag left at this value was not given (its argparse default is the job field's, None where required)
_UNSET = {f.name: None if f.default is MISSING else f.default for f in fields(CollectJob)}


def as_flags(message: str) -> str:
    """A CollectJob's message in flags: its first word and every field named with an underscore."""
    def flag(m: re.Match) -> str:
        word = m.group(0)
        return f"--{word.replace('_', '-')}" if word in _FIELDS and ("_" in word or m.start() == 0) else word
    return re.sub(r"[a-z_]+", flag, message)


def job_from_args(args: argparse.Namespace) -> CollectJob:
    """The collection job the flags describe; CliError, in flags, for a bad value."""
    if args.task is None or args.episodes is None:
        raise CliError("give --recipe FILE, or --task and --episodes")
    values = {k: getattr(args, k) for k in JOB_FLAGS}
    values["scenario"] = None if args.scenario is None else str(args.scenario)
    try:
        return CollectJob(group="", **values)
    except ValueError as exc:
        raise CliError(as_flags(str(exc))) from None


def _check_workers(args: argparse.Namespace) -> None:
    """--workers and --ray, checked before any work (both modes)."""
    try:
        check_workers(args.workers, args.ray)
    except ValueError as exc:
        raise CliError(f"--{exc}" if args.workers < 1 else str(exc)) from None


def _episode_function(args: argparse.Namespace) -> RunEpisode | None:
    """--run-episode, imported (None: the scripted expert)."""
    if args.run_episode is None:
        return None
    try:
        return resolve_run_episode(args.run_episode)
    except ImportError as exc:
        raise CliError(f"--run-episode {args.run_episode}: {exc}") from None


def _run_recipe(args: argparse.Namespace) -> int:
    given = [f"--{k.replace('_', '-')}" for k in (*JOB_FLAGS, "meshcat_html") if getattr(args, k) != _UNSET.get(k)]
    if given:
        raise CliError(f"--recipe sets every collection option itself; drop {', '.join(given)}")
    _check_workers(args)
    if args.out.exists() and not args.out.is_dir():
        raise CliError(f"--out {args.out} is a file; a recipe collects into a folder")
    fn = _episode_function(args)
    # a custom episode function owns its task names
    recipe = load_recipe(args.recipe, known_tasks=task_names() if fn is None else None)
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


def _run(args: argparse.Namespace) -> int:
    apply_renderer(args)
    if args.recipe is not None:
        return _run_recipe(args)
    if args.status:
        raise CliError("--status reads a recipe's files; give --recipe FILE")
    job = job_from_args(args)
    _check_workers(args)
    out: Path = args.out
    if out.exists():
        raise FileExistsError(f"{out} already exists; refusing to overwrite it")
    if parts_dir(out).exists():
        raise FileExistsError(f"{parts_dir(out)} already exists (left by an interrupted run?); remove it first")
    if args.meshcat_html is not None and args.meshcat_html.exists():
        raise FileExistsError(f"{args.meshcat_html} already exists; refusing to overwrite it")
    fn = _episode_function(args)
    if fn is None:  # a custom episode function owns its task names
        load_task(job.task)
    if job.scenario is not None:
        load_scenario(job.scenario)  # a bad file fails here, before any work, with one line
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.meshcat_html is not None:
        args.meshcat_html.parent.mkdir(parents=True, exist_ok=True)
    summary = collect_demos(job, out, workers=args.workers, run_episode=fn, progress=not args.no_progress,
                            meshcat_html=args.meshcat_html, ray_address=args.ray, images=args.images == "rgb")
    print(summary.line())
    return 0 if summary.successes else 1


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("collect", usage="sdp-drake collect (--recipe YAML | --task T --episodes N) --out PATH "
                                               "[options]",
                              description="Collect expert demonstrations into a LIBERO-layout HDF5 file: a data "
                                          "recipe into a folder, or one job (a recipe entry's fields, "
                                          "docs/data.md) given by its flags.")
    what = p.add_argument_group("what to collect")
    what.add_argument("--recipe", type=Path, default=None, metavar="YAML", help="a data recipe, configs/data/NAME.yaml")
    what.add_argument("--status", action="store_true", help="with --recipe: which files are done; collects nothing")
    what.add_argument("--out", type=Path, required=True, metavar="PATH", help="FILE.hdf5, or a folder for --recipe")
    what.add_argument("--images", choices=("rgb", "none"), default="rgb", help="none: a state file, no rendering")
    job = p.add_argument_group("one job")
    job.add_argument("--task", default=None, metavar="T", help="task name (`sdp-drake tasks`)")
    job.add_argument("--episodes", type=int, default=None, metavar="N", help="attempts; failures are dropped")
    job.add_argument("--seed", type=int, default=0, metavar="S", help="run seed (default 0)")
    job.add_argument("--scenario", type=Path, default=None, metavar="YAML", help="scenario (default: the packaged one)")
    job.add_argument("--action-noise", type=float, default=0.0, metavar="M", help="noise on executed free-space moves")
    job.add_argument("--grasp-offset", type=float, default=0.0, metavar="M", help="grasps executed off the plan")
    job.add_argument("--max-seconds", type=float, default=None, metavar="S", help="record only S seconds")
    job.add_argument("--from-skill", default=None, metavar="SKILL", help="... from the expert's start of SKILL")
    job.add_argument("--skill-onset", type=int, default=1, metavar="N", help="the N-th start of --from-skill")
    job.add_argument("--excursions", type=int, default=0, metavar="N", help="single skills per episode, undone")
    job.add_argument("--excursion-seconds", type=float, default=1.0, metavar="S",
                     help="each way of an excursion lasts S s (default 1: a chunk)")
    job.add_argument("--after-tasks", type=int, default=0, metavar="N", help="start after N chained tasks")
    job.add_argument("--block-region", type=float, nargs=4, default=None, metavar=("X0", "X1", "Y0", "Y1"),
                     help="blocks drawn here (m, world)")
    run = p.add_argument_group("how to run it")
    run.add_argument("--workers", type=int, default=1, metavar="N", help="parallel worker processes (default 1)")
    add_ray_argument(run)
    add_renderer_argument(run)
    run.add_argument("--meshcat-html", type=Path, default=None, metavar="FILE", help="record the first episode")
    run.add_argument("--run-episode", default=None, metavar="MODULE:FUNCTION",
                     help=f"episode function (default {DEFAULT_RUN_EPISODE})")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=_run)
