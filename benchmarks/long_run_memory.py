"""Resident memory of one worker over a long run: evaluation episodes of a checkpoint, or expert
collection attempts, in this process, one after another.

Prints the resident set size (RSS, from /proc/self/statm) after every round (one episode of each
task) and, as its last line, one JSON object: RSS after the warm-up rounds and at the end (MB),
the growth between them in percent (target: within 2%), and the episodes run.

    python benchmarks/long_run_memory.py [--rounds 12] [--warmup 2] [--mode eval|collect-rgb|collect-none]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import tempfile
from pathlib import Path

TASKS = ("block_in_bin", "block_in_drawer", "close_drawer", "open_drawer", "pick_block", "push_block",
         "rotate_block", "stack_blocks", "two_blocks_in_bin")


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=12, help="rounds of one episode per task (default 12)")
    parser.add_argument("--warmup", type=int, default=2, help="rounds before the first reading (default 2)")
    parser.add_argument("--mode", choices=("eval", "collect-rgb", "collect-none"), default="eval")
    parser.add_argument("--checkpoint", default="sdp_default")
    parser.add_argument("--seed", type=int, default=301)
    args = parser.parse_args()
    if not 0 < args.warmup < args.rounds:
        parser.error("need 0 < --warmup < --rounds")

    from sdp_drake.data_recipe import CollectJob
    from sdp_drake.systems.collect import collect_demos
    from sdp_drake.systems.evaluate import run_eval_episode
    from sdp_drake.systems.policy_loop import PolicySpec

    spec = PolicySpec(checkpoint=args.checkpoint, threads=1)
    readings = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for task in TASKS:
                if args.mode == "eval":
                    run_eval_episode(spec, task, args.seed, r)
                else:  # a file per attempt, as a recipe job writes its file
                    out = Path(tmp) / f"{task}_{r}.hdf5"
                    collect_demos(CollectJob("", task, 1, seed=args.seed + r), out, progress=False, images=args.mode == "collect-rgb")
                    out.unlink(missing_ok=True)
            gc.collect()
            readings.append(round(rss_mb(), 1))
            print(f"round {r + 1}/{args.rounds}: {readings[-1]} MB", flush=True)
    after_warmup, end = readings[args.warmup - 1], readings[-1]
    print(json.dumps({"mode": args.mode, "episodes": args.rounds * len(TASKS), "rss_mb": readings,
                      "after_warmup_mb": after_warmup, "end_mb": end,
                      "growth_percent": round(100 * (end - after_warmup) / after_warmup, 2)}))


if __name__ == "__main__":
    main()
