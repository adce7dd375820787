"""The scripted expert's plans: every task as a list of :class:`Segment` s, one primitive skill
each, and the waypoints that reach a segment's target at the skill's nominal speed.

A segment's target is computed when the segment starts (from the world at that moment and the
last commanded waypoint); :class:`~sdp_drake.systems.expert.ScriptedExpert` executes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from scipy.spatial.transform import Rotation, Slerp

from sdp_drake.actions import R_DOWN
from sdp_drake.systems.tasks import BLOCK_SIZE, TaskInstance, WorldView, load_task_file, sample_instance, yaw_mod_90

# Nominal speeds (per second) of the skills; well inside the arm's limits.
# Nominal speeds (per second) of the skills; well inside the arm's limits.
LINEAR_SPEED = {"translate": 0.15, "move up": 0.08, "move down": 0.08}
ANGULAR_SPEED = math.radians(60.0)
GRIPPER_SPEED = 0.08
GRASP_OPENING = 0.075
# Waypoints of rest added after the gripper closes or opens, for the grasp to settle.
GRIPPER_DWELL = 3


@dataclass(frozen=True)
class Waypoint:
    p: np.ndarray          # TCP position, world
    R: np.ndarray          # TCP rotation, world
    opening: float


Target = Callable[[WorldView, Waypoint], Waypoint | None]  # None: an excursion with no room, left out


@dataclass(frozen=True)
class Segment:
    skill: str
    target: Target
    min_seconds: float = 0.0  # spread the motion over at least this long (a skill excursion's chunk)
    excursion: int = 0  # > 0: the n-th segment not of the plan, a skill from where the arm is (systems/excursions.py)


def interpolate(start: Waypoint, goal: Waypoint, skill: str, dt: float, min_seconds: float = 0.0) -> list[Waypoint]:
    """Waypoints from ``start`` (excluded) to ``goal`` (included), one per ``dt`` at the skill's
    speed, or slower to last ``min_seconds``."""
    dist = float(np.linalg.norm(goal.p - start.p))
    angle = float(np.linalg.norm(Rotation.from_matrix(goal.R @ start.R.T).as_rotvec()))
    duration = max(dist / LINEAR_SPEED.get(skill, 0.15), angle / ANGULAR_SPEED,
                   abs(goal.opening - start.opening) / GRIPPER_SPEED, min_seconds)
    n = max(1, math.ceil(duration / dt - 1e-9))
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([start.R, goal.R])))
    out = []
    for i in range(1, n + 1):
        s = i / n
        out.append(Waypoint(start.p + s * (goal.p - start.p), slerp([s]).as_matrix()[0],
                            start.opening + s * (goal.opening - start.opening)))
    if skill in ("close the gripper", "open the gripper"):
        out += [goal] * GRIPPER_DWELL
    return out


# -- target builders ----------------------------------------------------------------------

def _yawed(yaw: float) -> np.ndarray:
    return RotationMatrix.MakeZRotation(yaw).matrix() @ R_DOWN


def _current_yaw(R: np.ndarray) -> float:
    R0 = R @ R_DOWN.T
    return math.atan2(R0[1, 0], R0[0, 0])


def _grasp_yaw(X: RigidTransform, current_yaw: float) -> float:
    """Jaw yaw aligned with the block's faces; of the 90-degree-symmetric choices, the nearest."""
    base = math.radians(yaw_mod_90(X.rotation()))
    options = [base + k * math.pi / 2 for k in range(-3, 4)]
    # the jaws are symmetric under a half turn, so keep within [-pi/2, pi/2]
    options = [o for o in options if -math.pi / 2 - 1e-9 <= o <= math.pi / 2 + 1e-9]
    return min(options, key=lambda o: abs(o - current_yaw))


def above_object(name: str, height: float, body: str | None = None, offset=(0.0, 0.0, 0.0)) -> Target:
    def target(w: WorldView, last: Waypoint) -> Waypoint:
        X = w.body_pose(name, body)
        p = X @ np.asarray(offset, float) if body else X.translation() + np.asarray(offset, float)
        return replace(last, p=np.array([p[0], p[1], p[2] + height]))
    return target


