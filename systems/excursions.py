"""Skill excursions: the expert executes one primitive skill from a state along its plan, then
undoes it and carries on.

A demonstration shows each skill only where the expert's plan uses it, so nothing in it teaches
a denoiser to execute "move up" from a hover over the bin or "yaw" while carrying (forcing a
skill there hardly changes the arm's motion: docs/skills.md). An excursion is a pair of
segments inserted between two of the plan's segments: the skill, sized to last most of a chunk
and to meet its written definition (:data:`sdp_drake.systems.steer.SKILL_DEFINITIONS`), and its
inverse back to where the arm was. Both are labelled with the skill they execute.

Where an excursion may go follows from the plan: in free space and while carrying a lifted
object any skill; right after a descent, where the fingers are at an object (a grasp, a push, a
placement), only "move up" and back down, or closing open fingers and opening them again; while
the fingers hold what is not lifted (a handle, a block on the table), only opening them and
closing again. While a lifted object is held the gripper skills are left out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from sdp_drake.skills import SKILLS
from sdp_drake.systems.expert_plans import GRASP_OPENING, Segment, Waypoint
from sdp_drake.skill_motion import Motion, executed_motion, steered
from sdp_drake.typed_config import check_at_least

# Magnitudes (drawn uniformly): one chunk lasts 1 s, the skills' nominal speeds are 0.08 m/s
# vertically, 0.15 m/s sideways, 60 deg/s and 0.08 m/s for the gripper (systems/expert.py).
RISE_M = (0.04, 0.07)
DESCENT_M = (0.03, 0.05)
TRANSLATE_M = (0.04, 0.08)
TURN_DEG = (20.0, 35.0)
ROLL_DEG = (15.0, 25.0)
EXCURSION_SECONDS = 1.0  # each way lasts at least one chunk, so a chunk that starts it is that skill alone
MIN_CLEARANCE_M = 0.09  # a descent keeps the TCP this high: a carried block stays above the others (tops ~0.05 m)
INVERSE = {"move up": "move down", "move down": "move up", "translate": "translate", "yaw": "yaw",
           "rotate": "rotate", "roll": "roll", "open the gripper": "close the gripper",
           "close the gripper": "open the gripper"}
GRIPPER_SKILLS = frozenset({"open the gripper", "close the gripper"})


@dataclass
class _Saved:
    """The waypoint an excursion starts from, kept for the way back; ``skipped``: the excursion
    had no room where it came (both its segments are left out)."""
    waypoint: Waypoint | None = None
    skipped: bool = False


def excursion(skill: str, rng: np.random.Generator, number: int = 1,
              seconds: float = EXCURSION_SECONDS) -> list[Segment]:
    """``skill`` from wherever the arm is, then its inverse back to that waypoint: excursion
    segments ``number`` and ``number + 1``, each lasting ``seconds``. A longer excursion goes
    proportionally further, at the same speed, so that every chunk starting in its first
    ``seconds - 1`` s is the skill alone. A descent with less than ``DESCENT_M[0]`` (scaled so) of
    room above ``MIN_CLEARANCE_M`` targets ``None``: the expert leaves both segments out."""
    if skill not in INVERSE:
        raise ValueError(f"unknown skill {skill!r}; choose one of {', '.join(SKILLS)}")
    check_at_least("excursion seconds", seconds, EXCURSION_SECONDS, "one chunk")
    saved = _Saved()
    sign = float(rng.choice((-1.0, 1.0)))
    size = {"move up": rng.uniform(*RISE_M), "move down": rng.uniform(*DESCENT_M),
            "translate": rng.uniform(*TRANSLATE_M), "roll": math.radians(rng.uniform(*ROLL_DEG)) * sign}.get(
        skill, math.radians(rng.uniform(*TURN_DEG)) * sign)
    scale = seconds / EXCURSION_SECONDS
    size *= scale
    heading = rng.uniform(0.0, 2.0 * math.pi)

    def go(w, last: Waypoint) -> Waypoint | None:
        saved.waypoint = last
        if skill == "move up":
            return replace(last, p=last.p + [0.0, 0.0, size])
        if skill == "move down":
            room = last.p[2] - MIN_CLEARANCE_M
            if room < DESCENT_M[0] * scale:  # e.g. rotate_block's low lift: a shorter descent is not "move down"
                saved.skipped = True
                return None
            return replace(last, p=last.p - [0.0, 0.0, min(size, room)])
        if skill == "translate":
            return replace(last, p=last.p + size * np.array([math.cos(heading), math.sin(heading), 0.0]))
        if skill == "roll":
            return replace(last, R=_axis_rotation(np.array([1.0, 0.0, 0.0]), size) @ last.R)
        if skill in ("yaw", "rotate"):  # about the approach axis: no tilt when the fingers lean (push_block's 20 deg)
            return replace(last, R=last.R @ _axis_rotation(np.array([0.0, 0.0, 1.0]), size))
        if skill == "open the gripper":
            return replace(last, opening=GRASP_OPENING)
        return replace(last, opening=0.0)

    def back(w, last: Waypoint) -> Waypoint | None:
        assert saved.waypoint is not None, "the way back runs after the excursion"
        return None if saved.skipped else saved.waypoint

    return _timed(skill, go, seconds, number) + _timed(INVERSE[skill], back, seconds, number + 1)


def _timed(skill: str, target, seconds: float, number: int) -> list[Segment]:
    """One way of an excursion lasting ``seconds``. The fingers keep their own speed and then hold
    (an opening or closing that still counts as the skill): ramped over 2 s, an opening command
    would free fingers closed on an object only after more than a second."""
    if skill not in GRIPPER_SKILLS or seconds <= EXCURSION_SECONDS:
        return [Segment(skill, target, seconds, excursion=number)]
    return [Segment(skill, target, EXCURSION_SECONDS, excursion=number),
            Segment(skill, lambda w, last: last, seconds - EXCURSION_SECONDS, excursion=number)]


def added_seconds(count: int, seconds: float) -> float:
    """How much longer ``count`` excursions of ``seconds`` each way make an episode than
    one-chunk ones: the time limit a task's expert gets on top (one-chunk ones fit its own)."""
    return 2.0 * count * max(0.0, seconds - EXCURSION_SECONDS)


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    return Rotation.from_rotvec(axis * angle).as_matrix()


