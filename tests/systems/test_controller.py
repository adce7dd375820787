"""The trajectory controller: planning limits, closed loop in Drake, and failure handling."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

import sdp_drake.systems.controller as controller_module
from sdp_drake.actions import action_to_pose, pose_to_action
from sdp_drake.systems.arm import ArmModel, actuator_joint_names, add_arm, instance_state_indices
from sdp_drake.systems.controller import (
    ControllerWarning,
    PathLimits,
    PlanStatus,
    TrajectoryController,
    plan_chunk_trajectory,
)
from sdp_drake.systems.kinematics import ArmKinematics

K = 10
DT = 1e-3
X_WB = RigidTransform([0.0, 0.0, 0.1])
Q_HOME = np.array([0.0, -1.5, 1.5, -1.57, -1.57, 0.0])
OPENING_HOME = 0.08


@dataclass
class Loop:
    """A minimal closed loop: plant (add_arm, 1 ms, SAP) + controller + constant chunk sources."""

    diagram: Diagram
    simulator: Simulator
    plant: MultibodyPlant
    arm: ArmModel
    controller: TrajectoryController
    chunk_source: ConstantVectorSource
    id_source: ConstantVectorSource

    @property
    def root(self) -> Context:
        return self.simulator.get_mutable_context()

    def send(self, chunk: np.ndarray, chunk_id: float) -> None:
        root = self.root
        self.chunk_source.get_mutable_source_value(self.chunk_source.GetMyMutableContextFromRoot(root)).set_value(np.ravel(chunk))
        self.id_source.get_mutable_source_value(self.id_source.GetMyMutableContextFromRoot(root)).set_value([float(chunk_id)])

    def plant_context(self) -> Context:
        return self.plant.GetMyContextFromRoot(self.root)

    def q8(self) -> np.ndarray:
        """Measured positions [6 arm joints, left, right]."""
        q_index, _ = instance_state_indices(self.plant, self.arm.instance, self.arm.joint_names)
        return self.plant.GetPositions(self.plant_context(), self.arm.instance)[q_index]

    def tcp(self) -> RigidTransform:
        return self.plant.CalcRelativeTransform(self.plant_context(), self.plant.world_frame(), self.arm.tcp_frame)

    def desired8(self) -> tuple[np.ndarray, np.ndarray]:
        """Desired (q, v) as [6 arm joints, left, right] (undoing the actuator order)."""
        x = self.controller.GetOutputPort("desired_state").Eval(self.controller.GetMyContextFromRoot(self.root))
        order = [actuator_joint_names(self.plant, self.arm.instance).index(n) for n in self.arm.joint_names]
        return x[:8][order], x[8:][order]

    def status(self) -> np.ndarray:
        return self.controller.GetOutputPort("status").Eval(self.controller.GetMyContextFromRoot(self.root))


def build_loop(min_duration: float | None = None, execute_steps: int | None = None) -> Loop:
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, DT)
    arm = add_arm(plant, Parser(plant), X_WB)
    plant.Finalize()
    controller = builder.AddSystem(TrajectoryController(plant, arm, K, min_duration=min_duration,
                                                        execute_steps=execute_steps))
    chunk_source = builder.AddSystem(ConstantVectorSource(np.zeros(7 * K)))
    id_source = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(chunk_source.get_output_port(), controller.GetInputPort("action_chunk"))
    builder.Connect(id_source.get_output_port(), controller.GetInputPort("chunk_id"))
    builder.Connect(plant.get_state_output_port(arm.instance), controller.GetInputPort("arm_state"))
    builder.Connect(controller.GetOutputPort("desired_state"), plant.get_desired_state_input_port(arm.instance))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    loop = Loop(diagram, simulator, plant, arm, controller, chunk_source, id_source)
    q_index, _ = instance_state_indices(plant, arm.instance, arm.joint_names)
    q = np.zeros(8)
    q[q_index] = np.r_[Q_HOME, OPENING_HOME / 2, OPENING_HOME / 2]
    plant.SetPositions(loop.plant_context(), arm.instance, q)
    simulator.Initialize()
    return loop


def line_chunk(kin: ArmKinematics, q_arm: np.ndarray, step: np.ndarray, yaw_step: float, opening: tuple[float, float], start: int = 1) -> np.ndarray:
    """k targets moving the tcp by ``step`` (m) and ``yaw_step`` (rad) per target from FK(q_arm)."""
    p0, R0 = kin.fk(q_arm)
    rows = []
    for i in range(start, start + K):
        R = RotationMatrix.MakeZRotation(yaw_step * i).matrix() @ R0
        u = (i - start + 1) / K
        rows.append(pose_to_action(p0 + step * i, R, (1 - u) * opening[0] + u * opening[1]))
    return np.array(rows)


def pose_error(X: RigidTransform, action: np.ndarray) -> tuple[float, float]:
    p, R, _ = action_to_pose(action)
    angle = RotationMatrix(R @ X.rotation().matrix().T).ToAngleAxis().angle()
    return float(np.linalg.norm(X.translation() - p)), float(np.degrees(angle))


def run_recording(loop: Loop, until: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance in 1 ms steps to ``until``; return times, desired q and desired v (8 dofs)."""
    ts, qs, vs = [], [], []
    t = loop.root.get_time()
    while t < until - 1e-9:
        t = round(t + DT, 6)
        loop.simulator.AdvanceTo(t)
        q, v = loop.desired8()
        ts.append(t)
        qs.append(q)
        vs.append(v)
    return np.array(ts), np.array(qs), np.array(vs)


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    return ArmKinematics(X_WB)


