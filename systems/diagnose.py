"""``sdp-drake diagnose``: probes that explain a policy's behaviour, not part of the protocol.

``diagnose trace`` follows one episode tick by tick: where the policy took the gripper against
where the task's blocks were. It runs the episode ``sdp-drake eval`` runs for (task, seed,
index), or with ``--instruction`` the one ``sdp-drake sim --instruction I --seed S`` runs
(layout and sampler seeded by S itself), and prints, every ``--every`` ticks, the policy's
skill, the TCP position and yaw, the gripper opening and its command, the position and yaw of
each block the task names (by role) and of the scene's other free objects (by name), and the
drawer opening, all read from the recorded plant state (privileged information the policy
never sees)::

    sdp-drake diagnose trace --checkpoint models/checkpoints/sdp_default.safetensors \\
        --task pick_block --seed 100 --index 0
    sdp-drake diagnose trace --checkpoint models/checkpoints/sdp_scratch.safetensors \\
        --instruction "put the red block in the bin" --seed 0

``diagnose skill-probe`` asks whether the expert's skill can be read linearly from what a
policy already sees (:mod:`sdp_drake.policy.skill_probe`)::

    sdp-drake diagnose skill-probe --checkpoint models/checkpoints/sdp_default.safetensors \\
        models/checkpoints/lcdp_scratch.safetensors --data data/*.hdf5

``diagnose skill-gain`` writes a checkpoint whose skill FFN acts ``--gain`` times as strongly
(:mod:`sdp_drake.policy.skill_gain`), for ``sdp-drake eval --steer`` to measure::

    sdp-drake diagnose skill-gain --checkpoint runs/sdp/policy.safetensors --gain 3 \\
        --out runs/sdp_gain3.safetensors

``diagnose skill-guidance`` writes one whose forced skills are guided with ``--weight`` w: where a
skill is forced, each denoising step is D_router + w (D_forced - D_router); other chunks unchanged::

    sdp-drake diagnose skill-guidance --checkpoint runs/sdp/policy.safetensors --weight 3 \\
        --out runs/sdp_guided3.safetensors

``diagnose chunk-skills`` asks what the training data teaches a skill to mean: of the chunks
labelled with each skill (the expert's labels, and the excursions' forced skills apart), how many
are that skill by its written definition (:func:`sdp_drake.skill_motion.chunks_are_skills`), the
verdict ``eval --steer`` gives a forced chunk::

    sdp-drake diagnose chunk-skills --data data/sdp data/random data/excursions data/chains

The last line of trace, skill-probe and chunk-skills is one JSON object.
"""

from __future__ import annotations

import argparse
import glob
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydrake.math import RollPitchYaw

from sdp_drake.analysis import markdown_table
from sdp_drake.policy.skill_gain import write_guided_checkpoint, write_scaled_checkpoint
from sdp_drake.policy.skill_probe import probe_checkpoints
from sdp_drake.skill_motion import chunks_are_skills, steerability
from sdp_drake.skills import SKILLS
from sdp_drake.state_files import read_state_demos
from sdp_drake.systems.policy_loop import PolicySpec, closed_loop, episode_instance
from sdp_drake.systems.render import state_files_under
from sdp_drake.systems.rollout import prepare_policy, run_episode
from sdp_drake.systems.scene import GENERALIZATIONS, main_job_instance
from sdp_drake.systems.tasks import WorldView

DEFAULT_DATA = "data/*.hdf5"


def yaw_deg(pose) -> float:
    """Rotation about the world z axis of a pose, in degrees."""

    return round(float(np.degrees(RollPitchYaw(pose.rotation()).yaw_angle())), 1)


