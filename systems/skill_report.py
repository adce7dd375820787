"""`sdp-drake skill-report`: the figures of docs/skills.md for one checkpoint and instruction.

One scene, three rollouts: the policy as trained (the router decides), the scripted expert
(ground-truth skills), and the policy again with a skill forced from the moment the expert
closes the gripper (by default "move up": lifting before the grasp). Writes, in ``--out``:
``timeline.png`` (router against expert), ``router_scores.png``, ``override.png`` (TCP height
and gripper opening with and without the forced skill, and the forced run's timeline),
``prompts.png`` (the skill prompts' cosine similarities before and after training) and
``report.json`` with the numbers, among them how much the predicted chunk changes when each
skill is forced on the observation at the forcing time.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sdp_drake.analysis import (
    cosine_similarity_matrix,
    normalized_mutual_information,
    plot_router_scores,
    plot_similarity_matrices,
    plot_skill_timeline,
    plot_tcp_traces,
    skill_agreement,
)
from sdp_drake.errors import CliError
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.prompts import orthogonality_loss
from sdp_drake.policy.train import initial_model
from sdp_drake.skills import SKILLS
from sdp_drake.systems.policy_loop import PolicySpec, expert_labels, resolve_checkpoint
from sdp_drake.systems.rollout import build_closed_loop, run_episode
from sdp_drake.systems.sdp_policy import sdp_policy_factory
from sdp_drake.systems.tasks import match_instruction, sample_instance


def grasp_time(times: np.ndarray, gt_skills: np.ndarray) -> float | None:
    """When the expert first closes the gripper (None if it never does in ``gt_skills``)."""
    ticks = np.nonzero(np.asarray(gt_skills) == SKILLS.index("close the gripper"))[0]
    return float(times[ticks[0]]) if len(ticks) else None


def skill_sensitivity(model, row: dict[str, np.ndarray], instruction: str, seed: int = 0) -> list[float]:
    """For one recorded tick, the largest change of the predicted chunk (m for positions, rad
    for rotation vectors, m for the gripper) when each skill is forced instead of skill 0,
    with the same sampler noise: how much the policy's actions depend on its skill."""

    chunks = [model.predict_chunk(row["static_rgb"], row["wrist_rgb"], row["proprioception"], instruction,
                                  skill_override=s, generator=torch.Generator().manual_seed(seed))[0]
              for s in range(len(SKILLS))]
    return [float(np.abs(c - chunks[0]).max()) for c in chunks]


def skill_report(checkpoint: str | Path, instruction: str, out: str | Path, *, seed: int = 0,
                 force: str = "move up", time_limit: float | None = None) -> dict[str, Any]:
    if force not in SKILLS:
        raise ValueError(f"unknown skill {force!r}; choose one of {', '.join(SKILLS)}")
    matched = match_instruction(instruction)
    if matched is None:
        raise ValueError(f"{instruction!r} is none of the tasks' instructions (see `sdp-drake tasks`): "
                         f"the report needs the expert's ground truth")
    model = load_policy(checkpoint)
    if model.router is None:
        raise ValueError(f"variant {model.variant!r} has no router: no skills to report")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    spec, roles, choices = matched
    instance = sample_instance(spec, seed, roles=roles, choices=choices, instruction=instruction)
    loop = build_closed_loop(policy_factory=sdp_policy_factory(model, seed=seed))
    free = run_episode(loop, instance, time_limit=time_limit)
    gt = expert_labels(PolicySpec("expert", time_limit=time_limit), instance, len(free.rows))
    agreement, mapping = skill_agreement(free.skills, gt)
    plot_skill_timeline(free.times, free.skills, gt, out / "timeline.png",
                        title=f"{instruction}: router (top), expert (bottom)")
    plot_router_scores(free.times, free.series("skill_scores"), out / "router_scores.png", title=instruction)

    t_grasp = grasp_time(free.times, gt)
    t_force = t_grasp if t_grasp is not None else free.duration / 2
    sensitivity = skill_sensitivity(model, free.rows[min(int(round(t_force / free.period)), len(free.rows) - 1)],
                                    instruction, seed)
    forced = run_episode(loop, instance, time_limit=free.duration, override=(t_force, SKILLS.index(force)),
                         stop_on_success=False)
    trace = lambda r: (r.times, r.series("ee_pose"), r.series("gripper_state")[:, 0])  # noqa: E731
    plot_tcp_traces({"router decides": trace(free), f'"{force}" forced': trace(forced)}, mark_time=t_force,
                    path=out / "override.png", title=f'{instruction}: "{force}" forced at {t_force:.1f} s')

    with torch.no_grad():
        p_before = initial_model(model.cfg, model.proprio_dim).prompts.forward()
        p_after = model.prompts.forward()
    plot_similarity_matrices({"frozen CPE text features": cosine_similarity_matrix(model.prompts.text_features.numpy()),
                              "p at initialisation": cosine_similarity_matrix(p_before.numpy()),
                              "p after training": cosine_similarity_matrix(p_after.numpy())}, out / "prompts.png")
    report = {
        "checkpoint": str(checkpoint), "instruction": instruction, "seed": seed, "task": spec.name,
        "success": free.success, "duration_s": free.duration,
        "agreement": agreement, "nmi": normalized_mutual_information(free.skills, gt),
        "mapping": {SKILLS[a]: SKILLS[b] for a, b in mapping.items()},
        "grasp_time_s": t_grasp, "forced": force, "forced_at_s": t_force, "forced_success": forced.success,
        "forced_max_tcp_gap_m": float(np.abs(forced.series("ee_pose")[:, :3] - free.series("ee_pose")[:, :3]).max()),
        "skill_sensitivity_at_force": dict(zip(SKILLS, sensitivity)),
        "orth_form": model.cfg.optim.orth_form,
        "l_orth_before": float(orthogonality_loss(p_before, model.cfg.optim.orth_form)),
        "l_orth_after": float(orthogonality_loss(p_after, model.cfg.optim.orth_form)),
    }
    (out / "report.json").write_text(json.dumps(report, indent=1))
    return report


def _run(args: argparse.Namespace) -> int:
    try:
        report = skill_report(resolve_checkpoint(args.checkpoint), args.instruction, args.out, seed=args.seed,
                              force=args.force, time_limit=args.time_limit)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    print(json.dumps(report, indent=1))
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("skill-report",
                              description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", help="policy .safetensors (default: the shipped SDP checkpoint)")
    p.add_argument("--instruction", default="pick up the red block")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--force", default="move up", help="the skill forced at the grasp (default: move up)")
    p.add_argument("--time-limit", type=float, help="seconds (default: the task's)")
    p.add_argument("--out", required=True, type=Path)
    p.set_defaults(run=_run)