@pytest.fixture(scope="module")
def limits() -> PathLimits:
    plant = MultibodyPlant(DT)
    arm = add_arm(plant, Parser(plant), X_WB)
    plant.Finalize()
    return PathLimits.from_arm(arm)


def assert_within_limits(trajectory: controller_module.SampledTrajectory, limits: PathLimits, tolerance: float = 0.01) -> None:
    ts = np.arange(0.0, trajectory.duration + DT, DT)  # 1 kHz
    q = np.array([trajectory.value(t)[0] for t in ts])
    v = np.array([trajectory.value(t)[1] for t in ts])
    v_fd = np.diff(q, axis=0) / DT
    a_fd = np.diff(v, axis=0) / DT
    bound_v = (1 + tolerance) * limits.velocity
    bound_a = (1 + tolerance) * limits.acceleration
    assert np.all(np.abs(v) <= bound_v), np.max(np.abs(v) / limits.velocity)
    assert np.all(np.abs(v_fd) <= bound_v), np.max(np.abs(v_fd) / limits.velocity)
    assert np.all(np.abs(trajectory.a) <= bound_a), np.max(np.abs(trajectory.a) / limits.acceleration)
    assert np.all(np.abs(a_fd) <= bound_a), np.max(np.abs(a_fd) / limits.acceleration)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))


# -- planning outside Drake ------------------------------------------------------------------