def trace(checkpoint: str, task: str | None, seed: int, index: int = 0, threads: int = 2,
          generalization: str = "none", instruction: str | None = None) -> dict[str, Any]:
    """Run the episode and read, per tick, the skill, TCP, gripper, named blocks and drawer:
    evaluation episode (task, seed, index), or with ``instruction`` the main job's of ``seed``
    (``index`` is then None in the result)."""

    if instruction is not None and generalization != "none":
        raise ValueError("an instruction runs the main job's episode, which is in the default scene: "
                         "drop the generalization")
    if instruction is None and task is None:
        raise ValueError("trace needs a task or an instruction")
    main_job = None if instruction is None else main_job_instance(instruction, seed)
    if main_job is not None and main_job[1] is None:
        raise ValueError(f"{instruction!r} is none of the tasks' instructions (see `sdp-drake tasks`)")
    loop = closed_loop(PolicySpec(checkpoint, scenario=GENERALIZATIONS[generalization], threads=threads))
    if main_job is None:
        instance = episode_instance(loop, task, seed, index)
        found_index: int | None = index
    else:
        instance = main_job[0]
        prepare_policy(loop, seed)  # the sampler seeded as sim seeds it
        task, found_index = instance.spec.name, None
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
    return {"task": task, "seed": seed, "index": found_index, "instruction": instance.instruction,
            "roles": instance.roles, "success": bool(result.success), "duration_s": round(result.duration, 2),
            "ticks": ticks}


def trace_lines(found: dict[str, Any], every: int) -> list[str]:
    """The human-readable trace: a header, then one line per ``every`` ticks."""
    lines = [(f"{found['task']} seed {found['seed']} episode {found['index']}: {found['instruction']!r} "
              f"{found['roles']}: {'success' if found['success'] else 'failure'} after {found['duration_s']:.1f} s")]
    for tick in found["ticks"][::every]:
        where = " ".join(f"{role}={np.array(p)} {tick['block_yaws'][role]:+.0f}deg" for role, p in tick["blocks"].items())
        lines.append(f"{tick['t']:5.1f}  {tick['skill']:17s} tcp={np.array(tick['tcp'])} {tick['tcp_yaw']:+.0f}deg "
                     f"gripper={tick['gripper']:.3f} (command {tick['gripper_command']:.3f}) {where} "
                     f"drawer={tick['drawer']:.3f}")
    return lines


def _run_trace(args: argparse.Namespace) -> int:
    found = trace(args.checkpoint, args.task, args.seed, args.index, args.threads, args.generalization,
                  args.instruction)
    print("\n".join(trace_lines(found, args.every)))
    print(json.dumps(found))
    return 0


def _run_skill_probe(args: argparse.Namespace) -> int:
    data = args.data if args.data is not None else sorted(glob.glob(DEFAULT_DATA))
    if not data:
        raise FileNotFoundError(f"no demonstrations: {DEFAULT_DATA} matched nothing; pass --data")
    torch.set_num_threads(args.threads)
    results = probe_checkpoints(args.checkpoint, data, args.stride, args.holdout,
                                report=lambda checkpoint, entry: print(checkpoint, entry, flush=True))
    print(json.dumps(results))
    return 0


def chunk_skills(paths: list[str], chunk_size: int) -> dict[str, Any]:
    """Per kind of label, ``skills`` (the expert's, where no skill is forced, as the router is
    taught) and ``forced_skills`` (the excursions'): :func:`steerability` of its labelled chunks."""
    verdicts: dict[str, list[dict[str, Any]]] = {"skills": [], "forced_skills": []}
    for path in paths:
        for demo in read_state_demos(path):
            actions, forced = demo.arrays["actions"], demo.arrays.get("forced_skills")
            labels = {"skills": demo.arrays["skills"], "forced_skills": forced}
            if forced is not None:
                labels["skills"] = np.where(forced >= 0, -1, labels["skills"])
            for kind, label in labels.items():
                if label is None:
                    continue
                ok = chunks_are_skills(actions, label, chunk_size)
                verdicts[kind] += [{"forced_name": SKILLS[int(label[t])], "steered": bool(ok[t])}
                                   for t in np.flatnonzero(label >= 0)]
    return {kind: steerability(rows) for kind, rows in verdicts.items()}


def _run_chunk_skills(args: argparse.Namespace) -> int:
    paths = sorted({str(f) for d in args.data for f in state_files_under(Path(d))})
    found = chunk_skills(paths, args.chunk)
    def cell(r: dict[str, Any]) -> str:
        return f"{r['steered']}/{r['branches']} = {100 * r['rate']:.0f}%" if r["branches"] else "-"
    rows = [[s, *(cell(found[k]["per_skill"][s]) for k in found)] for s in SKILLS]
    rows.append(["**all**", *(cell(found[k]["overall"]) for k in found)])
    print(markdown_table(["labelled skill", "expert's labels: chunk is the skill", "excursions' forced skills"], rows))
    out = {"files": paths, "chunk": args.chunk, **found}
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out))
    return 0


