"""Trajectory controller: action chunks -> IK -> toppra-timed joint trajectory -> desired state.

Two layers:

- :func:`plan_chunk_trajectory` plans one chunk outside of Drake: IK of the ``k`` world-frame
  TCP targets (warm-started from each other), a spline path through them in the 7-D *path
  space* (6 arm joints + gripper opening), time-optimal retiming by toppra under the URDF's
  velocity and acceleration limits. It returns a :class:`ChunkPlan` holding a
  :class:`SampledTrajectory`. This is what ``benchmarks/sim_speed.py`` times as
  "controller_ms".
- :class:`TrajectoryController` is the Drake LeafSystem that consumes chunks (when the
  ``chunk_id`` input changes), plans them at a periodic update and outputs the plant's desired
  state. All its outputs are computed from its state and the time only, never from inputs, so
  it adds no direct feedthrough (see DESIGN.md).

Status codes (:class:`PlanStatus`): 0 ok, 1 unreachable target (IK failed), 2 toppra returned
no trajectory, 3 invalid chunk (NaN/inf/wrong size). On any failure the arm stops (see
:func:`stop_trajectory`) and the controller waits for the next chunk.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, EventStatus, LeafSystem, State

from sdp_drake.actions import ACTION_DIM, action_to_pose, chunk_from_vector

from .arm import ArmModel, actuator_joint_names, instance_state_indices
from .kinematics import ArmKinematics

logger = logging.getLogger(__name__)

PATH_DOF = 7  # 6 arm joints + gripper opening
_REST_SPEED = 1e-9  # a start velocity (any dof) below this counts as "at rest"
_DUPLICATE_DISTANCE = 1e-7  # path distance (s) below which a waypoint repeats its predecessor
# toppra enforces the limits at its gridpoints only; between them the constant-acceleration
# segments overshoot slightly (up to ~0.9% measured on zig-zag chunks at 20 gridpoints per
# waypoint). Planning with 1% less acceleration keeps the sampled trajectory within the limits.
_ACCELERATION_MARGIN = 0.99


# IK results within these errors are executed (see plan_chunk_trajectory).
IK_ACCEPT_POSITION = 2e-3  # m
IK_ACCEPT_ROTATION = 8.7e-3  # rad (0.5 degrees)


class PlanStatus(IntEnum):
    """The ``code`` entry of the controller's ``status`` output."""

    OK = 0
    UNREACHABLE = 1
    TOPPRA_FAILED = 2
    INVALID_CHUNK = 3


class ControllerWarning(RuntimeWarning):
    """Emitted when a chunk cannot be executed; the message names the reason."""