def test_chunk_trajectory_stays_within_velocity_and_acceleration_limits(kin: ArmKinematics, limits: PathLimits) -> None:
    q0 = np.r_[Q_HOME, OPENING_HOME]
    chunk = line_chunk(kin, Q_HOME, np.array([0.025, 0.012, -0.012]), 0.04, (OPENING_HOME, 0.0))
    plan = plan_chunk_trajectory(kin, limits, chunk, q0)
    assert plan.code == PlanStatus.OK
    trajectory = plan.trajectory
    assert np.allclose(trajectory.q[0], q0) and np.allclose(trajectory.v[0], 0)
    assert np.allclose(trajectory.q[-1], plan.waypoints[-1]) and np.allclose(trajectory.v[-1], 0)
    # Time-optimal: some dof reaches a limit (else the retiming would be pointlessly slow).
    assert np.max(np.abs(trajectory.a) / limits.acceleration) > 0.95
    assert_within_limits(trajectory, limits)

    # Starting mid-motion (the second chunk of a pair), continuous and still within limits.
    q_mid, v_mid = trajectory.value(0.3 * trajectory.duration)
    follow = line_chunk(kin, Q_HOME, np.array([0.025, 0.012, -0.012]), 0.04, (0.03, 0.0), start=6)
    plan2 = plan_chunk_trajectory(kin, limits, follow, q_mid, v_mid)
    assert plan2.code == PlanStatus.OK and not plan2.fallback  # toppra honoured sd_start
    assert np.allclose(plan2.trajectory.q[0], q_mid) and np.allclose(plan2.trajectory.v[0], v_mid)
    assert_within_limits(plan2.trajectory, limits)

    # A chunk that turns back while the arm moves fast cannot start at the current velocity:
    # the fallback brakes along it, then goes rest-to-rest, still continuous and within limits.
    back = np.tile(pose_to_action(*kin.fk(Q_HOME), OPENING_HOME), (K, 1))
    plan3 = plan_chunk_trajectory(kin, limits, back, q_mid, v_mid)
    assert plan3.code == PlanStatus.OK and plan3.fallback
    assert np.allclose(plan3.trajectory.q[0], q_mid) and np.allclose(plan3.trajectory.v[0], v_mid)
    assert np.allclose(plan3.trajectory.q[-1], q0, atol=1e-3)  # IK tolerance
    assert_within_limits(plan3.trajectory, limits)


def test_min_duration_slows_a_chunk_down_uniformly(kin: ArmKinematics, limits: PathLimits) -> None:
    q0 = np.r_[Q_HOME, OPENING_HOME]
    chunk = line_chunk(kin, Q_HOME, np.array([0.005, 0.0, 0.0]), 0.0, (OPENING_HOME, OPENING_HOME))
    fast = plan_chunk_trajectory(kin, limits, chunk, q0)
    slow = plan_chunk_trajectory(kin, limits, chunk, q0, min_duration=1.0)
    assert fast.trajectory.duration < 1.0
    assert slow.trajectory.duration == pytest.approx(1.0)
    assert np.allclose(slow.trajectory.q[-1], fast.trajectory.q[-1])
    alpha = 1.0 / fast.trajectory.duration
    assert np.max(np.abs(slow.trajectory.v)) == pytest.approx(np.max(np.abs(fast.trajectory.v)) / alpha, rel=0.02)
    assert_within_limits(slow.trajectory, limits)
    # A chunk that does not move still lasts min_duration (k policy periods).
    still = np.tile(pose_to_action(*kin.fk(Q_HOME), OPENING_HOME), (K, 1))
    hold = plan_chunk_trajectory(kin, limits, still, q0, min_duration=1.0)
    assert hold.code == PlanStatus.OK and hold.trajectory.duration == pytest.approx(1.0)
    assert np.allclose(hold.trajectory.q, q0)


@pytest.mark.parametrize(
    "mutate, code, words",
    [
        (lambda c: c + np.r_[2.0, 0, 0, 0, 0, 0, 0], PlanStatus.UNREACHABLE, "target 0 of chunk 7 unreachable: position error"),
        (lambda c: np.where(np.arange(c.size).reshape(c.shape) == 23, np.inf, c), PlanStatus.INVALID_CHUNK, "chunk 7 invalid: non-finite"),
        (lambda c: c.ravel()[:-2], PlanStatus.INVALID_CHUNK, "chunk 7 invalid: an action chunk has a multiple of 7"),
    ],
)
def test_planning_failures_stop_with_a_reason(kin: ArmKinematics, limits: PathLimits, mutate, code: PlanStatus, words: str) -> None:
    q0 = np.r_[Q_HOME, OPENING_HOME]
    chunk = line_chunk(kin, Q_HOME, np.array([0.02, 0.0, 0.0]), 0.0, (OPENING_HOME, OPENING_HOME))
    plan = plan_chunk_trajectory(kin, limits, mutate(chunk), q0, chunk_id=7)
    assert plan.code == code
    assert words in plan.message
    assert plan.trajectory.duration == 0.0 and np.allclose(plan.trajectory.q[-1], q0)


# -- closed loop in Drake ----------------------------------------------------------------------


