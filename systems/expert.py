"""The scripted expert: solves every task from privileged object poses by composing the 8
primitive skills, and says which skill each of its actions belongs to.

A plan is a list of :class:`Segment` s, one primitive skill each. A segment's target is computed
when the segment starts (from the world at that moment and the last commanded waypoint), then
reached by waypoints spaced one policy period apart at the skill's nominal speed. Chunks are the
next ``k`` waypoints of that stream, so the expert's chunks look exactly like a policy's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context

from sdp_drake.actions import GRIPPER_MAX_OPENING, pose_to_action
from sdp_drake.skills import NUM_SKILLS, SKILL_INDEX, SKILLS
from sdp_drake.systems.excursions import EXCURSION_SECONDS, with_excursions
from sdp_drake.systems.expert_plans import PLANS, Segment, Waypoint, interpolate
from sdp_drake.systems.policy_system import ChunkedPolicySystem
from sdp_drake.systems.tasks import TaskInstance, WorldView, task_rng
from sdp_drake.typed_config import check_at_least, check_count

# The expert gives up after this many consecutive chunks the controller rejected.
MAX_REJECTED_CHUNKS = 10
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
class ExpertOptions:
    """How the expert's executed chunks leave its plan, seeded by the instance; the recorded
    actions stay on the plan. ValueError, naming the field, for a value out of range."""

    action_noise: float = 0.0  # m per horizontal axis: a random walk on free-space chunks (DART-style)
    grasp_offset: float = 0.0  # m: the largest horizontal offset of a descent, grasp and release (GRASP_SKILLS)
    excursions: int = 0        # single skills inserted into the plan, each from where the arm is, then undone
    excursion_seconds: float = EXCURSION_SECONDS  # how long each way of an excursion lasts (>= one chunk)

    def __post_init__(self) -> None:
        check_count("excursions", self.excursions)
        check_at_least("excursion_seconds", self.excursion_seconds, EXCURSION_SECONDS, "one chunk")
        for name in ("action_noise", "grasp_offset"):
            value = getattr(self, name)
            if not (value >= 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
            object.__setattr__(self, name, float(value))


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
        self.excursion_seconds = EXCURSION_SECONDS
        self.excursion_ticks: dict[int, int] = {}  # policy tick -> the excursion segment its action is of
        self._rng = np.random.default_rng(0)
        self._offset = np.zeros(3)
        self._holding = False   # the last chunk held a grasp offset

    def set_task(self, instance: TaskInstance, options: ExpertOptions = ExpertOptions()) -> None:
        """The episode to solve, and how its executed chunks leave the plan (:class:`ExpertOptions`)."""
        if instance.spec.expert not in PLANS:
            raise KeyError(f"no expert plan {instance.spec.expert!r}; known: {sorted(PLANS)}")
        self._instance = instance
        self.action_noise, self.grasp_offset = options.action_noise, options.grasp_offset
        self.excursions, self.excursion_seconds = options.excursions, options.excursion_seconds

    def on_initialize(self, context: Context) -> None:
        if self._instance is None:
            raise RuntimeError("ScriptedExpert.set_task() must be called before simulating")
        self._segments = list(PLANS[self._instance.spec.expert](self._instance))
        if self.excursions:
            rng = task_rng(self._instance.seed, self._instance.spec.name, 0xE5C)
            self._segments = with_excursions(self._segments, self.excursions, rng, self.excursion_seconds)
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
