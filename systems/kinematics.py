"""Forward and inverse kinematics of the arm's TCP with pinocchio, from the same URDF as Drake.

Only the 6 arm joints are kinematic variables: the ``tcp`` frame hangs off the gripper palm,
so the fingers do not move it, and the model here has the finger joints locked at 0. The arm's
base sits at ``X_WB`` in the world (the pose :func:`sdp_drake.systems.arm.add_arm` welds it at),
so poses in and out are world-frame, as actions are.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from pydrake.math import RigidTransform

from sdp_drake.models import ARM_URDF

from .arm import ARM_JOINTS, FINGER_JOINTS, TCP_FRAME


@dataclass(frozen=True)
class IkResult:
    """Solution of :meth:`ArmKinematics.ik`.

    ``q`` is the best configuration found (within the joint limits) even when ``success`` is
    False; the errors are those of ``q``: metres, and radians (angle of ``R_target R(q)^T``).
    """

    q: np.ndarray
    success: bool
    position_error: float
    rotation_error: float
    iterations: int


class ArmKinematics:
    """Pinocchio model of the arm (6 joints), TCP forward kinematics and damped least-squares IK."""

    def __init__(self, X_WB: RigidTransform | None = None, urdf_path: str | Path = ARM_URDF) -> None:
        full = pin.buildModelFromUrdf(str(urdf_path))
        lock = [full.getJointId(name) for name in FINGER_JOINTS]
        self.model: pin.Model = pin.buildReducedModel(full, lock, pin.neutral(full))
        if tuple(self.model.names[1:]) != ARM_JOINTS:
            raise ValueError(f"unexpected joints in {urdf_path}: {list(self.model.names[1:])}")
        self.data: pin.Data = self.model.createData()
        self._tcp = self.model.getFrameId(TCP_FRAME)
        X = RigidTransform() if X_WB is None else X_WB
        self._R_WB = X.rotation().matrix().copy()
        self._p_WB = X.translation().copy()
        self.lower: np.ndarray = self.model.lowerPositionLimit.copy()
        self.upper: np.ndarray = self.model.upperPositionLimit.copy()

    @property
    def num_joints(self) -> int:
        return self.model.nq

    def fk(self, q_arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World-frame TCP pose ``(p_WT, R_WT)`` at the 6 arm joint angles ``q_arm``."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q_arm, float))
        X_BT = self.data.oMf[self._tcp]
        return self._R_WB @ X_BT.translation + self._p_WB, self._R_WB @ X_BT.rotation

    def _pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        X_BT = self.data.oMf[self._tcp]
        # Spatial velocity of the TCP, [v; w], in base-aligned axes at the TCP origin.
        J = pin.getFrameJacobian(self.model, self.data, self._tcp, pin.LOCAL_WORLD_ALIGNED)
        R = self._R_WB
        J_W = np.vstack([R @ J[:3], R @ J[3:]])
        return R @ X_BT.translation + self._p_WB, R @ X_BT.rotation, J_W

    def ik(self, p_WT: np.ndarray, R_WT: np.ndarray, q_seed: np.ndarray, *, restarts: int = 6,
           **options) -> IkResult:
        """Joint angles that put the TCP at ``(p_WT, R_WT)``, near ``q_seed`` (see :meth:`_solve`).

        When the warm-started solve fails, it is repeated from ``restarts`` perturbations of the
        seed (deterministic: the same call gives the same answer) and the best result is kept:
        from some seeds the damped least squares stalls a few millimetres short of a reachable
        target (seen in the two-blocks-in-bin task), and a nearby start gets past it.
        """
        best = self._solve(p_WT, R_WT, q_seed, **options)
        if best.success:
            return best
        rng = np.random.default_rng(12345)
        for _ in range(restarts):
            trial = self._solve(p_WT, R_WT, np.asarray(q_seed, float) + rng.normal(0.0, 0.3, 6), **options)
            if trial.success:
                return trial
            if trial.position_error + trial.rotation_error < best.position_error + best.rotation_error:
                best = trial
        return best

    def _solve(
        self,
        p_WT: np.ndarray,
        R_WT: np.ndarray,
        q_seed: np.ndarray,
        *,
        position_tolerance: float = 1e-4,
        rotation_tolerance: float = 1e-3,
        max_iterations: int = 200,
        damping: float = 1e-2,
        max_step: float = 0.4,
    ) -> IkResult:
        """Joint angles that put the TCP at the world pose ``(p_WT, R_WT)``, near ``q_seed``.

        Damped least squares on the world-frame error ``[p_target - p, log(R_target R^T)]``,
        with Levenberg-Marquardt adaptation of the damping (starting at ``damping``); each step
        is clipped to ``max_step`` rad per joint and projected onto the joint limits. Starting from the seed, it converges to the solution
        closest to the seed in practice, which is what warm-starting a chunk needs. It stops at
        the tolerances, after ``max_iterations``, or when the error has stopped decreasing (an
        unreachable target), and reports the best iterate.
        """
        p_target = np.asarray(p_WT, float)
        R_target = np.asarray(R_WT, float)
        q = np.clip(np.asarray(q_seed, float).copy(), self.lower, self.upper)
        eye = np.eye(6)
        lam2 = damping**2

        def evaluate(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
            p, R, J = self._pose_and_jacobian(q)
            e = np.concatenate([p_target - p, pin.log3(R_target @ R.T)])
            return e, J, float(e @ e)

        e, J, cost = evaluate(q)
        best_cost_seen = cost
        stalled = 0
        iterations = 0
        for iterations in range(1, max_iterations + 1):
            if np.linalg.norm(e[:3]) <= position_tolerance and np.linalg.norm(e[3:]) <= rotation_tolerance:
                break
            dq = J.T @ np.linalg.solve(J @ J.T + lam2 * eye, e)
            largest = np.max(np.abs(dq))
            if largest > max_step:
                dq *= max_step / largest
            q_new = np.clip(q + dq, self.lower, self.upper)
            e_new, J_new, cost_new = evaluate(q_new)
            # Levenberg-Marquardt: accept steps that reduce the error and trust the linear model
            # more; otherwise damp harder. Near a (wrist) singularity a fixed damping either
            # stalls or jumps away, the adaptive one does neither.
            if cost_new < cost:
                q, e, J, cost = q_new, e_new, J_new, cost_new
                lam2 = max(lam2 / 9.0, 1e-8)
            else:
                lam2 = min(lam2 * 16.0, 1e2)
            if cost < best_cost_seen * (1.0 - 1e-4):
                best_cost_seen, stalled = cost, 0
            else:
                stalled += 1
                if stalled >= 25:
                    break
        pos_err, rot_err = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        success = pos_err <= position_tolerance and rot_err <= rotation_tolerance
        return IkResult(q, bool(success), pos_err, rot_err, iterations)
