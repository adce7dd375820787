"""Follow one evaluation episode tick by tick: where the policy took the gripper against where
the task's blocks were.

Runs the episode ``sdp-drake eval`` runs for (task, seed, index) and prints, every ``--every``
ticks, the policy's skill, the TCP position and yaw, the gripper opening and its command, the
position and yaw of each block the task names (by role) and of the scene's other free objects
(by name), and the drawer opening, all read from the recorded plant state (privileged
information the policy never sees). This is how the failures quoted in the README were found::

    python scripts/trace_episode.py --checkpoint models/checkpoints/sdp_default.safetensors \
        --task pick_block --seed 100 --index 0

With ``--instruction`` it runs the main job's episode instead, the one ``sdp-drake sim
--instruction I --seed S`` runs (layout and sampler seeded by S itself)::

    python scripts/trace_episode.py --checkpoint runs/sdp_scratch_all_20k/policy.safetensors \
        --instruction "put the red block in the bin" --seed 0

The last line is one JSON object: the outcome, and per tick the TCP and block positions.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from pydrake.math import RollPitchYaw

from sdp_drake.skills import SKILLS
from sdp_drake.systems.evaluate import GENERALIZATIONS, PolicySpec, closed_loop, episode_instance, prepare_policy
from sdp_drake.systems.rollout import run_episode
from sdp_drake.systems import sim_cli
from sdp_drake.systems.tasks import WorldView


def yaw_deg(pose) -> float:
    """Rotation about the world z axis of a pose, in degrees."""
    return round(float(np.degrees(RollPitchYaw(pose.rotation()).yaw_angle())), 1)


def main_job_instance(loop, instruction: str, seed: int):
    """The instance ``sdp-drake sim --instruction I --seed S`` runs, the policy reseeded as sim seeds it."""
    instance, matched = sim_cli.main_job_instance(instruction, seed)
    if matched is None:
        raise SystemExit(f"{instruction!r} is none of the tasks' instructions (see `sdp-drake tasks`)")
    prepare_policy(loop, seed)
    return instance


def trace(checkpoint: str, task: str | None, seed: int, index: int = 0, threads: int = 2,
          generalization: str = "none", instruction: str | None = None) -> dict:
    """Run the episode and read, per tick, the skill, TCP, gripper, named blocks and drawer:
    evaluation episode (task, seed, index), or with ``instruction`` the main job's of ``seed``."""
    loop = closed_loop(PolicySpec(checkpoint, scenario=GENERALIZATIONS[generalization], threads=threads))
    if instruction is None:
        instance = episode_instance(loop, task, seed, index)
    else:
        instance = main_job_instance(loop, instruction, seed)
        task, index = instance.spec.name, None
    result = run_episode(loop, instance)
    plant = loop.station.plant
    context = plant.CreateDefaultContext()
    world = WorldView(plant, context)
    blocks = {role: name for role, name in instance.roles.items() if name.endswith("_block")}
    # The scene's other free objects too, under their own names: a policy may go to the wrong one.
    blocks |= {name: name for name in instance.block_poses if name not in blocks.values()}
    ticks = []
    for t, skill, row in zip(result.times, result.skills, result.rows):
        plant.SetPositionsAndVelocities(context, row["plant_state"])
        ticks.append({"t": round(float(t), 2), "skill": SKILLS[skill],
                      "tcp": world.tcp_pose().translation().round(4).tolist(),
                      "tcp_yaw": yaw_deg(world.tcp_pose()),
                      "gripper": round(float(row["gripper_state"][0]), 4),
                      "gripper_command": round(float(row["action"][6]), 4),
                      "blocks": {role: world.body_pose(name).translation().round(4).tolist()
                                 for role, name in blocks.items()},
                      "block_yaws": {role: yaw_deg(world.body_pose(name)) for role, name in blocks.items()},
                      "drawer": round(world.drawer_opening(), 4)})
    return {"task": task, "seed": seed, "index": index, "instruction": instance.instruction, "roles": instance.roles,
            "success": bool(result.success), "duration_s": round(result.duration, 2), "ticks": ticks}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True, help="policy checkpoint, or 'expert'")
    which = ap.add_mutually_exclusive_group(required=True)
    which.add_argument("--task", help="an evaluation episode of this task")
    which.add_argument("--instruction", help="the main job's episode of this instruction (as sdp-drake sim runs it)")
    ap.add_argument("--seed", type=int, required=True,
                    help="evaluation seed (as in sdp-drake eval --seeds), or with --instruction sim's --seed")
    ap.add_argument("--index", type=int, default=0, help="episode index within the seed (evaluation episodes)")
    ap.add_argument("--every", type=int, default=5, help="print one tick in this many")
    ap.add_argument("--threads", type=int, default=2,
                    help="torch threads (sdp-drake sim uses 1: pass 1 to reproduce its episode exactly)")
    ap.add_argument("--generalization", choices=sorted(GENERALIZATIONS), default="none",
                    help="the scene, as in sdp-drake eval --generalization")
    args = ap.parse_args()
    if args.instruction is not None and args.generalization != "none":
        ap.error("--instruction runs the main job's episode, which is in the default scene: drop --generalization")

    found = trace(args.checkpoint, args.task, args.seed, args.index, args.threads, args.generalization,
                  args.instruction)
    print(f"{found['task']} seed {args.seed} episode {found['index']}: {found['instruction']!r} {found['roles']}: "
          f"{'success' if found['success'] else 'failure'} after {found['duration_s']:.1f} s")
    for tick in found["ticks"][:: args.every]:
        where = " ".join(f"{role}={np.array(p)} {tick['block_yaws'][role]:+.0f}deg"
                         for role, p in tick["blocks"].items())
        print(f"{tick['t']:5.1f}  {tick['skill']:17s} tcp={np.array(tick['tcp'])} {tick['tcp_yaw']:+.0f}deg "
              f"gripper={tick['gripper']:.3f} (command {tick['gripper_command']:.3f}) {where} "
              f"drawer={tick['drawer']:.3f}")
    print(json.dumps(found))


if __name__ == "__main__":
    main()
