"""Episodes per hour of the closed loop: today's settings against the new defaults, in one run,
on the same task instances (the protocol's first episodes of each task), and where the time goes.

Prints one JSON object as its last line:
  expert_no_cameras      episodes/hour of the scripted expert with no cameras (settings agree)
  expert_cameras, sdp    {"today": eph, "new": eph, "ratio": new / today}
  same_outcomes          the shipped sdp's per-episode success, new against today (must be true)
  where_time_goes        {"today": {...}, "new": {...}}: fractions of the sdp episodes' wall time
                         in plant step + framework (C++), rendering, policy inference, controller
                         (IK, toppra, its per-step output), other Python (policy glue, recorder)

"today" is the station as it was: each camera's depth image held at the policy rate, so rendered
at every tick although no policy reads it. "new" is the default: depth rendered only when read.

    python benchmarks/episode_throughput.py [--tasks pick_block block_in_bin open_drawer] [--seed 100]

Rendering is the per-tick difference between the expert with and without cameras (its actions do
not depend on the images), applied to the sdp's ticks; inference is the policy's own timer; the
controller and other Python come from one profiled pass (cProfile: the callbacks Drake's
simulator calls), so they carry the profiler's overhead; plant + framework is what is left of
the time inside ``Simulator.AdvanceTo``.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time
from collections.abc import Callable

SETTINGS = ("today", "new")
# Which callbacks of the profiled run count as what, by the file they are defined in.
CONTROLLER_FILES = ("systems/controller.py",)


def _scenario(setting: str, cameras: bool = True):
    from sdp_drake.systems.scenario import load_scenario, scenario_with

    scenario = load_scenario()
    for cam in scenario.cameras:
        cam.sample_depth = setting == "today"
    return scenario if cameras else scenario_with(scenario, render_cameras=False)


def _run(loop, instances: list[tuple[str, int]], seed: int) -> tuple[float, list[bool], int, float]:
    """Wall seconds, successes, policy ticks and inference seconds of the episodes."""
    from sdp_drake.systems.policy_loop import episode_instance
    from sdp_drake.systems.rollout import run_episode

    wall, successes, ticks, inference = 0.0, [], 0, 0.0
    for task, index in instances:
        instance = episode_instance(loop, task, seed, index)
        start = time.perf_counter()
        result = run_episode(loop, instance, record=False)
        wall += time.perf_counter() - start
        successes.append(bool(result.success))
        ticks += round(result.duration / loop.station.scenario.policy_period)
        inference += float(sum(getattr(loop.policy, "inference_times", [])))
    return wall, successes, ticks, inference


def _eph(wall: float, episodes: int) -> float:
    return round(3600.0 * episodes / wall, 1)


def _callback_seconds(stats: pstats.Stats, in_file: Callable[[str], bool]) -> float:
    """Cumulative seconds of the Python callbacks the simulator called directly, in matching files."""
    total = 0.0
    for (file, _, _), (_, _, _, _, callers) in stats.stats.items():
        if not in_file(file):
            continue
        for (_, _, caller), (_, _, _, cumtime) in callers.items():
            if "AdvanceTo" in caller:
                total += cumtime
    return total


def _advance_to_self_seconds(stats: pstats.Stats) -> float:
    """Seconds inside Simulator.AdvanceTo itself: C++ (plant, rendering, framework), no Python."""
    return sum(tt for (_, _, name), (_, _, tt, _, _) in stats.stats.items() if "AdvanceTo" in name)


def _where_time_goes(loop, instances, seed: int, render_per_tick: float) -> dict[str, float]:
    profiler = cProfile.Profile()
    profiler.enable()
    wall, _, ticks, inference = _run(loop, instances, seed)
    profiler.disable()
    stats = pstats.Stats(profiler)
    cpp = _advance_to_self_seconds(stats)
    rendering = min(render_per_tick * ticks, cpp)
    controller = _callback_seconds(stats, lambda f: f.endswith(CONTROLLER_FILES))
    python_other = max(wall - cpp - controller - inference, 0.0)
    parts = {"plant_and_framework": cpp - rendering, "rendering": rendering, "inference": inference,
             "controller": controller, "python_other": python_other}
    return {k: round(v / wall, 3) for k, v in parts.items()}


def main() -> None:
    from sdp_drake.systems.rollout import build_closed_loop, expert_factory
    from sdp_drake.systems.sdp_policy import SHIPPED_CHECKPOINT, sdp_policy_factory

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=["pick_block", "block_in_bin", "open_drawer"])
    ap.add_argument("--episodes", type=int, default=1, help="protocol episodes per task (default 1)")
    ap.add_argument("--seed", type=int, default=100, help="evaluation seed of the instances (default 100)")
    ap.add_argument("--checkpoint", default=str(SHIPPED_CHECKPOINT))
    args = ap.parse_args()
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    instances = [(task, i) for task in args.tasks for i in range(args.episodes)]
    n = len(instances)

    loops = {"expert_no_cameras": build_closed_loop(_scenario("new", cameras=False), expert_factory)}
    for setting in SETTINGS:
        loops[f"expert_{setting}"] = build_closed_loop(_scenario(setting), expert_factory)
        loops[f"sdp_{setting}"] = build_closed_loop(_scenario(setting), sdp_policy_factory(args.checkpoint))
    for loop in loops.values():
        _run(loop, instances[:1], args.seed)  # warm-up: first-use costs of Drake, toppra, torch
    # Episode by episode, every loop in turn: a machine that slows down slows all of them alike.
    wall, ticks, outcomes = dict.fromkeys(loops, 0.0), dict.fromkeys(loops, 0), {k: [] for k in loops}
    for instance in instances:
        for key, loop in loops.items():
            w, ok, t, _ = _run(loop, [instance], args.seed)
            wall[key] += w
            ticks[key] += t
            outcomes[key] += ok
    result: dict = {"expert_no_cameras": _eph(wall["expert_no_cameras"], n), "expert_cameras": {}, "sdp": {}}
    render_per_tick = {}
    for setting in SETTINGS:
        result["expert_cameras"][setting] = _eph(wall[f"expert_{setting}"], n)
        result["sdp"][setting] = _eph(wall[f"sdp_{setting}"], n)
        render_per_tick[setting] = max(wall[f"expert_{setting}"] / ticks[f"expert_{setting}"]
                                       - wall["expert_no_cameras"] / ticks["expert_no_cameras"], 0.0)
    sdp_loops = {s: loops[f"sdp_{s}"] for s in SETTINGS}
    outcomes = {s: outcomes[f"sdp_{s}"] for s in SETTINGS}
    for key in ("expert_cameras", "sdp"):
        result[key]["ratio"] = round(result[key]["new"] / result[key]["today"], 2)
    result["same_outcomes"] = outcomes["today"] == outcomes["new"]
    result["sdp_successes"] = sum(outcomes["new"])
    result["where_time_goes"] = {s: _where_time_goes(sdp_loops[s], instances, args.seed, render_per_tick[s])
                                 for s in SETTINGS}
    result.update(episodes=n, tasks=args.tasks, seed=args.seed)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
