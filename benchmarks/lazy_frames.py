"""Evaluation episodes with lazy camera frames against frames rendered at every tick, in one run.

A learned policy reads the cameras once per chunk (every 10 ticks). Lazy holds
(systems/frame_hold.py, the default) render a tick's frame only when it is read, and an
evaluation that writes no video keeps no frame; eager holds render both cameras at every tick in
the main context and the recorder keeps them, as evaluation did before. Each protocol episode
runs both ways, alternating, so that a machine that slows down slows both alike.

Prints one JSON object as its last line: seconds per episode lazy and eager, their ratio
(lazy / eager), the policy ticks, and whether every episode had the same outcome, duration and
skill sequence both ways (the frames are the same, tests/systems/test_frame_hold.py).

    python benchmarks/lazy_frames.py [--tasks pick_block block_in_bin open_drawer] [--episodes 2]
"""

from __future__ import annotations

import argparse
import json
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["pick_block", "block_in_bin", "open_drawer"])
    parser.add_argument("--episodes", type=int, default=2, help="protocol episodes per task (default 2)")
    parser.add_argument("--seed", type=int, default=100, help="evaluation seed (default 100)")
    parser.add_argument("--checkpoint", default="sdp_default")
    args = parser.parse_args()

    from sdp_drake.systems.frame_hold import set_eager
    from sdp_drake.systems.policy_loop import PolicySpec, closed_loop, episode_instance
    from sdp_drake.systems.rollout import run_episode

    loop = closed_loop(PolicySpec(checkpoint=args.checkpoint, threads=1))
    wall = {"lazy": 0.0, "eager": 0.0}
    outcomes: dict[str, list] = {"lazy": [], "eager": []}
    ticks = 0
    for task in args.tasks:
        for index in range(-1 if task == args.tasks[0] else 0, args.episodes):  # episode -1 warms up
            for setting in ("lazy", "eager"):
                set_eager(loop.station, setting == "eager")
                loop.record_frames = setting == "eager"
                instance = episode_instance(loop, task, args.seed, max(index, 0))
                start = time.perf_counter()
                result = run_episode(loop, instance, time_limit=instance.spec.time_limit)
                if index >= 0:
                    wall[setting] += time.perf_counter() - start
                    outcomes[setting].append((result.success, round(result.duration, 3), result.skills.tolist()))
                    ticks += len(result.rows) if setting == "lazy" else 0
            print(task, index, outcomes["lazy"][-1][:2] if index >= 0 else "warm-up", flush=True)
    n = len(outcomes["lazy"])
    print(json.dumps({
        "episodes": n, "ticks": ticks,
        "lazy_s_per_episode": round(wall["lazy"] / n, 2), "eager_s_per_episode": round(wall["eager"] / n, 2),
        "ratio": round(wall["lazy"] / wall["eager"], 3),
        "successes": sum(o[0] for o in outcomes["lazy"]),
        "same_outcomes": outcomes["lazy"] == outcomes["eager"],
    }))


if __name__ == "__main__":
    main()