def allowed_skills(plan: Sequence[Segment]) -> list[list[str]]:
    """Per gap of ``plan`` (before segment i; the last after the plan ends), the skills an
    excursion there may execute. While the fingers hold what is not lifted (a handle, a block
    not yet raised) only "open the gripper" (and closing on it again); from a descent onto an
    object until the next lift, where any other motion would push it, only "move up" (and back
    down) and, with the fingers open around nothing held, "close the gripper" (and open again).
    Of the gripper skills only the one that changes the gripper (it starts open) is allowed."""
    out: list[list[str]] = []
    near = holding = carrying = False  # fingers at an object; something held; lifted clear
    gripper_open = True
    previous: str | None = None
    for i in range(len(plan) + 1):
        no_op = "open the gripper" if gripper_open else "close the gripper"
        if holding and not carrying:  # releasing a handle or a block on the table leaves it there
            out.append(["open the gripper"])
        elif near:
            out.append(["move up"] + (["close the gripper"] if gripper_open and not holding else []))
        elif holding:
            out.append([s for s in SKILLS if s not in GRIPPER_SKILLS])
        else:
            out.append([s for s in SKILLS if s != no_op])
        if i == len(plan):
            break
        skill = plan[i].skill
        if skill == "move down":
            near = True
        elif skill == "close the gripper":
            holding, carrying, gripper_open = near or holding, False, False
        elif skill == "open the gripper":
            holding = carrying = False
            gripper_open = True
        elif skill == "move up":
            carrying = holding and previous == "close the gripper" or carrying  # a lift off the grasp: a block
            near = False
        previous = skill
    return out


def with_excursions(plan: Sequence[Segment], count: int, rng: np.random.Generator,
                    seconds: float = EXCURSION_SECONDS) -> list[Segment]:
    """``plan`` with ``count`` excursions of ``seconds`` each way inserted before distinct
    segments drawn uniformly from those where one may go, each executing a skill drawn uniformly
    from the gap's allowed ones."""
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    allowed = allowed_skills(plan)[: len(plan)]  # not after the plan: the episode ends on success
    gaps = [i for i, skills in enumerate(allowed) if skills]
    chosen = sorted(rng.choice(gaps, size=min(count, len(gaps)), replace=False).tolist()) if gaps and count else []
    out: list[Segment] = []
    for i, segment in enumerate(plan):
        if i in chosen:
            out += excursion(str(rng.choice(allowed[i])), rng, number=len(out) - i + 1, seconds=seconds)
        out.append(segment)
    return out


def excursion_starts(ticks: dict[int, int]) -> list[int]:
    """The first tick of each excursion segment, from ``tick -> segment number``."""
    first: dict[int, int] = {}
    for tick, segment in ticks.items():
        first[segment] = min(tick, first.get(segment, tick))
    return sorted(first.values())


def excursion_motions(result, chunk_ticks: int = 10) -> list[dict]:
    """Per excursion segment of an expert rollout (``run_episode(..., excursions=N)``): its skill,
    the motion of the chunk that starts it (``chunk_ticks`` rows on) and whether that motion is
    the skill by its written definition; segments too close to the end are left out."""

    skills, ee, grip = result.skills, result.series("ee_pose"), result.series("gripper_state")[:, 0]
    out = []
    for t in excursion_starts(result.excursion_ticks):
        if t + chunk_ticks >= len(skills):
            continue
        row = {"tick": t, "skill": SKILLS[int(skills[t])], **executed_motion(ee[t], grip[t], ee[t + chunk_ticks],
                                                                              grip[t + chunk_ticks])}
        row["steered"] = steered(row["skill"], Motion.from_record(row))
        out.append(row)
    return out