def test_controller_has_no_direct_feedthrough() -> None:
    loop = build_loop()
    c = loop.controller
    for i in range(c.num_input_ports()):
        for o in range(c.num_output_ports()):
            assert not c.HasDirectFeedthrough(i, o)


def test_closed_loop_reaches_the_last_target_and_chains_chunks_without_jumps(kin: ArmKinematics) -> None:
    loop = build_loop()
    loop.simulator.AdvanceTo(0.05)
    q_before = loop.q8()
    assert np.max(np.abs(q_before[:6] - Q_HOME)) < 1e-6  # a held configuration stays put
    assert loop.status()[0] == 1.0  # ready

    step = np.array([0.02, 0.01, -0.01])
    first = line_chunk(kin, Q_HOME, step, 0.03, (OPENING_HOME, 0.02))
    loop.send(first, 1)
    ts, qs, vs = run_recording(loop, 0.3)
    # The first desired state is the state before the chunk: no jump at the start.
    assert np.allclose(qs[0], q_before, atol=1e-6)
    assert np.max(np.abs(vs[0])) < 0.05
    assert loop.status()[0] == 0.0 and loop.status()[1] == 1.0  # executing chunk 1

    # Mid-motion: continue along the same line, further.
    second = line_chunk(kin, Q_HOME, step, 0.03, (0.02, 0.05), start=K + 1)
    q_prev, v_prev = loop.desired8()
    assert np.linalg.norm(v_prev[:6]) > 0.1, "the second chunk must arrive while the arm moves"
    loop.send(second, 2)
    ts2, qs2, vs2 = run_recording(loop, 3.0)
    ts, qs, vs = np.r_[ts, ts2], np.vstack([qs, qs2]), np.vstack([vs, vs2])
    status = loop.status()
    assert status.tolist() == [1.0, 2.0, 0.0]

    # No position or velocity jump anywhere, including the switch: per-ms changes of the
    # desired state are bounded by the velocity and acceleration limits.
    v_lim = np.r_[loop.arm.arm_limits.velocity, [loop.arm.gripper_limits.velocity / 2] * 2]
    a_lim = np.r_[loop.arm.arm_limits.acceleration, [loop.arm.gripper_limits.acceleration / 2] * 2]
    assert np.all(np.abs(np.diff(qs, axis=0)) <= 1.02 * v_lim * DT + 1e-9)
    assert np.all(np.abs(np.diff(vs, axis=0)) <= 1.02 * a_lim * DT + 1e-9)

    # Tracking: the measured configuration follows the desired one closely.
    final_q, final_v = loop.desired8()
    assert np.allclose(final_v, 0.0)
    assert np.max(np.abs(loop.q8()[:6] - final_q[:6])) < 1e-3
    position_error, angle_error = pose_error(loop.tcp(), second[-1])
    assert position_error < 5e-3 and angle_error < 2.0
    assert loop.q8()[6:].sum() == pytest.approx(second[-1][6], abs=2e-3)


def test_min_duration_makes_a_chunk_last_k_policy_periods(kin: ArmKinematics) -> None:
    loop = build_loop(min_duration=K * 0.1)
    chunk = line_chunk(kin, Q_HOME, np.array([0.003, 0.0, 0.0]), 0.0, (OPENING_HOME, OPENING_HOME))
    loop.send(chunk, 1)
    loop.simulator.AdvanceTo(0.95)
    assert loop.status()[0] == 0.0
    loop.simulator.AdvanceTo(1.05)
    assert loop.status()[0] == 1.0
    position_error, angle_error = pose_error(loop.tcp(), chunk[-1])
    assert position_error < 5e-3 and angle_error < 2.0


