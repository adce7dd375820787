"""The written per-skill definitions of steerability, on constructed motions with known answers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sdp_drake.skills import SKILLS
from sdp_drake.systems.eval_job import EvalJob
from sdp_drake.systems.evaluate import evaluate
from sdp_drake.skill_motion import SKILL_DEFINITIONS, Motion, steerability, steered, turn_angles

STILL_OPEN = dict(opening_before=0.03, opening_after=0.03)


def motion(dp=(0.0, 0.0, 0.0), yaw=0.0, tilt=0.0, before=0.03, after=0.03) -> Motion:
    return Motion(tuple(dp), yaw, tilt, before, after)


CASES = {  # motion -> the skills it is, by the definitions
    "rise": (motion(dp=(0.004, 0.0, 0.03)), {"move up"}),
    "rise while sliding": (motion(dp=(0.02, 0.0, 0.03)), set()),
    "descend": (motion(dp=(0.0, 0.003, -0.025)), {"move down"}),
    "slide": (motion(dp=(0.03, -0.02, 0.002)), {"translate"}),
    "turn": (motion(yaw=25.0), {"yaw", "rotate"}),
    "tilt": (motion(tilt=15.0), {"roll"}),
    "close": (motion(before=0.07, after=0.0), {"close the gripper"}),
    "close on a block": (motion(before=0.05, after=0.046), {"close the gripper"}),
    "open": (motion(before=0.0, after=0.07), {"open the gripper"}),
    "stay open": (motion(before=0.07, after=0.07), {"open the gripper"}),
    "stay closed": (motion(before=0.002, after=0.001), {"close the gripper"}),
    "nothing": (motion(), set()),
}


@pytest.mark.parametrize("name", CASES)
def test_definitions_on_constructed_motions(name: str) -> None:
    m, want = CASES[name]
    assert {s for s in SKILLS if steered(s, m)} == want


def test_every_skill_has_a_definition_in_words() -> None:
    assert list(SKILL_DEFINITIONS) == list(SKILLS) and all(text for text, _ in SKILL_DEFINITIONS.values())


def test_turn_angles_against_scipy_rotations() -> None:
    down = Rotation.from_euler("x", 180, degrees=True)  # approach axis pointing down
    for yaw, tilt in ((30.0, 0.0), (-50.0, 0.0), (0.0, 12.0), (170.0, 0.0)):
        after = Rotation.from_euler("z", yaw, degrees=True) * down * Rotation.from_euler("y", tilt, degrees=True)
        y, t = turn_angles(down.as_matrix(), after.as_matrix())
        assert t == pytest.approx(tilt, abs=1e-6)
        if tilt == 0.0:
            assert y == pytest.approx(yaw, abs=1e-6)


def test_steerability_counts_and_intervals() -> None:
    rows = [{"forced_name": "move up", "steered": s} for s in (True, True, False)] + \
           [{"forced_name": "yaw", "steered": True}]
    out = steerability(rows)
    assert out["per_skill"]["move up"]["steered"] == 2 and out["per_skill"]["move up"]["branches"] == 3
    assert out["overall"]["rate"] == pytest.approx(0.75)
    lo, hi = out["per_skill"]["move up"]["ci95"]
    assert lo < 2 / 3 < hi
    assert math.isnan(out["per_skill"]["roll"]["rate"])


def test_steer_matrix_rows_are_what_the_forced_motions_were(tmp_path) -> None:
    from sdp_drake.systems.steer import plot_steer_matrix, steer_matrix

    def branch(skill: str, m: Motion) -> dict:
        return {"forced": SKILLS.index(skill), "forced_name": skill, "executed_dp": list(m.dp), "yaw_deg": m.yaw_deg,
                "tilt_deg": m.tilt_deg, "opening_before_m": m.opening_before, "opening_after_m": m.opening_after}

    rows = [branch("move up", motion(dp=(0, 0, 0.03))), branch("move up", motion()), branch("yaw", motion(yaw=20))]
    m = steer_matrix(rows)
    up, yaw = SKILLS.index("move up"), SKILLS.index("yaw")
    assert m[up, up] == 0.5 and m[up].sum() == 0.5
    assert m[yaw, yaw] == 1.0 and m[yaw, SKILLS.index("rotate")] == 1.0  # they share a definition
    assert np.isnan(m[SKILLS.index("roll")]).all()  # never forced
    plot_steer_matrix(rows, str(tmp_path / "s.png"))
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fork_moments_differ_between_tasks_that_share_an_instance_seed() -> None:
    from sdp_drake.systems.steer import steer_rng, steer_times

    def moments(task: str) -> list[float]:
        return steer_times(steer_rng(task, 1234), duration=10.0, k=3)

    assert moments("pick_block") == moments("pick_block")  # seeded: reruns fork at the same moments
    assert moments("pick_block") != moments("open_drawer")
    assert all(0.1 <= t <= 9.0 for t in moments("open_drawer"))  # a chunk before the end


def _steer_scripted(tmp_path, name: str) -> dict:
    """``eval --steer 2`` over one pick_block episode of a scripted policy of skill_motions.py."""
    policy = f"{Path(__file__).with_name('skill_motions.py')}:{name}"
    job = EvalJob(policy=policy, tasks=("pick_block",), episodes=1, seeds=(0,), time_limit=2.5, steer=2)
    return evaluate(job, tmp_path / name, progress=False)["steer"]


def test_steering_verdicts_of_a_policy_that_does_each_forced_skill(tmp_path) -> None:
    """Known answer: a policy whose chunk is the forced skill's motion steers in every branch."""
    steer = _steer_scripted(tmp_path, "follows_the_forced_skill")
    assert {s: (r["steered"], r["branches"]) for s, r in steer["per_skill"].items()} == {s: (2, 2) for s in SKILLS}
    assert steer["overall"]["rate"] == 1.0


def test_steering_verdicts_of_a_policy_that_always_moves_up(tmp_path) -> None:
    """Known answer: moving up is "move up", and, the gripper staying open (0.08 m from home),
    "open the gripper"; it is no other skill. 4 of 16 branches."""
    steer = _steer_scripted(tmp_path, "always_moves_up")
    steered = {s: r["steered"] for s, r in steer["per_skill"].items()}
    assert steered == {s: 2 if s in ("move up", "open the gripper") else 0 for s in SKILLS}
    assert (steer["overall"]["steered"], steer["overall"]["branches"]) == (4, 16)
