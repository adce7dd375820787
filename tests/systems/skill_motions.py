"""Scripted policies for the steering tests: each chunk is a known motion of the TCP (or the
gripper) from where it is, chosen by the skill forced through ``skill_override``."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from sdp_drake.actions import pose_to_action
from sdp_drake.skills import SKILL_INDEX, SKILLS
from sdp_drake.systems.kinematics import ArmKinematics
from sdp_drake.systems.scenario import load_scenario

RISE, SHIFT, YAW_DEG, TILT_DEG = 0.03, 0.04, 30.0, 20.0  # each well past the verdicts' thresholds (2 cm, 10 deg)


def skill_target(skill: int, p: np.ndarray, R: np.ndarray, opening: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The pose and opening one chunk of ``skill`` (an index; -1: none, hold still) ends at."""
    name = SKILLS[skill] if skill >= 0 else None
    if name in ("yaw", "rotate"):  # about the world's vertical
        return p, Rotation.from_euler("z", YAW_DEG, degrees=True).as_matrix() @ R, opening
    if name == "roll":  # about the tool's x axis: the approach axis (the third column) tilts
        return p, R @ Rotation.from_euler("x", TILT_DEG, degrees=True).as_matrix(), opening
    step = {"move up": [0, 0, RISE], "move down": [0, 0, -RISE], "translate": [SHIFT, 0, 0]}.get(name, [0, 0, 0])
    grip = {"open the gripper": 0.08, "close the gripper": 0.0}.get(name, opening)
    return p + np.asarray(step, float), R, grip


class SkillMotions:
    """``obs -> chunk``: ten targets from the TCP's pose now to the forced skill's end.
    ``follow`` maps the forced skill to the one executed (None: the forced one itself)."""

    def __init__(self, follow: dict[int, int] | None = None) -> None:
        self.follow = follow
        self._kinematics: ArmKinematics | None = None

    def __call__(self, obs: dict) -> np.ndarray:
        if self._kinematics is None:
            self._kinematics = ArmKinematics(load_scenario().arm_base.transform())
        q = np.asarray(obs["proprioception"], float)
        p, R = self._kinematics.fk(q[:6])
        opening = float(q[6] + q[7])
        forced = int(obs["skill_override"])
        skill = forced if self.follow is None or forced < 0 else self.follow.get(forced, forced)
        p1, R1, g1 = skill_target(skill, p, R, opening)
        turn = Rotation.from_matrix(R1 @ R.T).as_rotvec()
        steps = []
        for s in np.linspace(0.1, 1.0, 10):
            Rs = Rotation.from_rotvec(s * turn).as_matrix() @ R
            steps.append(pose_to_action(p + s * (p1 - p), Rs, opening + s * (g1 - opening)))
        return np.stack(steps)


follows_the_forced_skill = SkillMotions()
always_moves_up = SkillMotions({i: SKILL_INDEX["move up"] for i in SKILL_INDEX.values()})