def test_execute_steps_runs_the_head_of_a_chunk_only(kin: ArmKinematics) -> None:
    # 4 of 10 targets executed: the arm stops at target 3 (the measured TCP, by Drake's
    # kinematics, against the target) after 4 policy periods, never reaching the chunk's end.
    n = 4
    loop = build_loop(min_duration=n * 0.1, execute_steps=n)
    chunk = line_chunk(kin, Q_HOME, np.array([0.01, 0.0, 0.0]), 0.0, (OPENING_HOME, OPENING_HOME))
    loop.send(chunk, 1)
    loop.simulator.AdvanceTo(n * 0.1 - 0.05)
    assert loop.status()[0] == 0.0
    loop.simulator.AdvanceTo(n * 0.1 + 0.3)
    assert loop.status()[0] == 1.0
    position_error, angle_error = pose_error(loop.tcp(), chunk[n - 1])
    assert position_error < 5e-3 and angle_error < 2.0
    assert pose_error(loop.tcp(), chunk[-1])[0] > 0.05  # 6 targets (6 cm) short of the end
    with pytest.raises(ValueError, match="execute_steps must be in"):
        build_loop(execute_steps=K + 1)


def _hold_still_after(loop: Loop, chunk: np.ndarray, chunk_id: float, code: PlanStatus, reason: str) -> None:
    X_before = loop.tcp()
    with pytest.warns(ControllerWarning, match=reason):
        loop.send(chunk, chunk_id)
        _, qs, vs = run_recording(loop, loop.root.get_time() + 0.5)  # raises nothing
    assert np.all(np.isfinite(qs)) and np.all(np.isfinite(vs))
    assert np.linalg.norm(loop.tcp().translation() - X_before.translation()) < 1e-3
    assert loop.status().tolist() == [1.0, float(chunk_id), float(code)]


def test_unreachable_and_nan_chunks_hold_still_and_the_next_chunk_runs(kin: ArmKinematics) -> None:
    loop = build_loop()
    loop.simulator.AdvanceTo(0.05)
    good = line_chunk(kin, Q_HOME, np.array([0.01, 0.0, 0.0]), 0.0, (OPENING_HOME, OPENING_HOME))
    far = good.copy()
    far[3, :3] += np.array([2.0, 0.0, 0.0])
    _hold_still_after(loop, far, 1, PlanStatus.UNREACHABLE, "target 3 of chunk 1 unreachable: position error")
    nan = good.copy()
    nan[5, 4] = np.nan
    _hold_still_after(loop, nan, 2, PlanStatus.INVALID_CHUNK, "chunk 2 invalid: non-finite")

    # Ready for the next chunk: a valid one executes normally.
    with warnings.catch_warnings():
        warnings.simplefilter("error", ControllerWarning)
        loop.send(good, 3)
        loop.simulator.AdvanceTo(loop.root.get_time() + 1.5)
    assert loop.status().tolist() == [1.0, 3.0, 0.0]
    position_error, angle_error = pose_error(loop.tcp(), good[-1])
    assert position_error < 5e-3 and angle_error < 2.0


def test_toppra_failure_sets_code_2_and_stops_continuously(kin: ArmKinematics, monkeypatch: pytest.MonkeyPatch) -> None:
    loop = build_loop()
    chunk = line_chunk(kin, Q_HOME, np.array([0.02, 0.01, 0.0]), 0.0, (OPENING_HOME, OPENING_HOME))
    loop.send(chunk, 1)
    ts, qs, vs = run_recording(loop, 0.25)
    assert np.linalg.norm(vs[-1][:6]) > 0.1  # moving
    monkeypatch.setattr(controller_module, "_toppra_segment", lambda *args, **kwargs: None)
    with pytest.warns(ControllerWarning, match="chunk 2: toppra returned no trajectory"):
        loop.send(chunk + np.r_[0.0, 0.05, 0, 0, 0, 0, 0], 2)
        ts2, qs2, vs2 = run_recording(loop, 1.0)
    qs, vs = np.vstack([qs, qs2]), np.vstack([vs, vs2])
    a_lim = np.r_[loop.arm.arm_limits.acceleration, [loop.arm.gripper_limits.acceleration / 2] * 2]
    assert np.all(np.abs(np.diff(vs, axis=0)) <= 1.02 * a_lim * DT + 1e-9)  # braking, not a jump
    assert np.allclose(vs[-1], 0.0)
    assert loop.status().tolist() == [1.0, 2.0, float(PlanStatus.TOPPRA_FAILED)]
