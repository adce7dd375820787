"""Skill plans: a learned policy executing a user-given sequence of (skill, seconds).

The plan drives the policy's ``skill_override`` input: from the moment a step starts, every
chunk the policy computes is conditioned on that step's skill, whatever its router would pick.
A chunk lasts ``chunk_size`` policy ticks (1 s in the default scenario) and a forced skill
takes effect at the next chunk, so durations are best whole seconds. The episode lasts the plan
(plus nothing): its outcome says whether the plan, executed by the policy, solves the task.

    plan = parse_plan("translate:2, yaw:1, open the gripper:1, move down:2, close the gripper:1, move up:2")
    result = run_skill_plan(loop, instance, plan)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sdp_drake.skills import SKILL_INDEX, SKILLS
from sdp_drake.systems.rollout import run_episode
from sdp_drake.systems.steer import check_forceable

# A plan written by hand for pick_block, in the order the scripted expert executes it.
PICK_BLOCK_PLAN = "translate:2, yaw:1, open the gripper:1, move down:2, close the gripper:1, move up:2"
# block_in_drawer as the expert executes it on seeds 100 (episodes 0-2), each step rounded up to
# whole chunks: open the drawer by its handle, then pick the block and put it in.
BLOCK_IN_DRAWER_PLAN = ("translate:2, open the gripper:1, move down:2, close the gripper:1, translate:1, "
                        "open the gripper:1, move up:2, translate:3, yaw:1, open the gripper:1, move down:2, "
                        "close the gripper:2, move up:2, translate:3, move down:3, open the gripper:1")


@dataclass(frozen=True)
class PlanStep:
    skill: str
    seconds: float


def parse_plan(plan: str | Sequence[tuple[str, float]]) -> list[PlanStep]:
    """``"skill:seconds, ..."`` or [(skill, seconds), ...] as steps; ValueError naming a bad step."""
    items: list[tuple[str, float]] = []
    if isinstance(plan, str):
        for part in (p.strip() for p in plan.split(",")):
            name, sep, seconds = part.rpartition(":")
            if not sep:
                raise ValueError(f"skill plan step {part!r}: expected SKILL:SECONDS")
            try:
                items.append((name.strip(), float(seconds)))
            except ValueError:
                raise ValueError(f"skill plan step {part!r}: {seconds!r} is not a number of seconds") from None
    else:
        items = [(str(s), float(d)) for s, d in plan]
    if not items:
        raise ValueError("a skill plan needs at least one step")
    steps = []
    for name, seconds in items:
        if name not in SKILL_INDEX:
            raise ValueError(f"skill plan: unknown skill {name!r}; one of {', '.join(SKILLS)}")
        if not seconds > 0:
            raise ValueError(f"skill plan: {name!r} lasts {seconds} s; durations must be > 0")
        steps.append(PlanStep(name, seconds))
    return steps


def plan_schedule(steps: Sequence[PlanStep]) -> list[tuple[float, int]]:
    """(start time, skill id) of each step, the first at 0."""
    out, t = [], 0.0
    for step in steps:
        out.append((t, SKILL_INDEX[step.skill]))
        t += step.seconds
    return out


def run_skill_plan(loop, instance, steps: Sequence[PlanStep], meshcat_html: str | None = None):
    """Run ``instance`` for the plan's duration with each step's skill forced; an EpisodeResult
    whose ``success`` is the task's at the end (a success held before the end counts too)."""

    check_forceable(loop)
    total = sum(s.seconds for s in steps)
    return run_episode(loop, instance, time_limit=total, override=plan_schedule(steps), meshcat_html=meshcat_html)
