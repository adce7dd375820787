"""The scripted expert: solves every task from privileged object poses by composing the 8
primitive skills, and says which skill each of its actions belongs to.

A plan is a list of :class:`Segment` s, one primitive skill each. A segment's target is computed
when the segment starts (from the world at that moment and the last commanded waypoint), then
reached by waypoints spaced one policy period apart at the skill's nominal speed. Chunks are the
next ``k`` waypoints of that stream, so the expert's chunks look exactly like a policy's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context
from scipy.spatial.transform import Rotation, Slerp

from sdp_drake.actions import GRIPPER_MAX_OPENING, R_DOWN, pose_to_action
from sdp_drake.skills import NUM_SKILLS, SKILL_INDEX, SKILLS
from sdp_drake.systems.policy_system import ChunkedPolicySystem
from sdp_drake.systems.tasks import BLOCK_SIZE, TaskInstance, WorldView, task_rng, yaw_mod_90

# Nominal speeds (per second) of the skills; well inside the arm's limits.
LINEAR_SPEED = {"translate": 0.15, "move up": 0.08, "move down": 0.08}
ANGULAR_SPEED = math.radians(60.0)
GRIPPER_SPEED = 0.08
GRASP_OPENING = 0.075
# The expert gives up after this many consecutive chunks the controller rejected.
MAX_REJECTED_CHUNKS = 10
# Waypoints of rest added after the gripper closes or opens, for the grasp to settle.
GRIPPER_DWELL = 3
# Noise-injected demonstrations (DART-style: the arm is pushed off the plan, the labels stay on
# it, so a policy sees how to come back). Only chunks made entirely of these skills are
# perturbed: free-space motion, turning above an object and carrying; near a grasp, a handle
# or a release the arm returns to the plan.
PERTURBED_SKILLS = frozenset({"translate", "move up", "yaw"})
NOISE_MEMORY = 0.5        # the offset of a chunk keeps this fraction of the previous one
NOISE_Z_SCALE = 0.5       # vertical noise relative to horizontal
NOISE_MAX_SIGMAS = 2.5    # offsets are clipped to this many sigma (norm)
# Grasp offsets (collect --grasp-offset): chunks with any of these skills, the descent onto an
# object, the grasp and the release, are executed off the plan by one horizontal offset per
# descent, held until the arm leaves them; the labels stay on the plan. A learned policy's
# hover is off by a centimetre, and without this its grasps are a state the data never shows.
GRASP_SKILLS = frozenset({"open the gripper", "move down", "close the gripper"})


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
    from sdp_drake.systems.tasks import load_task_file, sample_instance

    spec = next(t for t in load_task_file().tasks if t.expert == expert)
    seen: list[str] = []
    for seg in PLANS[expert](sample_instance(spec, 0)):
        if seg.skill not in seen:
            seen.append(seg.skill)
    return seen


def check_excursion_count(excursions: int) -> int:
    """``excursions`` if it is an integer >= 0 (not a bool): skill excursions per episode."""
    if isinstance(excursions, bool) or not isinstance(excursions, int) or excursions < 0:
        raise ValueError(f"excursions must be an integer >= 0, got {excursions!r}")
    return excursions


class ScriptedExpert(ChunkedPolicySystem):
    """The expert as a policy-shaped LeafSystem (ports: :mod:`sdp_drake.systems.policy_system`),
    plus the privileged ``plant_state`` input. Set the episode with :meth:`set_task`."""

    def __init__(self, plant: MultibodyPlant, chunk_size: int, period: float, image_size=(128, 128),
                 execute_steps: int | None = None):
        super().__init__(chunk_size, period, image_size)
        # The station's controller executes this many actions of each chunk; the rest are
        # offered again at the head of the next one.
        self.execute_steps = chunk_size if execute_steps is None else int(execute_steps)
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self.plant_state_port = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self._instance: TaskInstance | None = None
        self._segments: list[Segment] = []
        self._queue: list[tuple[Waypoint, str, int]] = []  # waypoint, its skill, its excursion segment (0: none)
        self._last: Waypoint | None = None
        self._goal: tuple[Waypoint, str, int] | None = None   # the segment in progress
        self.done = False
        self.failed = False     # gave up: the rollout may stop the episode early
        self._rejected = 0      # consecutive chunks the controller could not execute
        self.action_noise = 0.0
        self.grasp_offset = 0.0
        self.excursions = 0
        self.excursion_ticks: dict[int, int] = {}  # policy tick -> the excursion segment its action is of
        self._rng = np.random.default_rng(0)
        self._offset = np.zeros(3)
        self._holding = False   # the last chunk held a grasp offset

    def set_task(self, instance: TaskInstance, action_noise: float = 0.0, grasp_offset: float = 0.0,
                 excursions: int = 0) -> None:
        """The episode to solve; ``action_noise`` (m, per horizontal axis) and ``grasp_offset``
        (m, the largest horizontal offset of a descent, see :data:`GRASP_SKILLS`) perturb the
        chunks sent to the controller (seeded by the instance), never the recorded actions.
        ``excursions``: that many single skills inserted into the plan, each executed from where
        the arm is and undone (:mod:`sdp_drake.systems.excursions`); their ticks are
        :attr:`excursion_ticks`."""
        check_excursion_count(excursions)
        if instance.spec.expert not in PLANS:
            raise KeyError(f"no expert plan {instance.spec.expert!r}; known: {sorted(PLANS)}")
        for name, value in (("action_noise", action_noise), ("grasp_offset", grasp_offset)):
            if not (value >= 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        self._instance = instance
        self.action_noise = float(action_noise)
        self.grasp_offset = float(grasp_offset)
        self.excursions = excursions

    def on_initialize(self, context: Context) -> None:
        if self._instance is None:
            raise RuntimeError("ScriptedExpert.set_task() must be called before simulating")
        self._segments = list(PLANS[self._instance.spec.expert](self._instance))
        if self.excursions:
            from sdp_drake.systems.excursions import with_excursions

            rng = task_rng(self._instance.seed, self._instance.spec.name, 0xE5C)
            self._segments = with_excursions(self._segments, self.excursions, rng)
        self.excursion_ticks = {}
        self._queue, self._goal, self.done, self.failed, self._rejected = [], None, False, False, 0
        self._last = self._measured_waypoint(self._world(context))
        self._rng = np.random.default_rng([self._instance.seed, 1])
        self._offset = np.zeros(3)
        self._holding = False

    def executed_chunk(self, chunk: np.ndarray, skills: np.ndarray) -> np.ndarray:
        """The plan's chunk plus a position offset that ramps from the previous chunk's offset
        to a new one: with a grasp offset, one drawn uniformly from the disc of that radius when
        a chunk with a :data:`GRASP_SKILLS` skill follows one without, kept while they last;
        else a random walk while the chunk is free-space motion or carrying
        (:data:`PERTURBED_SKILLS`), back to zero otherwise."""
        if self.action_noise == 0.0 and self.grasp_offset == 0.0:
            return chunk
        start = self._offset
        names = {SKILLS[int(i)] for i in skills}
        holding = self.grasp_offset > 0.0 and bool(names & GRASP_SKILLS)
        if holding and self._holding:
            new = start
        elif holding:
            radius = self.grasp_offset * math.sqrt(self._rng.uniform())
            angle = self._rng.uniform(0.0, 2.0 * math.pi)
            new = np.array([radius * math.cos(angle), radius * math.sin(angle), 0.0])
        elif self.action_noise > 0.0 and names <= PERTURBED_SKILLS:
            sigma = self.action_noise * np.array([1.0, 1.0, NOISE_Z_SCALE])
            new = NOISE_MEMORY * start + self._rng.normal(0.0, sigma)
            limit = NOISE_MAX_SIGMAS * self.action_noise
            norm = float(np.linalg.norm(new))
            if norm > limit:
                new *= limit / norm
        else:
            new = np.zeros(3)
        ramp = np.minimum(np.arange(1, len(chunk) + 1) / self.execute_steps, 1.0)[:, None]
        out = np.array(chunk, float, copy=True)
        out[:, :3] += start + ramp * (new - start)
        self._offset, self._holding = new, holding
        return out

    def _measured_waypoint(self, world: WorldView) -> Waypoint:
        X = world.tcp_pose()
        fingers = [self._plant.GetJointByName(n).get_translation(self._plant_context)
                   for n in ("left_finger_joint", "right_finger_joint")]
        return Waypoint(X.translation(), X.rotation().matrix(), float(min(sum(fingers), GRIPPER_MAX_OPENING)))

    def _world(self, context: Context) -> WorldView:
        self._plant.SetPositionsAndVelocities(self._plant_context, self.plant_state_port.Eval(context))
        return WorldView(self._plant, self._plant_context)

    def compute_chunk(self, context: Context):
        world = self._world(context)
        rejected = self.status_port.Eval(context)[2] != 0
        self._rejected = self._rejected + 1 if rejected else 0
        if self._rejected >= MAX_REJECTED_CHUNKS:
            # e.g. a block knocked off the table: its pose is out of reach, retrying is futile
            self.failed = True
        if rejected and self._goal is not None:
            # The controller rejected our last chunk and holds still: resume the segment in
            # progress from where the arm actually is (the rest of the plan follows as before).
            goal, skill, excursion = self._goal
            start = self._measured_waypoint(world)
            self._queue = [(wp, skill, excursion) for wp in interpolate(start, goal, skill, self.period)]
            self._last = goal
        while len(self._queue) < self.chunk_size and self._segments:
            seg = self._segments.pop(0)
            goal = seg.target(world, self._last)
            if goal is None:  # an excursion with no room where it came (systems/excursions.py)
                continue
            for wp in interpolate(self._last, goal, seg.skill, self.period, seg.min_seconds):
                self._queue.append((wp, seg.skill, seg.excursion))
            self._last = goal
            self._goal = (goal, seg.skill, seg.excursion)
        if not self._segments and len(self._queue) <= self.execute_steps:
            self.done = True
        take = self._queue[: self.chunk_size]
        self._queue = self._queue[self.execute_steps:]
        tick = round(context.get_time() / self.period)
        self.excursion_ticks.update({tick + j: e for j, (_, _, e) in enumerate(take[: self.execute_steps]) if e})
        last_skill = take[-1][1] if take else "move up"
        while len(take) < self.chunk_size:  # the plan is over: hold the last pose
            take.append((self._last, last_skill, 0))
        chunk = np.stack([pose_to_action(wp.p, wp.R, wp.opening) for wp, _, _ in take])
        skills = np.array([SKILL_INDEX[s] for _, s, _ in take])
        scores = np.zeros(NUM_SKILLS)
        scores[skills[0]] = 1.0
        return chunk, skills, scores
