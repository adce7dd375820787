"""Mid-task scenes with their frames deferred against rendered every tick, in one run.

A mid-task scene (``collect --from-skill``) records only the ticks from the expert's skill on;
with deferred frames (systems/frame_hold.py, the default) the cameras render nothing before
them. Each group of configs/data/sdp.yaml named below runs the same scenes both ways,
alternating, and the files are the same either way (tests/systems/test_frame_hold.py).

Prints one JSON object as its last line: per group, seconds per scene deferred and rendering
every tick, and their ratio (deferred / every tick).

    python benchmarks/deferred_frames.py [--scenes 3] [--seed 600]
"""

from __future__ import annotations

import argparse
import json
import time

# (task, from_skill, seconds recorded): three groups of configs/data/sdp.yaml
GROUPS = [("stack_blocks", "move up", 3.5), ("rotate_block", "close the gripper", 5.0),
          ("block_in_drawer", "move up", 4.5)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=3, help="scenes per group and setting")
    parser.add_argument("--seed", type=int, default=600, help="first scene's seed")
    args = parser.parse_args()

    from sdp_drake.skills import SKILL_INDEX
    from sdp_drake.systems.rollout import build_closed_loop, run_episode
    from sdp_drake.systems.tasks import load_task, sample_instance

    loop = build_closed_loop()
    out = {}
    for task, skill, seconds in GROUPS:
        spec, rows = load_task(task), round(seconds / loop.station.scenario.policy_period)
        total = {True: 0.0, False: 0.0}
        for i in range(-1, args.scenes):  # scene -1 warms up
            instance = sample_instance(spec, args.seed + i)
            for defer in (True, False):
                loop.defer_frames = defer
                start = time.perf_counter()
                run_episode(loop, instance, from_skill=(SKILL_INDEX[skill], 1), max_rows=rows, stop_on_success=False)
                total[defer] += (time.perf_counter() - start) if i >= 0 else 0.0
        deferred, every_tick = total[True] / args.scenes, total[False] / args.scenes
        out[f"{task} from {skill}"] = {"deferred_s": round(deferred, 2), "every_tick_s": round(every_tick, 2),
                                       "ratio": round(deferred / every_tick, 3)}
        print(task, out[f"{task} from {skill}"], flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
