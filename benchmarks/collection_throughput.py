"""Collection throughput: the data recipes' jobs collected with camera images (as they were) and
as state files (``--images none``), side by side in one run, and where each attempt's time goes.

A fixed sample: for every group of every recipe, the first ``--attempts`` attempts of its first
task, exactly as the recipe would make them (same seeds and options), in one process (one worker),
the two settings alternating group by group so that they share the machine's load. Prints a table
and, as its last line, one JSON object:

  ticks_per_hour, attempts_per_hour   {"rgb": ..., "none": ..., "ratio": none / rgb}
  same_outcomes                       every attempt kept or dropped alike, with the same tick count
  where_time_goes                     {"rgb": {...}, "none": {...}}: seconds in building the scene's
                                      closed loop, rendering, the simulated prefix before a mid-task or
                                      chained start's first recorded tick, the recorded simulation,
                                      writing, and attempts that were dropped (all their time)
  groups                              per recipe group: ticks, attempts kept, seconds per setting

    python benchmarks/collection_throughput.py [--attempts 2] [--recipes configs/data/sdp.yaml ...]

Rendering is timed inside the camera holds' outputs (they render a tick when it is read); the prefix is the time from an attempt's start to its first recorded row, less the building and
rendering inside it.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

RECIPES = ("configs/data/sdp.yaml", "configs/data/random.yaml", "configs/data/excursions.yaml",
           "configs/data/chains.yaml")
SETTINGS = {"rgb": True, "none": False}
PHASES = ("build", "render", "prefix", "recorded", "write", "dropped")


class Clock:
    """Seconds per phase of the attempt under way, summed per setting."""

    def __init__(self) -> None:
        self.totals: dict[str, dict[str, float]] = {s: dict.fromkeys(PHASES, 0.0) for s in SETTINGS}
        self.setting = "rgb"
        self.attempt: dict[str, float] = {}
        self.start = 0.0
        self.first_row: float | None = None

    def begin(self) -> None:
        self.attempt, self.start, self.first_row = defaultdict(float), time.perf_counter(), None

    def end(self, kept: bool) -> None:
        wall = time.perf_counter() - self.start
        totals = self.totals[self.setting]
        if not kept:
            totals["dropped"] += wall
            return
        first = wall if self.first_row is None else self.first_row - self.start
        prefix = max(0.0, first - self.attempt["build_before_row"] - self.attempt["render_before_row"])
        totals["build"] += self.attempt["build"]
        totals["render"] += self.attempt["render"]
        totals["prefix"] += prefix
        totals["recorded"] += wall - self.attempt["build"] - self.attempt["render"] - prefix

    def add(self, phase: str, seconds: float) -> None:
        self.attempt[phase] += seconds
        if self.first_row is None:
            self.attempt[f"{phase}_before_row"] += seconds


def instrument(clock: Clock) -> None:
    """Time the phases by wrapping the functions that do them (before any loop is built)."""
    from sdp_drake import demos
    from sdp_drake.systems import collect, expert_episode, frame_hold, rollout

    def timed(owner, name: str, phase: str) -> None:
        inner = getattr(owner, name)

        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                clock.add(phase, time.perf_counter() - start)

        setattr(owner, name, wrapper)

    timed(expert_episode, "build_closed_loop", "build")  # where collection's loops are built
    timed(frame_hold.FrameHold, "_output", "render")  # a hold renders a tick when it is first read
    record = rollout.StepRecorder._record

    def recorder(self, context):
        before = len(self.rows)
        record(self, context)
        if before == 0 and len(self.rows) == 1:  # the first row of the recording that is kept
            clock.first_row = time.perf_counter()
            clock.attempt["build_before_row"] = clock.attempt["build"]
            clock.attempt["render_before_row"] = clock.attempt["render"]

    rollout.StepRecorder._record = recorder
    add = demos.DemoWriter.add

    def write(self, episode):
        start = time.perf_counter()
        try:
            return add(self, episode)
        finally:
            clock.totals[clock.setting]["write"] += time.perf_counter() - start

    demos.DemoWriter.add = write
    expert = collect.run_expert_episode

    def attempt(*args, **kwargs):
        clock.begin()
        episode = None
        try:
            episode = expert(*args, **kwargs)
            return episode
        finally:
            clock.end(episode is not None)

    collect.run_expert_episode = attempt  # the name collect_demos calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--attempts", type=int, default=2, help="attempts per recipe group and setting (default 2)")
    parser.add_argument("--recipes", nargs="+", default=list(RECIPES))
    args = parser.parse_args()

    from sdp_drake.data_recipe import load_recipe
    from sdp_drake.demos import read_progress  # noqa: F401  (imported before instrumenting)
    from sdp_drake.systems.collect import collect_demos

    clock = Clock()
    instrument(clock)
    groups, outcomes = [], {s: [] for s in SETTINGS}
    with tempfile.TemporaryDirectory() as tmp:
        for recipe_path in args.recipes:
            recipe = load_recipe(recipe_path)
            seen: set[str] = set()
            for job in recipe.jobs:
                if job.group in seen:
                    continue
                seen.add(job.group)
                row = {"group": f"{recipe.name}/{job.group}", "task": job.task}
                for setting, images in SETTINGS.items():
                    clock.setting = setting
                    out = Path(tmp) / setting / recipe.name / job.group / f"{job.task}.hdf5"
                    out.parent.mkdir(parents=True, exist_ok=True)
                    start = time.perf_counter()
                    summary = collect_demos(replace(job, episodes=args.attempts), out, workers=1, progress=False,
                                            images=images)
                    wall = time.perf_counter() - start
                    ticks = _ticks(out)
                    outcomes[setting].append(ticks)
                    row[setting] = {"ticks": sum(ticks), "kept": summary.successes, "seconds": round(wall, 2)}
                groups.append(row)
                print(f"{row['group']:<28} {row['task']:<18} " + "  ".join(
                    f"{s}: {row[s]['kept']}/{args.attempts} kept, {row[s]['ticks']:>4} ticks, {row[s]['seconds']:6.1f} s"
                    for s in SETTINGS), flush=True)
    total = {s: {"ticks": sum(g[s]["ticks"] for g in groups), "attempts": args.attempts * len(groups),
                 "seconds": sum(g[s]["seconds"] for g in groups)} for s in SETTINGS}
    per_hour = {k: {s: round(total[s][k] / total[s]["seconds"] * 3600) for s in SETTINGS} for k in ("ticks", "attempts")}
    for rates in per_hour.values():
        rates["ratio"] = round(rates["none"] / rates["rgb"], 2)
    result = {
        "attempts_per_group": args.attempts,
        "ticks_per_hour": per_hour["ticks"],
        "attempts_per_hour": per_hour["attempts"],
        "same_outcomes": outcomes["rgb"] == outcomes["none"],
        "where_time_goes": {s: {k: round(v, 1) for k, v in clock.totals[s].items()} for s in SETTINGS},
        "groups": groups,
    }
    print(json.dumps(result))


def _ticks(path: Path) -> list[int]:
    """Each kept episode's tick count, in order (either layout)."""
    from sdp_drake.demos import demo_lengths
    from sdp_drake.state_files import is_state_file, state_file_lengths

    if not path.exists():
        return []
    return state_file_lengths(path) if is_state_file(path) else list(demo_lengths(path).values())


if __name__ == "__main__":
    main()