def _run_skill_gain(args: argparse.Namespace) -> int:
    print(write_scaled_checkpoint(args.checkpoint, args.gain, args.out))
    return 0


def _run_skill_guidance(args: argparse.Namespace) -> int:
    print(write_guided_checkpoint(args.checkpoint, args.weight, args.out))
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("diagnose",
                              description=__doc__.splitlines()[0])
    probes = p.add_subparsers(dest="probe", required=True)

    t = probes.add_parser("trace", help="follow one episode tick by tick: TCP, gripper, blocks, drawer",
                          description="Follow one episode tick by tick; the last line is one JSON object.")
    t.add_argument("--checkpoint", required=True, help="policy checkpoint, or 'expert'")
    which = t.add_mutually_exclusive_group(required=True)
    which.add_argument("--task", help="an evaluation episode of this task")
    which.add_argument("--instruction", help="the main job's episode of this instruction (as sdp-drake sim runs it)")
    t.add_argument("--seed", type=int, required=True,
                   help="evaluation seed (as in sdp-drake eval --seeds), or with --instruction sim's --seed")
    t.add_argument("--index", type=int, default=0, help="episode index within the seed (evaluation episodes)")
    t.add_argument("--every", type=int, default=5, help="print one tick in this many")
    t.add_argument("--threads", type=int, default=2,
                   help="torch threads (sdp-drake sim uses 1: pass 1 to reproduce its episode exactly)")
    t.add_argument("--generalization", choices=sorted(GENERALIZATIONS), default="none",
                   help="the scene, as in sdp-drake eval --generalization")
    t.set_defaults(run=_run_trace)

    s = probes.add_parser("skill-probe", help="can the expert's skill be read linearly from a policy's features?",
                          description="Linear probes of the expert's skill; the last line is one JSON object.")
    s.add_argument("--checkpoint", required=True, nargs="+")
    s.add_argument("--data", nargs="+", default=None, help=f"labelled demonstrations (default: {DEFAULT_DATA})")
    s.add_argument("--stride", type=int, default=5, help="probe every stride-th tick")
    s.add_argument("--holdout", type=float, default=1 / 3, help="fraction of each file's demos held out")
    s.add_argument("--threads", type=int, default=2)
    s.set_defaults(run=_run_skill_probe)

    g = probes.add_parser("skill-gain", help="a checkpoint whose skill FFN acts --gain times as strongly",
                          description="Write a checkpoint whose skill FFN output is scaled by --gain.")
    g.add_argument("--checkpoint", required=True, help="an sdp checkpoint (skill conditioning ffn)")
    g.add_argument("--gain", type=float, required=True, help="the factor (1: the checkpoint itself, 0: no skill FFN)")
    g.add_argument("--out", required=True, help="the checkpoint to write (must not exist)")
    g.set_defaults(run=_run_skill_gain)

    c = probes.add_parser("chunk-skills", help="of the data's chunks labelled with a skill, how many are that skill?",
                          description="The written skill definitions applied to the training data's labelled "
                                      "action chunks; the last line is one JSON object.")
    c.add_argument("--data", nargs="+", required=True, help="state files, or folders of them (searched recursively)")
    c.add_argument("--chunk", type=int, default=10, help="actions per chunk (the model's chunk_size)")
    c.add_argument("--out", help="also write the JSON here")
    c.set_defaults(run=_run_chunk_skills)

    w = probes.add_parser("skill-guidance", help="a checkpoint whose forced skills are guided with --weight",
                          description="Write a checkpoint whose forced skills are guided: D_router + w (D_forced - "
                                      "D_router) at each denoising step where a skill is forced.")
    w.add_argument("--checkpoint", required=True, help="a checkpoint with a router (skill, sdp)")
    w.add_argument("--weight", type=float, required=True,
                   help="w (1: the forced skill alone, as without guidance; 0: the router's skill)")
    w.add_argument("--out", required=True, help="the checkpoint to write (must not exist)")
    w.set_defaults(run=_run_skill_guidance)