@dataclass(frozen=True)
class PathLimits:
    """Limits in path space (6 arm joints in rad, then the gripper opening in m)."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    @staticmethod
    def from_arm(arm: ArmModel) -> "PathLimits":
        a, g = arm.arm_limits, arm.gripper_limits
        return PathLimits(
            lower=np.r_[a.position_lower, 0.0],
            upper=np.r_[a.position_upper, g.opening_max],
            velocity=np.r_[a.velocity, g.velocity],
            acceleration=np.r_[a.acceleration, g.acceleration],
        )


class SampledTrajectory:
    """A path-space trajectory sampled at increasing times from 0 (piecewise linear in between).

    Sampling once at planning time (1 ms by default) makes the per-plant-step evaluation a
    binary search and one interpolation, a few microseconds, whatever produced the samples
    (toppra, time scaling, a braking segment, or several of them concatenated). Past the end it
    holds the last position with zero velocity.
    """

    __slots__ = ("times", "q", "v", "a")

    def __init__(self, times: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        self.times = np.asarray(times, float)
        self.q = np.asarray(q, float)
        self.v = np.asarray(v, float)
        self.a = np.asarray(a, float)
        if self.times.ndim != 1 or self.times[0] != 0.0 or np.any(np.diff(self.times) <= 0):
            raise ValueError("sample times must start at 0 and increase")

    @staticmethod
    def hold(q: np.ndarray) -> "SampledTrajectory":
        q = np.asarray(q, float)[None, :]
        return SampledTrajectory(np.zeros(1), q, np.zeros_like(q), np.zeros_like(q))

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def value(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity at time ``t`` since the start."""
        times = self.times
        if t >= times[-1]:
            return self.q[-1], self.v[-1] * 0.0
        if t <= 0.0:
            return self.q[0], self.v[0]
        i = int(np.searchsorted(times, t, side="right")) - 1
        w = (t - times[i]) / (times[i + 1] - times[i])
        q = self.q[i] + w * (self.q[i + 1] - self.q[i])
        v = self.v[i] + w * (self.v[i + 1] - self.v[i])
        return q, v

    def then(self, other: "SampledTrajectory") -> "SampledTrajectory":
        """This trajectory followed by ``other`` (whose first sample should equal our last)."""
        if other.times.size == 1:
            return self
        return SampledTrajectory(
            np.r_[self.times, self.duration + other.times[1:]],
            np.vstack([self.q, other.q[1:]]),
            np.vstack([self.v, other.v[1:]]),
            np.vstack([self.a, other.a[1:]]),
        )

    def __deepcopy__(self, memo: dict) -> "SampledTrajectory":
        # Immutable by convention (never modified after construction): Drake copies abstract
        # state at every unrestricted update, sharing keeps that free.
        return self


@dataclass(frozen=True)
class ChunkPlan:
    """Result of :func:`plan_chunk_trajectory`.

    ``trajectory`` starts at ``(q_start, v_start)``; on failure it is the stopping trajectory
    (:func:`stop_trajectory`). ``waypoints`` are the path-space IK solutions of the targets.
    """

    trajectory: SampledTrajectory
    code: PlanStatus
    message: str = ""
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, PATH_DOF)))
    fallback: bool = False  # True when the moving start could not be honoured by toppra


def _sample_times(duration: float, dt: float) -> np.ndarray:
    n = max(1, math.ceil(duration / dt - 1e-9))
    ts = np.minimum(np.arange(n + 1) * dt, duration)
    ts[-1] = duration
    return ts


def stop_trajectory(q0: np.ndarray, v0: np.ndarray, limits: PathLimits, dt: float = 1e-3) -> SampledTrajectory:
    """Continuous stop from ``(q0, v0)``: constant deceleration along ``v0`` until at rest.

    All dofs stop together after ``T = max_i |v0_i| / a_max_i``, each within its acceleration
    limit, travelling ``v0 T / 2``. At rest already, it simply holds ``q0``.
    """
    q0, v0 = np.asarray(q0, float), np.asarray(v0, float)
    T = float(np.max(np.abs(v0) / limits.acceleration))
    if T < 1e-6:
        return SampledTrajectory.hold(q0)
    ts = _sample_times(T, dt)[:, None]
    decel = -v0 / T
    q = np.clip(q0 + v0 * ts + 0.5 * decel * ts**2, limits.lower, limits.upper)
    v = v0 + decel * ts
    v[-1] = 0.0
    return SampledTrajectory(ts[:, 0], q, v, np.broadcast_to(decel, q.shape).copy())


