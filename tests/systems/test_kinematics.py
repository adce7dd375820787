"""Pinocchio kinematics of the arm against Drake's, and the damped least-squares IK."""

from __future__ import annotations

import time

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from sdp_drake.systems.arm import add_arm, instance_state_indices
from sdp_drake.systems.kinematics import ArmKinematics

# An arbitrary, non-trivial base pose, so that the world/base transform is exercised too.
X_WB = RigidTransform(RollPitchYaw(0.0, 0.0, 0.7), [0.3, -0.2, 0.75])


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    return float(RotationMatrix(R_a @ R_b.T).ToAngleAxis().angle())


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    return ArmKinematics(X_WB)


def test_drake_and_pinocchio_fk_agree(kin: ArmKinematics) -> None:
    plant = MultibodyPlant(0.001)
    arm = add_arm(plant, Parser(plant), X_WB)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    q_index, _ = instance_state_indices(plant, arm.instance, arm.joint_names)
    lo, hi = arm.arm_limits.position_lower, arm.arm_limits.position_upper
    rng = np.random.default_rng(0)
    worst_p, worst_R = 0.0, 0.0
    for _ in range(1000):
        q_arm = rng.uniform(lo, hi)
        fingers = rng.uniform(0.0, 0.045, 2)  # they must not move the tcp
        q_instance = np.zeros(8)
        q_instance[q_index] = np.r_[q_arm, fingers]
        plant.SetPositions(context, arm.instance, q_instance)
        X = plant.CalcRelativeTransform(context, plant.world_frame(), arm.tcp_frame)
        p, R = kin.fk(q_arm)
        worst_p = max(worst_p, float(np.linalg.norm(p - X.translation())))
        worst_R = max(worst_R, rotation_angle(R, X.rotation().matrix()))
    assert worst_p < 1e-9
    assert worst_R < 1e-9


def test_ik_solves_reachable_poses_from_nearby_seeds(kin: ArmKinematics) -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = rng.uniform(kin.lower, kin.upper)
        p, R = kin.fk(q)
        seed = q + rng.normal(0.0, 0.05, 6)
        result = kin.ik(p, R, seed)
        assert result.success, (q, result)
        assert result.position_error <= 1e-4 and result.rotation_error <= 1e-3
        assert np.all(result.q >= kin.lower) and np.all(result.q <= kin.upper)
        p_ik, R_ik = kin.fk(result.q)  # the reported errors are the true ones
        assert np.linalg.norm(p_ik - p) == pytest.approx(result.position_error, abs=1e-12)
        assert rotation_angle(R_ik, R) == pytest.approx(result.rotation_error, abs=1e-9)


def test_ik_respects_joint_limits_even_from_a_seed_outside_them(kin: ArmKinematics) -> None:
    q = np.array([0.2, -1.2, 2.9, -1.6, -1.5, 0.3])  # elbow near its +pi limit
    p, R = kin.fk(q)
    seed = q.copy()
    seed[2] = 4.0  # beyond the elbow limit
    result = kin.ik(p, R, seed)
    assert np.all(result.q >= kin.lower) and np.all(result.q <= kin.upper)
    assert result.success


def test_ik_reports_an_unreachable_target(kin: ArmKinematics) -> None:
    q = np.array([0.0, -1.5, 1.5, -1.57, -1.57, 0.0])
    p, R = kin.fk(q)
    result = kin.ik(p + np.array([2.0, 0.0, 0.0]), R, q)
    assert not result.success
    assert result.position_error > 0.5  # the UR5e reaches ~0.85 m; the target is 2 m out
    assert np.all(np.isfinite(result.q))
    assert np.all(result.q >= kin.lower) and np.all(result.q <= kin.upper)


def test_ik_warm_started_chunk_is_fast(kin: ArmKinematics) -> None:
    q = np.array([0.0, -1.5, 1.5, -1.57, -1.57, 0.0])
    p0, R0 = kin.fk(q)
    targets = [(p0 + np.array([0.01, 0.005, -0.01]) * i, RotationMatrix.MakeZRotation(0.02 * i).matrix() @ R0) for i in range(1, 11)]
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        seed = q
        for p, R in targets:
            result = kin.ik(p, R, seed)
            assert result.success
            seed = result.q
        best = min(best, time.perf_counter() - start)
    # ~1-2 ms here; the bound leaves room for a loaded CI machine.
    assert best < 0.05