def vertical_to(z_fn: Callable[[WorldView, Waypoint], float]) -> Target:
    return lambda w, last: replace(last, p=np.array([last.p[0], last.p[1], z_fn(w, last)]))


def relative_z(dz: float) -> Target:
    return vertical_to(lambda w, last: last.p[2] + dz)


def shift(dxyz) -> Target:
    return lambda w, last: replace(last, p=last.p + np.asarray(dxyz, float))


def gripper(opening: float) -> Target:
    return lambda w, last: replace(last, opening=opening)


def yaw_to_object(name: str) -> Target:
    def target(w: WorldView, last: Waypoint) -> Waypoint:
        return replace(last, R=_yawed(_grasp_yaw(w.body_pose(name), _current_yaw(last.R))))
    return target


def yaw_to(yaw: float) -> Target:
    """Yaw the jaws to ``yaw``, or to ``yaw + pi`` if nearer (the jaws are symmetric)."""
    def target(w: WorldView, last: Waypoint) -> Waypoint:
        now = _current_yaw(last.R)
        best = min((yaw + k * math.pi for k in (-2, -1, 0, 1, 2)), key=lambda o: abs(o - now))
        return replace(last, R=_yawed(best))
    return target


def turn(axis: str, angle: float) -> Target:
    """Rotate the TCP about a world axis through the TCP (roll: x, rotate/yaw: z)."""
    R_delta = {"x": RotationMatrix.MakeXRotation, "z": RotationMatrix.MakeZRotation}[axis](angle).matrix()
    return lambda w, last: replace(last, R=R_delta @ last.R)


# -- plans --------------------------------------------------------------------------------

def _pick(block: str) -> list[Segment]:
    return [
        Segment("translate", above_object(block, 0.10)),
        Segment("yaw", yaw_to_object(block)),
        Segment("open the gripper", gripper(GRASP_OPENING)),
        Segment("move down", vertical_to(lambda w, last: w.body_pose(block).translation()[2] + 0.002)),
        Segment("close the gripper", gripper(0.0)),
        Segment("move up", relative_z(0.12)),
    ]


def _place(over: Target, release_z: float) -> list[Segment]:
    return [
        Segment("translate", over),
        Segment("move down", vertical_to(lambda w, last: release_z)),
        Segment("open the gripper", gripper(GRASP_OPENING)),
        Segment("move up", relative_z(0.10)),
    ]


def _bin_slot(dx: float) -> Target:
    return above_object("bin", 0.16, offset=(dx, 0.0, 0.0))


def plan_pick(inst: TaskInstance) -> list[Segment]:
    return _pick(inst.roles["block"])


def plan_block_in_bin(inst: TaskInstance) -> list[Segment]:
    return _pick(inst.roles["block"]) + _place(_bin_slot(0.0), 0.085)


def plan_two_in_bin(inst: TaskInstance) -> list[Segment]:
    return (_pick(inst.roles["block"]) + _place(_bin_slot(-0.045), 0.085)
            + _pick(inst.roles["block2"]) + _place(_bin_slot(0.045), 0.085))


def plan_stack(inst: TaskInstance) -> list[Segment]:
    base = inst.roles["base"]
    release = lambda w: w.body_pose(base).translation()[2] + BLOCK_SIZE + 0.006  # noqa: E731
    return _pick(inst.roles["block"]) + [
        Segment("translate", above_object(base, BLOCK_SIZE + 0.07)),
        Segment("move down", vertical_to(lambda w, last: release(w))),
        Segment("open the gripper", gripper(GRASP_OPENING)),
        Segment("move up", relative_z(0.10)),
    ]


