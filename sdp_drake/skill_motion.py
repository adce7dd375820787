"""Does a chunk's motion do a skill? Written definitions, one per skill.

A forced skill's branch (:mod:`sdp_drake.systems.steer`) records the executed motion over one
chunk: the TCP's displacement, its turn about the world's vertical, its tilt (the turn of the
approach axis), and the gripper opening before and after; training checks an excursion's action
chunks against the same definitions (:mod:`sdp_drake.policy.data`). :data:`SKILL_DEFINITIONS`
says, per skill, which motions count as that skill; :func:`steerability` turns many branches
into a rate per skill with a 95% Wilson interval.

The thresholds are the issue's where it gives them (move up: the TCP rises at least 2 cm and
moves less than 1 cm sideways; close: the opening shrinks by at least 1 cm or stops on an
object; yaw: the gripper turns at least 10 degrees about the vertical) and the same sizes for
the others. A gripper skill forced where the gripper already is in that state (closed and
staying closed, open and staying open) counts: the motion is what the skill asks for.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from sdp_drake.actions import R_DOWN
from sdp_drake.skills import SKILLS
from sdp_drake.stats import wilson_interval

MIN_MOVE = 0.02  # m: a move or translation at least this long
MAX_DRIFT = 0.01  # m: while moving less than this along the other axes
MIN_TURN = 10.0  # degrees
MAX_TURN_DRIFT = 5.0  # degrees of the other rotation while turning, or while moving
MIN_GRIP = 0.01  # m of opening change
ON_OBJECT = 0.015  # m: fingers that stop at least this far apart hold something
CLOSED = 0.005  # m: an opening this small is closed
OPEN = 0.06  # m: an opening this wide is open (the expert opens to grasp at 0.07)


@dataclass(frozen=True)
class Motion:
    """What one chunk did: TCP displacement (m, world), turn about the vertical and tilt of the
    approach axis (degrees), gripper opening before and after (m)."""

    dp: tuple[float, float, float]
    yaw_deg: float
    tilt_deg: float
    opening_before: float
    opening_after: float

    @property
    def rise(self) -> float:
        return self.dp[2]

    @property
    def sideways(self) -> float:
        return math.hypot(self.dp[0], self.dp[1])

    @property
    def still(self) -> bool:
        return max(self.sideways, abs(self.rise)) < MAX_DRIFT

    @classmethod
    def from_record(cls, r: Mapping[str, Any]) -> "Motion":
        return cls(tuple(r["executed_dp"]), float(r["yaw_deg"]), float(r["tilt_deg"]), float(r["opening_before_m"]),
                   float(r["opening_after_m"]))


def _closed(m: Motion) -> bool:
    shrink = m.opening_before - m.opening_after
    return (shrink >= MIN_GRIP or (shrink >= 0.002 and m.opening_after >= ON_OBJECT)
            or (m.opening_before <= CLOSED and m.opening_after <= CLOSED))


def _opened(m: Motion) -> bool:
    grow = m.opening_after - m.opening_before
    return grow >= MIN_GRIP or (m.opening_before >= OPEN and m.opening_after >= m.opening_before - 0.002)


def _turned_about_vertical(m: Motion) -> bool:
    return abs(m.yaw_deg) >= MIN_TURN and m.tilt_deg < MAX_TURN_DRIFT


# skill -> (the definition in words, the test)
SKILL_DEFINITIONS: dict[str, tuple[str, Callable[[Motion], bool]]] = {
    "roll": ("the approach axis tilts at least 10 degrees", lambda m: m.tilt_deg >= MIN_TURN),
    "yaw": ("the gripper turns at least 10 degrees about the vertical, tilting less than 5", _turned_about_vertical),
    "open the gripper": ("the opening grows by at least 1 cm (or stays open)", _opened),
    "move up": ("the TCP rises at least 2 cm, moving less than 1 cm sideways",
                lambda m: m.rise >= MIN_MOVE and m.sideways < MAX_DRIFT),
    "translate": ("the TCP moves at least 2 cm sideways, less than 1 cm up or down",
                  lambda m: m.sideways >= MIN_MOVE and abs(m.rise) < MAX_DRIFT),
    "close the gripper": ("the opening shrinks by at least 1 cm, or stops on an object (or stays closed)", _closed),
    "move down": ("the TCP descends at least 2 cm, moving less than 1 cm sideways",
                  lambda m: m.rise <= -MIN_MOVE and m.sideways < MAX_DRIFT),
    "rotate": ("the gripper turns at least 10 degrees about the vertical, tilting less than 5", _turned_about_vertical),
}
assert tuple(SKILL_DEFINITIONS) == SKILLS


def steered(skill: str, motion: Motion) -> bool:
    """Whether ``motion`` is ``skill`` by its written definition."""
    return SKILL_DEFINITIONS[skill][1](motion)


def steerability(branches: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """Per forced skill and overall: branches, steered count, rate and its 95% interval."""
    counts = {s: [0, 0] for s in SKILLS}
    for b in branches:
        c = counts[b["forced_name"]]
        c[0] += bool(b["steered"])
        c[1] += 1
    rows = {s: _rate(k, n) for s, (k, n) in counts.items()}
    total = [sum(c[0] for c in counts.values()), sum(c[1] for c in counts.values())]
    return {"per_skill": rows, "overall": _rate(*total)}


def _rate(k: int, n: int) -> dict[str, Any]:
    lo, hi = wilson_interval(k, n)
    return {"steered": k, "branches": n, "rate": k / n if n else float("nan"), "ci95": [lo, hi]}


def turn_angles(r_before: np.ndarray, r_after: np.ndarray) -> tuple[float, float]:
    """(yaw about world z, tilt of the approach axis), degrees, between two TCP rotation
    matrices whose third column is the approach axis."""
    tilt = math.degrees(math.acos(float(np.clip(r_before[:, 2] @ r_after[:, 2], -1.0, 1.0))))
    # the heading of the TCP's x axis in the world's horizontal plane
    def heading(r: np.ndarray) -> float:
        return math.atan2(r[1, 0], r[0, 0])
    yaw = math.degrees((heading(r_after) - heading(r_before) + math.pi) % (2 * math.pi) - math.pi)
    return yaw, tilt


def chunks_are_skills(actions: np.ndarray, labels: np.ndarray, chunk_size: int) -> np.ndarray:
    """Per tick of an episode's actions (:mod:`sdp_drake.actions`): whether the chunk from it,
    the target a_{t-1} it starts at to a_{t+k-1}, is the tick's labelled skill by its written
    definition; False where the label is -1. An excursion's skill and its way back last about one
    chunk each (:mod:`sdp_drake.systems.excursions`), so a chunk that starts inside one runs into
    the other: a "move up" from mid-way rises and comes back down."""
    out = np.zeros(len(actions), dtype=bool)
    for t in np.flatnonzero(labels >= 0):
        a0, a1 = actions[max(t - 1, 0)], actions[min(t + chunk_size - 1, len(actions) - 1)]
        out[t] = steered(SKILLS[int(labels[t])], Motion.from_record(executed_motion(a0, a0[-1], a1, a1[-1])))
    return out


def executed_motion(ee0: np.ndarray, opening0: float, ee1: np.ndarray, opening1: float) -> dict[str, Any]:
    """What the arm did between two samples of the station's ``ee_pose`` (TCP position and
    rotation vector relative to pointing down) and gripper opening: the fields of
    :meth:`Motion.from_record`, and the distance, direction and rotation beside them."""
    r0, r1 = (Rotation.from_rotvec(ee[3:6]) * Rotation.from_matrix(R_DOWN) for ee in (ee0, ee1))
    dp = np.asarray(ee1[:3], float) - np.asarray(ee0[:3], float)
    yaw, tilt = turn_angles(r0.as_matrix(), r1.as_matrix())
    norm = float(np.linalg.norm(dp))
    return {"executed_dp": dp.round(5).tolist(),
            "direction": (dp / norm).round(4).tolist() if norm > 1e-6 else [0.0, 0.0, 0.0],
            "distance_m": round(norm, 5), "rotation_deg": round(float(np.degrees((r1 * r0.inv()).magnitude())), 3),
            "yaw_deg": round(yaw, 3), "tilt_deg": round(tilt, 3), "opening_before_m": round(float(opening0), 5),
            "opening_after_m": round(float(opening1), 5), "gripper_change_m": round(float(opening1 - opening0), 5)}
