"""Running a data recipe into a folder: which of its files are done, which to go on with, and
collecting the rest (``sdp-drake collect --recipe``; the recipe's format: :mod:`sdp_drake.data_recipe`)."""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Any

import yaml

from sdp_drake.data_recipe import CollectJob, DataRecipe
from sdp_drake.demos import collection_options, data_attrs, parts_dir, read_progress
from sdp_drake.parallel import check_workers, ray_session
from sdp_drake.systems.collect import collect_demos
from sdp_drake.systems.excursions import EXCURSION_SECONDS
from sdp_drake.systems.scene import station_fingerprint
from sdp_drake.typed_config import ConfigError


def _first_other_option(job: CollectJob, target: Path, images: bool = True) -> tuple[str, Any, Any] | None:
    """The first collection option ``target`` records otherwise than ``job`` asks (with camera
    images, or as a state file): its name, the recorded value and the job's."""
    recorded = collection_options(data_attrs(target).get("env_args", {}))
    wanted = {**job.recorded_options(), "images": "rgb" if images else "none"}
    if "station" in recorded:  # files collected before it was recorded are taken as they are
        wanted["station"] = station_fingerprint(job.scenario)
    absent = {"episodes": wanted["episodes"], "excursions": 0, "after_tasks": 0,  # files from before these were recorded
              "images": "rgb", "excursion_seconds": EXCURSION_SECONDS}
    differ = [k for k, v in wanted.items() if recorded.get(k, absent.get(k)) != v]
    return (differ[0], recorded.get(differ[0]), wanted[differ[0]]) if differ else None


def job_state(job: CollectJob, out: Path, images: bool = True) -> str:
    """"done", "todo", "resume" (a FILE.parts beside it, marked by the same job) or "interrupted"
    (one left by other options or by a writer without marks: collected again); ConfigError for a
    finished file collected with other options than the job's."""
    target = out / job.path
    if parts_dir(target).exists():
        resumable = (read_progress(target) is not None and target.exists()
                     and _first_other_option(job, target, images) is None)
        return "resume" if resumable else "interrupted"
    if not target.exists():
        return "todo"
    if other := _first_other_option(job, target, images):
        k, value, wanted = other
        if k == "station":
            raise ConfigError(f"{target} exists but was collected on another station (scenario fingerprint {value}, "
                              f"now {wanted}: a camera, an object or a step changed); "
                              "move it away or use another --out")
        raise ConfigError(f"{target} exists but was collected with {k}={value!r}, the recipe asks for "
                          f"{wanted!r}; move it away or use another --out")
    return "done"


def recipe_status(recipe: DataRecipe, out: str | Path, images: bool = True) -> list[dict[str, Any]]:
    """Per job, without collecting: its file, :func:`job_state` and the attempts made of its
    ``episodes`` (a file to be redone, "interrupted", counts none)."""
    out = Path(out)
    rows = []
    for job in recipe.jobs:
        state = job_state(job, out, images)
        made = {"done": job.episodes, "resume": (read_progress(out / job.path) or {}).get("next_index", 0)}
        rows.append({"file": job.path.as_posix(), "state": state, "attempts_made": made.get(state, 0),
                     "attempts": job.episodes})
    return rows


def format_status(recipe: DataRecipe, out: str | Path, rows: list[dict[str, Any]]) -> str:
    """:func:`recipe_status` as a summary line and one line per file."""
    count = {k: sum(r["state"] == k for r in rows) for k in ("done", "resume", "interrupted", "todo")}
    made, total = sum(r["attempts_made"] for r in rows), sum(r["attempts"] for r in rows)
    width = max(len(r["file"]) for r in rows)
    lines = [f"{recipe.path} into {out}: {count['done']} of {len(rows)} files done, {count['resume']} to go on "
             f"with, {count['interrupted'] + count['todo']} to collect; {made:,} of {total:,} attempts made "
             f"({100 * made / max(total, 1):.0f}%)"]
    lines += [f"  {r['state']:<11} {r['file']:<{width}}  {r['attempts_made']}/{r['attempts']}" for r in rows]
    return "\n".join(lines)


def run_recipe(recipe: DataRecipe, out: str | Path, workers: int = 1, progress: bool = True,
               run_episode: Any = None, ray_address: str | None = None, images: bool = True) -> list[dict[str, Any]]:
    """Collect every job of ``recipe`` not yet done into ``out`` (with ``run_episode``, default
    the scripted expert, ``ray_address`` and ``images``: see ``collect_demos``); returns one
    summary per job."""
    check_workers(workers, ray_address)
    out = Path(out)
    states = [job_state(job, out, images) for job in recipe.jobs]  # every mismatch refused before any work
    out.mkdir(parents=True, exist_ok=True)
    (out / "recipe.yaml").write_text(yaml.safe_dump(
        {"recipe": recipe.path.as_posix(), "description": recipe.description,
         "jobs": [j.as_dict() for j in recipe.jobs]}, sort_keys=False))
    summaries = []
    with ray_session(ray_address, workers):  # one Ray instance (or connection) for every file
        for job, state in zip(recipe.jobs, states):
            target = out / job.path
            if state == "done":
                summaries.append({"file": str(job.path), "skipped": True})
                continue
            if state == "interrupted":
                target.unlink(missing_ok=True)
                shutil.rmtree(parts_dir(target))
            target.parent.mkdir(parents=True, exist_ok=True)
            start = time.perf_counter()
            summary = collect_demos(job, target, workers=workers, progress=progress, run_episode=run_episode,
                                    ray_address=ray_address, resume=state == "resume", images=images)
            print(f"{job.path}: {summary.line()}", flush=True)
            summaries.append({"file": str(job.path), "skipped": False, "successes": summary.successes,
                              "attempts": summary.attempts, "wall_time_s": time.perf_counter() - start})
    return summaries