def _toppra_segment(
    waypoints: np.ndarray,
    v_start: np.ndarray,
    limits: PathLimits,
    dt: float,
    gridpoints_per_segment: int,
) -> SampledTrajectory | None:
    """Time-optimal trajectory through ``waypoints`` (first = start), ending at rest.

    The path is a cubic spline over the cumulative distance
    ``s = sum ||(q_{i+1} - q_i) / v_max||`` (each dof in units of its own velocity limit, so the
    gripper opening, in metres, weighs as much as the joints). Its derivative at ``s = 0`` is
    the direction of ``v_start`` and toppra starts at ``sd = ||v_start / v_max||``, so the joint
    velocity is continuous; its derivative at the end is zero and toppra ends at ``sd = 0``.
    Returns None when toppra finds no parametrisation.
    """
    scale = 1.0 / limits.velocity
    steps = np.linalg.norm(np.diff(waypoints, axis=0) * scale, axis=1)
    ss = np.r_[0.0, np.cumsum(steps)]
    sd_start = float(np.linalg.norm(v_start * scale))
    d_start = v_start / sd_start if sd_start > 0 else np.zeros(PATH_DOF)
    path = toppra.SplineInterpolator(ss, waypoints, bc_type=((1, d_start), (1, np.zeros(PATH_DOF))))
    n_grid = gridpoints_per_segment * (len(waypoints) - 1) + 1
    gridpoints = np.unique(np.r_[np.linspace(0.0, ss[-1], n_grid), ss])
    constraints = [
        toppra.constraint.JointVelocityConstraint(np.column_stack([-limits.velocity, limits.velocity])),
        toppra.constraint.JointAccelerationConstraint(
            _ACCELERATION_MARGIN * np.column_stack([-limits.acceleration, limits.acceleration])
        ),
    ]
    algorithm = toppra.algorithm.TOPPRA(constraints, path, gridpoints=gridpoints, parametrizer="ParametrizeConstAccel")
    algorithm.compute_parameterization(sd_start, 0.0)
    data = algorithm.problem_data
    if data.return_code != toppra.algorithm.ParameterizationReturnCode.Ok or data.sd_vec is None:
        return None
    # Constant path acceleration between gridpoints, the scheme of toppra's
    # ParametrizeConstAccel (which keeps the acceleration limits; the spline parametrizer
    # overshoots them), evaluated here vectorised instead of through its per-sample loop.
    s_grid = np.asarray(data.gridpoints, float)
    sd = np.maximum(np.asarray(data.sd_vec, float), 0.0)
    ds = np.diff(s_grid)
    u = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)
    mean_speed = sd[1:] + sd[:-1]
    if np.any(mean_speed <= 0):
        return None
    t_grid = np.r_[0.0, np.cumsum(2.0 * ds / mean_speed)]
    ts = _sample_times(float(t_grid[-1]), dt)
    i = np.clip(np.searchsorted(t_grid, ts, side="right") - 1, 0, len(ds) - 1)
    tau = ts - t_grid[i]
    s = np.minimum(s_grid[i] + sd[i] * tau + 0.5 * u[i] * tau**2, s_grid[-1])
    s_dot = np.maximum(sd[i] + u[i] * tau, 0.0)[:, None]
    d1 = path(s, 1)
    q, v, a = path(s), d1 * s_dot, path(s, 2) * s_dot**2 + d1 * u[i][:, None]
    q[0], v[0] = waypoints[0], v_start
    q[-1], v[-1] = waypoints[-1], 0.0
    return SampledTrajectory(ts, np.clip(q, limits.lower, limits.upper), v, a)


