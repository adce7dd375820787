"""Skill plans: parsing, the schedule, and a closed loop whose chunks follow the plan."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sdp_drake.skills import SKILL_INDEX
from sdp_drake.systems.skill_plan import PICK_BLOCK_PLAN, PlanStep, parse_plan, plan_schedule, run_skill_plan

REPO = Path(__file__).resolve().parents[2]


def test_parse_and_schedule() -> None:
    steps = parse_plan(PICK_BLOCK_PLAN)
    assert steps[0] == PlanStep("translate", 2.0) and steps[-1] == PlanStep("move up", 2.0)
    schedule = plan_schedule(steps)
    assert [t for t, _ in schedule] == [0.0, 2.0, 3.0, 4.0, 6.0, 7.0]
    assert [s for _, s in schedule] == [SKILL_INDEX[s.skill] for s in steps]
    assert parse_plan([("yaw", 1)]) == [PlanStep("yaw", 1.0)]


@pytest.mark.parametrize("plan, message", [
    ("jump:1", "unknown skill 'jump'"), ("yaw", "expected SKILL:SECONDS"), ("yaw:soon", "not a number"),
    ("yaw:0", "durations must be > 0"), ([], "at least one step"),
])
def test_bad_plans_name_the_step(plan, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_plan(plan)


def test_the_policy_executes_the_plan_chunk_by_chunk() -> None:
    """The shipped policy under a plan: every chunk's skill is the plan's, tick for tick (one
    chunk of delay at most where a step starts mid-chunk), whatever the router would choose."""
    import torch

    torch.set_num_threads(1)
    from sdp_drake.systems.policy_loop import PolicySpec, closed_loop
    from sdp_drake.systems.scene import episode_seed, make_instance, scene_of
    from sdp_drake.systems.tasks import load_task

    loop = closed_loop(PolicySpec(checkpoint=str(REPO / "models" / "checkpoints" / "sdp_default.safetensors")))
    instance = make_instance(load_task("pick_block"), episode_seed(100, 0), scene_of(loop.station.scenario))
    plan = parse_plan("translate:2, yaw:1, open the gripper:1")
    result = run_skill_plan(loop, instance, plan)
    skills = np.asarray(result.skills)
    assert len(skills) == 40  # 4 s of 0.1 s ticks
    want = np.repeat([SKILL_INDEX[s.skill] for s in plan], [int(10 * s.seconds) for s in plan])
    assert (skills == want).mean() == 1.0
    with pytest.raises(ValueError, match="learned policy"):
        from sdp_drake.systems.rollout import build_closed_loop

        run_skill_plan(build_closed_loop(), instance, plan)


def _plan_motions(policy_name: str, plan: list[PlanStep]) -> list[bool]:
    """Per step of ``plan`` run by a scripted policy of skill_motions.py: whether the arm's
    executed motion over the step (the station's ee_pose and gripper) is that step's skill."""
    from sdp_drake.skill_motion import Motion, executed_motion, steered
    from sdp_drake.systems.policy_system import callable_policy_factory, resolve_policy
    from sdp_drake.systems.rollout import build_closed_loop
    from sdp_drake.systems.scene import episode_seed, make_instance, scene_of
    from sdp_drake.systems.tasks import load_task

    fn = resolve_policy(f"{Path(__file__).with_name('skill_motions.py')}:{policy_name}")
    loop = build_closed_loop(policy_factory=callable_policy_factory(fn))
    instance = make_instance(load_task("pick_block"), episode_seed(100, 0), scene_of(loop.station.scenario))
    rows = run_skill_plan(loop, instance, plan).rows
    verdicts, start = [], 0
    for step in plan:
        end = min(start + int(10 * step.seconds), len(rows) - 1)
        a, b = rows[start], rows[end]
        motion = executed_motion(a["ee_pose"], a["gripper_state"][0], b["ee_pose"], b["gripper_state"][0])
        verdicts.append(steered(step.skill, Motion.from_record(motion)))
        start = end
    return verdicts


def test_a_plan_moves_the_arm_as_its_skills() -> None:
    """Known answers: a policy that does the forced skill executes each step as that skill; one
    that always moves up executes only the plan's "move up" as its skill."""
    plan = parse_plan("move up:1, translate:1, yaw:1, move down:1, close the gripper:1")
    assert _plan_motions("follows_the_forced_skill", plan) == [True] * 5
    assert _plan_motions("always_moves_up", plan) == [True, False, False, False, False]
