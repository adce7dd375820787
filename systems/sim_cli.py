"""``sdp-drake sim``: the main job. One instruction, one closed-loop rollout of a policy in the
station, the outcome and the skill sequence printed, the skill timeline and a Meshcat HTML
recording written."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat

from sdp_drake.analysis import plot_skill_timeline
from sdp_drake.errors import CliError
from sdp_drake.policy.diffusion import check_sigma_range
from sdp_drake.provenance import project_relative, provenance
from sdp_drake.skills import SKILLS
from sdp_drake.systems.policy_loop import resolve_checkpoint
from sdp_drake.systems.renderer import add_renderer_argument, apply_renderer
from sdp_drake.systems.rollout import build_closed_loop, expert_factory, run_episode
from sdp_drake.systems.scenario import executed_steps, load_scenario, scenario_with
from sdp_drake.systems.scene import instruction_task, main_job_instance
from sdp_drake.systems.sdp_policy import add_sampler_arguments, sdp_policy_factory
from sdp_drake.systems.tasks import MEANING_THRESHOLD


def skill_segments(times: np.ndarray, skills: np.ndarray) -> list[tuple[float, float, int]]:
    """Runs of one skill: (start, end, skill id)."""
    out: list[tuple[float, float, int]] = []
    for t, s in zip(times, skills):
        if out and out[-1][2] == s:
            out[-1] = (out[-1][0], float(t), int(s))
        else:
            out.append((float(t), float(t), int(s)))
    return out


def _run(args: argparse.Namespace) -> int:
    apply_renderer(args)

    out: Path = args.out
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out} exists and is not empty; choose another --out")
    checkpoint = resolve_checkpoint(args.checkpoint)
    if not args.instruction.strip():
        raise CliError("--instruction is empty")
    if args.seed < 0:
        raise CliError(f"--seed must be >= 0, got {args.seed}")
    if args.denoise_steps is not None and args.denoise_steps < 1:
        raise CliError(f"--denoise-steps must be >= 1, got {args.denoise_steps}")
    if args.sigma_range is not None:
        check_sigma_range(*args.sigma_range)

    task = instruction_task(args.instruction)
    instance, matched = main_job_instance(args.instruction, args.seed, args.time_limit, task)
    closest = task[1]
    spec = instance.spec
    if matched is None and checkpoint == "expert":
        raise CliError(f"the scripted expert only follows the tasks' instructions (see `sdp-drake tasks`), "
                       f"not {args.instruction!r}")
    if matched is None:
        nearest = ("" if closest is None else f"; the closest task, {closest.spec.name}, is at similarity "
                   f"{closest.similarity:.2f} < {MEANING_THRESHOLD}")
        print(f"note: {args.instruction!r} lies outside the trained instructions (see `sdp-drake tasks`){nearest}; "
              f"it is tokenised like any text and the rollout runs for {args.time_limit or 30:g} s with no success check")
    else:
        _, roles, choices = matched
        how = "" if closest is None else f", by meaning: similarity {closest.similarity:.2f} to {closest.phrasing!r}"
        print(f"task: {spec.name} ({', '.join(f'{k}={v}' for k, v in {**roles, **choices}.items()) or 'no roles'}{how})")

    meshcat = Meshcat()
    if args.meshcat:
        print(f"Meshcat: {meshcat.web_url()}")
    factory = (expert_factory if checkpoint == "expert"
               else sdp_policy_factory(checkpoint, seed=args.seed, denoise_steps=args.denoise_steps,
                                    sigma_range=args.sigma_range))
    scenario = load_scenario()
    if args.execute_steps is not None:  # out of range: a ScenarioError, a one-line CLI error
        scenario = scenario_with(scenario, execute_steps=args.execute_steps)
    loop = build_closed_loop(scenario, policy_factory=factory, meshcat=meshcat)
    if args.meshcat:
        loop.simulator.set_target_realtime_rate(1.0)
    out.mkdir(parents=True, exist_ok=True)
    html = out / "recording.html"
    result = run_episode(loop, instance, meshcat_html=html, time_limit=args.time_limit or spec.time_limit)

    period, times, skills = result.period, result.times, result.skills
    segments = skill_segments(times, skills)
    timeline = out / "skill_timeline.png"
    plot_skill_timeline(times, skills, path=timeline, title=args.instruction)
    outcome = "success" if result.success else ("done (no success check)" if matched is None else "failure")
    print(f"outcome: {outcome} after {result.duration:.1f} s simulated")
    print("skills: " + " -> ".join(f"{SKILLS[s] if s >= 0 else 'none'} ({a:.1f}-{b + period:.1f} s)"
                                    for a, b, s in segments))
    summary = {"instruction": args.instruction, "task": spec.name, "success": result.success,
               "matched": None if matched is None else "phrasing" if closest is None else "meaning",
               "similarity": None if closest is None else round(closest.similarity, 4),
               "duration_s": result.duration, "checkpoint": project_relative(checkpoint), "seed": args.seed,
               "execute_steps": executed_steps(scenario), "denoise_steps": args.denoise_steps,
               "sigma_range": args.sigma_range,
               "skills": [{"skill": SKILLS[s] if s >= 0 else None, "start_s": a, "end_s": b + period}
                          for a, b, s in segments],
               "provenance": provenance(checkpoint)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {timeline}, {html}, {out / 'summary.json'}")
    if args.meshcat:
        input("Meshcat is still serving the scene; press Enter to quit. ")
    return 0 if result.success or matched is None else 1


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("sim",
                              description="Simulate one instruction in closed loop and report what the policy did.")
    p.add_argument("--instruction", required=True, help='e.g. "put the red block in the bin"')
    p.add_argument("--checkpoint", default=None,
                   help="policy checkpoint file or shipped name (sdp_default, sdp_scratch, lcdp_scratch, dp_default; "
                        "default: sdp_default); 'expert' runs the scripted expert")
    p.add_argument("--meshcat", action="store_true", help="serve the scene live in Meshcat, in real time")
    p.add_argument("--seed", type=int, default=0, help="scene layout and sampler seed (default 0)")
    p.add_argument("--time-limit", type=float, default=None,
                   help="seconds of simulated time at most (default: the task's limit; 30 s for other instructions)")
    p.add_argument("--execute-steps", type=int, default=None, metavar="N",
                   help="execute the first N actions of each chunk, then predict again (default: all)")
    add_sampler_arguments(p)
    p.add_argument("--out", type=Path, required=True, help="output folder (new or empty)")

    add_renderer_argument(p)
    p.set_defaults(run=_run)