def _drop_duplicates(start: np.ndarray, points: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``[start, points...]`` without the points that repeat their predecessor."""
    kept = [np.asarray(start, float)]
    for w in points:
        if np.linalg.norm((w - kept[-1]) * scale) > _DUPLICATE_DISTANCE:
            kept.append(w)
    return np.array(kept)


def _slow_down(trajectory: SampledTrajectory, duration: float, dt: float) -> SampledTrajectory:
    """Uniform time scaling t -> t * alpha (alpha >= 1) to ``duration``: v / alpha, a / alpha^2."""
    alpha = duration / trajectory.duration
    ts = _sample_times(duration, dt)
    tau = ts / alpha
    q = np.column_stack([np.interp(tau, trajectory.times, trajectory.q[:, j]) for j in range(PATH_DOF)])
    v = np.column_stack([np.interp(tau, trajectory.times, trajectory.v[:, j]) for j in range(PATH_DOF)]) / alpha
    a = np.column_stack([np.interp(tau, trajectory.times, trajectory.a[:, j]) for j in range(PATH_DOF)]) / alpha**2
    return SampledTrajectory(ts, q, v, a)


def plan_chunk_trajectory(
    kinematics: ArmKinematics,
    limits: PathLimits,
    chunk: np.ndarray,
    q_start: np.ndarray,
    v_start: np.ndarray | None = None,
    *,
    min_duration: float | None = None,
    chunk_id: int | float | None = None,
    dt: float = 1e-3,
    gridpoints_per_segment: int = 20,
) -> ChunkPlan:
    """Plan one action chunk: IK of each target, then a toppra-timed path through them.

    Args:
        kinematics: the arm's :class:`ArmKinematics` (carries the base pose).
        limits: path-space limits, e.g. ``PathLimits.from_arm(arm)``.
        chunk: ``(k, 7)`` actions or the flattened ``7 k`` vector (sdp_drake.actions).
        q_start, v_start: path-space start (6 joint angles + opening, rad and m) and its
            velocity (default: at rest).
        min_duration: when starting at rest and toppra's trajectory is shorter, slow it down
            uniformly to this many seconds (a chunk of k targets should last k policy periods).
        chunk_id: only used in messages.
        dt: sampling period of the returned trajectory, s.

    Returns a :class:`ChunkPlan`; never raises for bad chunks or failed planning: the code
    says what went wrong and the trajectory then stops the arm from ``(q_start, v_start)``.
    """
    q_start = np.asarray(q_start, float)
    v_start = np.zeros(PATH_DOF) if v_start is None else np.asarray(v_start, float)
    at_rest = bool(np.all(np.abs(v_start) < _REST_SPEED))
    if at_rest:
        v_start = np.zeros(PATH_DOF)
    name = "chunk" if chunk_id is None else f"chunk {chunk_id:g}"

    def failure(code: PlanStatus, message: str, waypoints: np.ndarray | None = None) -> ChunkPlan:
        stop = stop_trajectory(q_start, v_start, limits, dt)
        return ChunkPlan(stop, code, message, np.zeros((0, PATH_DOF)) if waypoints is None else waypoints)

    try:
        actions = chunk_from_vector(chunk)
    except ValueError as error:
        return failure(PlanStatus.INVALID_CHUNK, f"{name} invalid: {error}")
    if not np.all(np.isfinite(actions)):
        bad = sorted({int(i) for i in np.argwhere(~np.isfinite(actions))[:, 0]})
        return failure(PlanStatus.INVALID_CHUNK, f"{name} invalid: non-finite values (NaN/inf) in targets {bad}")

    waypoints, unreachable = _ik_waypoints(kinematics, limits, actions, q_start, name)
    if unreachable is not None:
        return failure(PlanStatus.UNREACHABLE, unreachable, waypoints)
    try:
        trajectory, fallback = _timed_path(waypoints, q_start, v_start, at_rest, limits, dt, gridpoints_per_segment,
                                           name)
    except Exception as error:  # toppra/scipy raise on degenerate paths: report, never crash
        return failure(PlanStatus.TOPPRA_FAILED, f"{name}: toppra failed: {error!r}", waypoints)
    if trajectory is None:
        return failure(PlanStatus.TOPPRA_FAILED, f"{name}: toppra returned no trajectory", waypoints)
    if at_rest and min_duration is not None and trajectory.duration < min_duration:
        trajectory = _lasting(trajectory, min_duration, dt)
    return ChunkPlan(trajectory, PlanStatus.OK, "", waypoints, fallback)


def _ik_waypoints(kinematics: ArmKinematics, limits: PathLimits, actions: np.ndarray, q_start: np.ndarray,
                  name: str) -> tuple[np.ndarray, str | None]:
    """Path-space waypoints of the chunk's targets, each IK seeded by the one before; on an
    unreachable target, those before it and the message."""
    waypoints = np.empty((len(actions), PATH_DOF))
    seed = q_start[:6]
    for i, action in enumerate(actions):
        p, R, opening = action_to_pose(action)
        result = kinematics.ik(p, R, seed)
        # The solver stops at 0.1 mm; near a wrist singularity it can stall at about a
        # millimetre. Such a target is reachable for all practical purposes (the station's
        # accuracy requirement is 5 mm and 2 degrees), so accept it.
        if not result.success and (result.position_error > IK_ACCEPT_POSITION
                                   or result.rotation_error > IK_ACCEPT_ROTATION):
            return waypoints[:i], (f"target {i} of {name} unreachable: position error {result.position_error:.3g} m, "
                                   f"rotation error {result.rotation_error:.3g} rad")
        waypoints[i, :6] = result.q
        waypoints[i, 6] = np.clip(opening, limits.lower[6], limits.upper[6])
        seed = result.q
    return waypoints, None


def _timed_path(waypoints: np.ndarray, q_start: np.ndarray, v_start: np.ndarray, at_rest: bool, limits: PathLimits,
                dt: float, gridpoints_per_segment: int, name: str) -> tuple[SampledTrajectory | None, bool]:
    """The toppra-timed path from ``q_start`` through ``waypoints``, and whether it had to brake
    to rest first (toppra could not honour the moving start)."""
    # toppra raises on repeated path positions: keep only waypoints that move.
    scale = 1.0 / limits.velocity
    path_array = _drop_duplicates(q_start, waypoints, scale)

    def rest_to_rest(start: np.ndarray, points: np.ndarray) -> SampledTrajectory | None:
        if len(points) == 1:
            return SampledTrajectory.hold(start)
        return _toppra_segment(points, np.zeros(PATH_DOF), limits, dt, gridpoints_per_segment)

    if at_rest:
        return rest_to_rest(q_start, path_array), False
    if len(path_array) > 1:
        try:
            trajectory = _toppra_segment(path_array, v_start, limits, dt, gridpoints_per_segment)
            if trajectory is not None:
                return trajectory, False
        except Exception as error:  # e.g. a degenerate spline: the fallback below copes
            logger.info("%s: toppra with a moving start raised %r", name, error)
    # toppra cannot honour the moving start (or there is nowhere to go): brake to rest along the
    # current velocity, then go rest-to-rest through the targets. Position and velocity stay
    # continuous and within limits.
    brake = stop_trajectory(q_start, v_start, limits, dt)
    q_stop = brake.q[-1]
    targets = path_array[1:] if len(path_array) > 1 else path_array[:1]
    tail = rest_to_rest(q_stop, _drop_duplicates(q_stop, targets, scale))
    return (None if tail is None else brake.then(tail)), True


def _lasting(trajectory: SampledTrajectory, duration: float, dt: float) -> SampledTrajectory:
    """``trajectory`` slowed down uniformly to last ``duration`` s (held still if it does not move)."""
    if trajectory.duration > 0:
        return _slow_down(trajectory, duration, dt)
    ts = _sample_times(duration, dt)
    q = np.repeat(trajectory.q[:1], len(ts), axis=0)
    return SampledTrajectory(ts, q, np.zeros_like(q), np.zeros_like(q))


def _warn(message: str) -> None:
    """Log and warn; never raise, even where warnings are turned into errors.

    The warning is raised inside a Drake event handler: with ``-W error`` it would escape
    ``Simulator.AdvanceTo``, which the controller promises never to happen.
    """
    logger.warning(message)
    try:
        warnings.warn(message, ControllerWarning, stacklevel=3)
    except Warning:
        pass


@dataclass(frozen=True)
class _ControllerState:
    """The controller's abstract state (replaced, never mutated)."""

    trajectory: SampledTrajectory
    start_time: float
    consumed_id: float
    code: int
    has_trajectory: bool  # False before the first chunk: then the measured state is the start

    def __deepcopy__(self, memo: dict) -> "_ControllerState":
        return self


class TrajectoryController(LeafSystem):
    """Turns action chunks into the desired state of the arm's implicit PD controllers.

    Ports (sizes for the 8 actuated dofs of :func:`sdp_drake.systems.arm.add_arm`):

    - input ``action_chunk`` (7 k): the flattened ``(k, 7)`` chunk, sdp_drake.actions convention.
      With ``execute_steps`` n < k only its first n targets are executed (receding horizon:
      the producer predicts k actions and re-plans after n, as Diffusion Policy does).
    - input ``chunk_id`` (1): the producer increments it for every new chunk; a value different
      from the last consumed one is a new chunk (the initial "last consumed" value is
      ``initial_chunk_id``, 0 by default, so producers count from 1).
    - input ``arm_state`` (16): ``plant.get_state_output_port(arm.instance)``.
    - output ``desired_state`` (16): q then v in the plant's actuator order, for
      ``plant.get_desired_state_input_port(arm.instance)``.
    - output ``status`` (3): ``[ready, executing_chunk_id, code]``; ready is 1 when the current
      trajectory has finished (the controller waits for a chunk), executing_chunk_id is the id of
      the chunk consumed last (its trajectory runs or ran), code a :class:`PlanStatus`.

    A periodic update (``update_period``, 100 Hz by default) looks at ``chunk_id``; for a new
    chunk it plans from the desired state of the running trajectory at that instant (from the
    measured positions, at rest, before the first chunk), so the desired state is continuous in
    position and velocity across chunks. Chunks are consumed immediately, also mid-motion.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        arm: ArmModel,
        chunk_size: int = 10,
        *,
        update_period: float = 0.01,
        min_duration: float | None = None,
        kinematics: ArmKinematics | None = None,
        initial_chunk_id: float = 0.0,
        sample_dt: float = 1e-3,
        execute_steps: int | None = None,
    ) -> None:
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("TrajectoryController needs the finalized plant")
        self.execute_steps = int(chunk_size) if execute_steps is None else int(execute_steps)
        if not 1 <= self.execute_steps <= chunk_size:
            raise ValueError(f"execute_steps must be in [1, {chunk_size}] (the chunk size), got {execute_steps}")
        self._kinematics = kinematics if kinematics is not None else ArmKinematics(arm.X_WB)
        self._limits = PathLimits.from_arm(arm)
        self._min_duration = min_duration
        self._initial_id = float(initial_chunk_id)
        self._dt = float(sample_dt)
        self.chunk_size = int(chunk_size)

        joint_names = list(arm.joint_names)  # 6 arm joints, left finger, right finger
        self._q_index, self._v_index = instance_state_indices(plant, arm.instance, arm.joint_names)
        self._nq_instance = plant.num_positions(arm.instance)
        nx_instance = self._nq_instance + plant.num_velocities(arm.instance)
        # desired_state[i] is actuator i's joint; map from our 8-vector [arm, left, right].
        self._actuator_order = np.array([joint_names.index(n) for n in actuator_joint_names(plant, arm.instance)])
        n_act = len(self._actuator_order)
        if n_act != 8:
            raise ValueError(f"expected 8 actuators on the arm instance, got {n_act}")
        # desired_state = S @ [q_path, v_path]: joints copied, each finger gets half the opening.
        to_joints = np.zeros((8, PATH_DOF))
        to_joints[:6, :6] = np.eye(6)
        to_joints[6:, 6] = 0.5
        to_actuators = to_joints[self._actuator_order]
        self._path_to_desired = np.zeros((2 * n_act, 2 * PATH_DOF))
        self._path_to_desired[:n_act, :PATH_DOF] = to_actuators
        self._path_to_desired[n_act:, PATH_DOF:] = to_actuators

        default_q = plant.GetPositions(plant.CreateDefaultContext(), arm.instance)[self._q_index]
        initial = _ControllerState(
            trajectory=SampledTrajectory.hold(self._to_path(default_q)),
            start_time=0.0,
            consumed_id=self._initial_id,
            code=int(PlanStatus.OK),
            has_trajectory=False,
        )
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(initial))

        self._chunk_port = self.DeclareVectorInputPort("action_chunk", ACTION_DIM * self.chunk_size)
        self._id_port = self.DeclareVectorInputPort("chunk_id", 1)
        self._arm_state_port = self.DeclareVectorInputPort("arm_state", nx_instance)
        prerequisites = {self.time_ticket(), self.abstract_state_ticket(self._state_index)}
        self.DeclareVectorOutputPort("desired_state", 2 * n_act, self._calc_desired_state, prerequisites_of_calc=prerequisites)
        self.DeclareVectorOutputPort("status", 3, self._calc_status, prerequisites_of_calc=prerequisites)

        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(update_period, 0.0, self._update)
        self._bad_id_warned = False

    # -- helpers ---------------------------------------------------------------------------
    @property
    def kinematics(self) -> ArmKinematics:
        return self._kinematics

    @property
    def limits(self) -> PathLimits:
        return self._limits

    @staticmethod
    def _to_path(q8: np.ndarray) -> np.ndarray:
        return np.r_[q8[:6], q8[6] + q8[7]]

    def _measured_path_position(self, context: Context) -> np.ndarray:
        x = self._arm_state_port.Eval(context)
        return self._to_path(np.asarray(x)[self._q_index])

    def _get(self, context: Context) -> _ControllerState:
        return context.get_abstract_state(self._state_index).get_value()

    def _set(self, state: State, value: _ControllerState) -> None:
        state.get_mutable_abstract_state(self._state_index).set_value(value)

    def current_trajectory(self, context: Context) -> tuple[SampledTrajectory, float]:
        """The trajectory being executed and its start time (for analysis and tests)."""
        s = self._get(context)
        return s.trajectory, s.start_time

    # -- events ----------------------------------------------------------------------------
    def _initialize(self, context: Context, state: State) -> None:
        s = self._get(context)
        q = self._measured_path_position(context)
        if not np.all(np.isfinite(q)):
            return
        self._set(state, _ControllerState(SampledTrajectory.hold(q), context.get_time(), s.consumed_id, s.code, False))

    def _update(self, context: Context, state: State) -> EventStatus:
        s = self._get(context)
        chunk_id = float(self._id_port.Eval(context)[0])
        if not math.isfinite(chunk_id):
            if not self._bad_id_warned:
                _warn(f"chunk_id input is {chunk_id}; ignoring it")
                self._bad_id_warned = True
            return EventStatus.DidNothing()
        if chunk_id == s.consumed_id:
            return EventStatus.DidNothing()

        now = context.get_time()
        if s.has_trajectory:
            q0, v0 = s.trajectory.value(now - s.start_time)
        else:
            q0, v0 = self._measured_path_position(context), np.zeros(PATH_DOF)
            if not np.all(np.isfinite(q0)):
                q0 = s.trajectory.q[-1]
        plan = plan_chunk_trajectory(
            self._kinematics,
            self._limits,
            self._chunk_port.Eval(context)[: ACTION_DIM * self.execute_steps],
            q0,
            v0,
            min_duration=self._min_duration,
            chunk_id=chunk_id,
            dt=self._dt,
        )
        if plan.code != PlanStatus.OK:
            message = f"t = {now:.3f} s: {plan.message}; stopping and waiting for the next chunk"
            _warn(message)
        elif plan.fallback:
            logger.info("chunk %g: toppra could not start at the current velocity; braking first", chunk_id)
        self._set(state, _ControllerState(plan.trajectory, now, chunk_id, int(plan.code), True))
        return EventStatus.Succeeded()

    # -- outputs ---------------------------------------------------------------------------
    def _calc_desired_state(self, context: Context, output: BasicVector) -> None:
        s = self._get(context)
        q, v = s.trajectory.value(context.get_time() - s.start_time)
        output.SetFromVector(self._path_to_desired @ np.concatenate((q, v)))

    def _calc_status(self, context: Context, output: BasicVector) -> None:
        s = self._get(context)
        ready = context.get_time() - s.start_time >= s.trajectory.duration
        output.SetFromVector([1.0 if ready else 0.0, s.consumed_id, float(s.code)])
