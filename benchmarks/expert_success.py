"""Success rate of the scripted expert on every task, over seeded episodes (cameras off).

Prints a Markdown table, then one JSON object as its last line:
  {"episodes": N, "success": {task: rate, ...}, "min_success": ..., "wall_s": ...}
Target: at least 0.95 on every task with 50 episodes.

With ``--excursions N`` the expert also executes N single skills per episode from states along
its plan (systems/excursions.py), each way lasting ``--excursion-seconds`` (default 1), and the
JSON adds "excursions": per skill, how many of the chunks that start an excursion meet the skill's
written definition (sdp_drake/skill_motion.py), with a 95% interval, and
"excursion_ticks": how many of every excursion tick's chunks (those training conditions on) do.

With ``--time-step S`` the plant steps S seconds instead of the scenario's (a physics change
must keep every task at 0.95 or more; stack_blocks' success holds the tower for SETTLE_TIME).

    python benchmarks/expert_success.py [--episodes 50] [--workers 2] [--tasks T ...] [--excursions 3]
        [--excursion-seconds 2] [--time-step 0.008] [--instance-seeds 323325051 ...]

``--instance-seeds`` runs those task instances (the seeds a "failed:" line names) in place of
``--episodes`` drawn from ``--seed``.
"""

import argparse
import json
import multiprocessing
import time

_LOOP = None


def _attempt(job: tuple[str, int, int, float, float | None]) -> tuple[str, int, bool, float, list[tuple[str, bool]],
                                                                      list[bool]]:
    global _LOOP
    from sdp_drake.systems.expert import ExpertOptions
    from sdp_drake.systems.rollout import build_closed_loop, forced_skills, run_episode
    from sdp_drake.systems.scenario import load_scenario, scenario_with
    from sdp_drake.systems.tasks import load_task, sample_instance

    task, seed, excursions, seconds, time_step = job
    if _LOOP is None:
        changes = {"render_cameras": False} | ({"time_step": time_step} if time_step else {})
        _LOOP = build_closed_loop(scenario_with(load_scenario(), **changes))
    from sdp_drake.skill_motion import chunks_are_skills
    from sdp_drake.systems.excursions import added_seconds, excursion_motions

    instance = sample_instance(load_task(task), seed)
    result = run_episode(_LOOP, instance, record=excursions > 0,
                         time_limit=instance.spec.time_limit + added_seconds(excursions, seconds),  # as collection
                         expert=ExpertOptions(excursions=excursions, excursion_seconds=seconds))
    motions = [(m["skill"], m["steered"]) for m in excursion_motions(result)] if excursions else []
    ticks: list[bool] = []
    if excursions:
        forced = forced_skills(result)
        chunk = _LOOP.station.scenario.chunk_size  # ticks from a target a_{t-1} to a_{t+9}
        ticks = chunks_are_skills(result.series("action"), forced, chunk)[forced >= 0].tolist()
    return task, seed, result.success, result.duration, motions, ticks


def main() -> None:
    from sdp_drake.systems.scene import episode_seed
    from sdp_drake.systems.tasks import task_names

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tasks", nargs="*", default=None)
    ap.add_argument("--seed", type=int, default=1000, help="run seed (default 1000: not the demonstrations' seeds)")
    ap.add_argument("--excursions", type=int, default=0, help="single skills per episode (default 0: the plan alone)")
    ap.add_argument("--excursion-seconds", type=float, default=1.0, help="how long each way of one lasts (default 1)")
    ap.add_argument("--time-step", type=float, default=None, help="the plant's step in s (default: the scenario's)")
    ap.add_argument("--instance-seeds", type=int, nargs="+", default=None,
                    help="these instances of each task, as a 'failed:' line names them (default: --episodes of --seed)")
    args = ap.parse_args()
    tasks = args.tasks or task_names()
    seeds = args.instance_seeds or [episode_seed(args.seed, i) for i in range(args.episodes)]
    jobs = [(t, seed, args.excursions, args.excursion_seconds, args.time_step) for t in tasks for seed in seeds]
    start = time.perf_counter()
    wins: dict[str, list[bool]] = {t: [] for t in tasks}
    motions: list[tuple[str, bool]] = []
    ticks: list[bool] = []
    durations: dict[str, list[float]] = {t: [] for t in tasks}
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for i, (task, seed, ok, duration, found, chunks) in enumerate(pool.imap_unordered(_attempt, jobs), 1):
            motions += found
            ticks += chunks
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
    out = {"episodes": len(seeds), "success": rates, "min_success": min(rates.values()), "wall_s": round(wall, 1),
           "time_step": args.time_step}
    if args.excursions:
        from sdp_drake.stats import rate_with_interval

        per_skill = {s: [ok for name, ok in motions if name == s] for s in sorted({name for name, _ in motions})}
        out["excursions"] = {s: rate_with_interval(sum(v), len(v)) for s, v in per_skill.items()}
        out["excursions"]["all"] = rate_with_interval(sum(ok for _, ok in motions), len(motions))
        out["excursion_seconds"] = args.excursion_seconds
        out["excursion_ticks"] = rate_with_interval(sum(ticks), len(ticks))
        print("\n| skill | excursion chunks that are the skill |\n|---|---|")
        for s, r in out["excursions"].items():
            print(f"| {s} | {r} |")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
