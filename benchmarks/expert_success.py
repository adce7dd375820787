"""Success rate of the scripted expert on every task, over seeded episodes (cameras off).

Prints a Markdown table, then one JSON object as its last line:
  {"episodes": N, "success": {task: rate, ...}, "min_success": ..., "wall_s": ...}
Target: at least 0.95 on every task with 50 episodes.

    python benchmarks/expert_success.py [--episodes 50] [--workers 2] [--tasks T ...]
"""

import argparse
import json
import multiprocessing
import time

_LOOP = None


def _attempt(job: tuple[str, int]) -> tuple[str, int, bool, float]:
    global _LOOP
    from sdp_drake.systems.rollout import build_closed_loop, run_episode
    from sdp_drake.systems.scenario import load_scenario, scenario_with
    from sdp_drake.systems.tasks import load_task, sample_instance

    if _LOOP is None:
        _LOOP = build_closed_loop(scenario_with(load_scenario(), render_cameras=False))
    task, seed = job
    result = run_episode(_LOOP, sample_instance(load_task(task), seed), record=False)
    return task, seed, result.success, result.duration


def main() -> None:
    from sdp_drake.systems.collect import episode_seed
    from sdp_drake.systems.tasks import task_names

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tasks", nargs="*", default=None)
    ap.add_argument("--seed", type=int, default=1000, help="run seed (default 1000: not the demonstrations' seeds)")
    args = ap.parse_args()
    tasks = args.tasks or task_names()
    jobs = [(t, episode_seed(args.seed, i)) for t in tasks for i in range(args.episodes)]
    start = time.perf_counter()
    wins: dict[str, list[bool]] = {t: [] for t in tasks}
    durations: dict[str, list[float]] = {t: [] for t in tasks}
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for i, (task, seed, ok, duration) in enumerate(pool.imap_unordered(_attempt, jobs), 1):
            wins[task].append(ok)
            durations[task].append(duration)
            if not ok:
                print(f"  failed: {task} seed {seed}", flush=True)
            if i % 25 == 0:
                print(f"  {i}/{len(jobs)} episodes", flush=True)
    wall = time.perf_counter() - start
    print("\n| task | success | episodes | mean episode (s, simulated) |\n|---|---|---|---|")
    for t in tasks:
        rate = sum(wins[t]) / len(wins[t])
        print(f"| {t} | {rate:.0%} | {len(wins[t])} | {sum(durations[t]) / len(durations[t]):.1f} |")
    rates = {t: round(sum(w) / len(w), 3) for t, w in wins.items()}
    print(json.dumps({"episodes": args.episodes, "success": rates, "min_success": min(rates.values()),
                      "wall_s": round(wall, 1)}))


if __name__ == "__main__":
    main()