def plan_push(inst: TaskInstance) -> list[Segment]:
    block = inst.roles["block"]
    sign = 1.0 if inst.choices["side"] == "left" else -1.0
    return [
        Segment("close the gripper", gripper(0.0)),
        Segment("translate", above_object(block, 0.10, offset=(0.0, -sign * 0.065, 0.0))),
        # Lean the fingers back from the push direction, like a spatula.
        Segment("roll", turn("x", -sign * math.radians(20.0))),
        Segment("move down", vertical_to(lambda w, last: 0.028)),
        Segment("translate", shift((0.0, sign * 0.14, 0.0))),
        Segment("move up", relative_z(0.10)),
    ]


def plan_rotate(inst: TaskInstance) -> list[Segment]:
    block = inst.roles["block"]
    return _pick(block)[:-1] + [
        Segment("move up", relative_z(0.03)),
        Segment("rotate", turn("z", math.radians(45.0))),
        Segment("move down", relative_z(-0.028)),
        Segment("open the gripper", gripper(GRASP_OPENING)),
        Segment("move up", relative_z(0.10)),
    ]


HANDLE = (-0.145, 0.0, 0.09)   # the handle bar in the drawer's frame (drawer_cabinet.sdf)


def _open_drawer() -> list[Segment]:
    return [
        Segment("translate", above_object("drawer_cabinet", 0.10, body="drawer", offset=HANDLE)),
        Segment("yaw", yaw_to(math.pi / 2)),
        Segment("open the gripper", gripper(0.04)),
        Segment("move down", vertical_to(lambda w, last: (w.body_pose("drawer_cabinet", "drawer") @ np.array(HANDLE))[2])),
        Segment("close the gripper", gripper(0.0)),
        Segment("translate", shift((-0.14, 0.0, 0.0))),
        Segment("open the gripper", gripper(0.04)),
        Segment("move up", relative_z(0.10)),
    ]


def plan_open_drawer(inst: TaskInstance) -> list[Segment]:
    return _open_drawer()


def plan_close_drawer(inst: TaskInstance) -> list[Segment]:
    return [
        Segment("close the gripper", gripper(0.0)),
        Segment("translate", above_object("drawer_cabinet", 0.08, body="drawer", offset=(HANDLE[0] - 0.035, 0.0, HANDLE[2]))),
        Segment("move down", vertical_to(lambda w, last: (w.body_pose("drawer_cabinet", "drawer") @ np.array(HANDLE))[2])),
        Segment("translate", lambda w, last: replace(last, p=last.p + [w.drawer_opening() + 0.01, 0.0, 0.0])),
        Segment("move up", relative_z(0.10)),
    ]


def plan_block_in_drawer(inst: TaskInstance) -> list[Segment]:
    inside = (-0.035, 0.0, 0.012 + BLOCK_SIZE / 2 + 0.004)   # on the drawer floor, drawer frame
    return _open_drawer() + _pick(inst.roles["block"]) + [
        Segment("translate", above_object("drawer_cabinet", 0.20, body="drawer", offset=inside)),
        Segment("move down", vertical_to(lambda w, last: (w.body_pose("drawer_cabinet", "drawer") @ np.array(inside))[2] + 0.01)),
        Segment("open the gripper", gripper(GRASP_OPENING)),
        Segment("move up", relative_z(0.12)),
    ]


PLANS: dict[str, Callable[[TaskInstance], list[Segment]]] = {
    "pick": plan_pick,
    "block_in_bin": plan_block_in_bin,
    "two_in_bin": plan_two_in_bin,
    "stack": plan_stack,
    "push": plan_push,
    "rotate": plan_rotate,
    "open_drawer": plan_open_drawer,
    "close_drawer": plan_close_drawer,
    "block_in_drawer": plan_block_in_drawer,
}


def plan_skills(expert: str) -> list[str]:
    """The skills a plan uses, in order of first use (for documentation)."""
    spec = next(t for t in load_task_file().tasks if t.expert == expert)
    seen: list[str] = []
    for seg in PLANS[expert](sample_instance(spec, 0)):
        if seg.skill not in seen:
            seen.append(seg.skill)
    return seen
