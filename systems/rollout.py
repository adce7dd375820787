"""Closed-loop rollouts: the station wired to a policy-shaped system, run until success or a
time limit, optionally recorded as a demonstration and as a Meshcat HTML animation.

The same code runs the scripted expert (demonstrations) and learned policies (evaluation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from sdp_drake.demos import Episode
from sdp_drake.skills import NUM_SKILLS
from sdp_drake.systems.expert import ExpertOptions, ScriptedExpert
from sdp_drake.systems.policy_system import ChunkedPolicySystem
from sdp_drake.systems.scenario import Scenario, executed_steps, load_scenario
from sdp_drake.systems.station import POLICY_OFFSET, Station, build_station, rgb_pixels
from sdp_drake.systems.tasks import TaskInstance, WorldView, check_success, colour_of, set_initial_state

# Seconds the world must stay successful before an episode counts as solved (objects settle).
SETTLE_TIME = 0.5


class InstructionSource(LeafSystem):
    """An abstract ``str`` output that a rollout can change between steps (chain mode)."""

    def __init__(self, text: str = ""):
        super().__init__()
        self.text = text
        self.DeclareAbstractOutputPort("instruction", lambda: AbstractValue.Make(""), self._calc)

    def _calc(self, context: Context, output) -> None:
        output.set_value(self.text)


class RenderPositions(LeafSystem):
    """The plant positions the cameras would render from, sampled as :class:`FrameHold` samples
    (every policy tick, offset 0: the state before that instant's plant update), for a station
    that renders nothing (state-only collection: ``sdp-drake render`` renders them later)."""

    def __init__(self, plant_state_size: int, num_positions: int, period: float):
        super().__init__()
        self._num_positions = num_positions
        self._plant_state = self.DeclareVectorInputPort("plant_state", plant_state_size)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._sample)
        # kept outside the context, as the recorder keeps its rows: a publish event reads it
        self.positions: np.ndarray | None = None

    def _sample(self, context: Context, state) -> None:
        self.positions = np.array(self._plant_state.Eval(context)[: self._num_positions], copy=True)


class StepRecorder(LeafSystem):
    """Samples what a demonstration stores, once per policy tick, just after the policy's update."""

    def __init__(self, station: Station, policy: ChunkedPolicySystem, render_positions: RenderPositions | None = None):
        super().__init__()
        self.rows: list[dict[str, np.ndarray]] = []
        self._render_positions = render_positions
        self.from_skill: tuple[int, int] | None = None
        self.reset()
        sd = station.diagram
        self._ports = {}
        for name in ("static_rgb", "wrist_rgb"):
            if sd.HasOutputPort(name):  # absent when the scenario renders no cameras
                self._ports[name] = self.DeclareAbstractInputPort(name, sd.GetOutputPort(name).Allocate())
        for name in ("proprioception", "ee_pose", "plant_state", "gripper_state"):
            self._ports[name] = self.DeclareVectorInputPort(name, sd.GetOutputPort(name).size())
        self._ports["action"] = self.DeclareVectorInputPort("action", 7)
        self._ports["skill"] = self.DeclareVectorInputPort("skill", 1)
        self._ports["skill_scores"] = self.DeclareVectorInputPort("skill_scores", NUM_SKILLS)
        self.DeclarePeriodicPublishEvent(policy.period, 2 * POLICY_OFFSET, self._record)

    def reset(self, enabled: bool = True, from_skill: tuple[int, int] | None = None, frames: bool = True) -> None:
        """Empty the rows for a new episode. ``from_skill = (skill, n)``: record nothing before
        the tick at which the policy's skill becomes ``skill`` for the n-th time (n >= 1), and
        every tick from it on. ``frames=False`` keeps no camera frame in the rows, so that the
        cameras render only what the policy reads (systems/frame_hold.py)."""
        self.rows, self.enabled, self.from_skill, self.frames = [], enabled, from_skill, frames
        self._onsets, self._previous_skill = 0, -1

    def _record(self, context: Context) -> None:
        if not self.enabled:
            return
        if self.from_skill is not None and self._onsets < self.from_skill[1]:
            skill = int(round(float(self._ports["skill"].Eval(context)[0])))
            if skill == self.from_skill[0] and skill != self._previous_skill:
                self._onsets += 1
            self._previous_skill = skill
            if self._onsets < self.from_skill[1]:
                return
        row = {}
        if self._render_positions is not None:
            row["render_positions"] = self._render_positions.positions
        for name, port in self._ports.items():
            if name.endswith("rgb"):
                if self.frames:
                    row[name] = rgb_pixels(port.Eval(context))
            else:
                row[name] = np.array(port.Eval(context), copy=True)
        self.rows.append(row)


@dataclass
class ClosedLoop:
    diagram: Diagram
    station: Station
    policy: ChunkedPolicySystem
    instruction: InstructionSource
    recorder: StepRecorder
    simulator: Simulator
    meshcat: Meshcat | None = None
    # Keep each tick's camera frames in the rows (demonstrations, videos); False: render only
    # what the policy reads (evaluation)
    record_frames: bool = True


PolicyFactory = Callable[[Station], ChunkedPolicySystem]


def expert_factory(station: Station) -> ScriptedExpert:
    sc = station.scenario
    static = sc.cameras[[c.name for c in sc.cameras].index("static")]
    return ScriptedExpert(station.plant, sc.chunk_size, sc.policy_period, (static.width, static.height),
                          executed_steps(sc))


def build_closed_loop(scenario: Scenario | None = None, policy_factory: PolicyFactory = expert_factory,
                      meshcat: Meshcat | None = None, skill_override: int = -1) -> ClosedLoop:
    """The station, a policy-shaped system from ``policy_factory``, an instruction source and a
    demonstration recorder, in one diagram with its simulator."""
    scenario = load_scenario() if scenario is None else scenario
    builder = DiagramBuilder()
    station = build_station(scenario, meshcat)
    builder.AddNamedSystem("station", station.diagram)
    policy = builder.AddNamedSystem("policy", policy_factory(station))
    instruction = builder.AddNamedSystem("instruction", InstructionSource())
    override = builder.AddNamedSystem("skill_override", ConstantVectorSource([float(skill_override)]))
    sd = station.diagram
    for name in ("static_rgb", "wrist_rgb", "proprioception", "controller_status"):
        if sd.HasOutputPort(name):
            builder.Connect(sd.GetOutputPort(name), policy.GetInputPort(name))
    if policy.HasInputPort("plant_state"):
        builder.Connect(sd.GetOutputPort("plant_state"), policy.GetInputPort("plant_state"))
    builder.Connect(instruction.get_output_port(), policy.GetInputPort("instruction"))
    builder.Connect(override.get_output_port(), policy.GetInputPort("skill_override"))
    builder.Connect(policy.GetOutputPort("action_chunk"), sd.GetInputPort("action_chunk"))
    builder.Connect(policy.GetOutputPort("chunk_id"), sd.GetInputPort("chunk_id"))
    sampler = None
    if not station.frame_holds:  # nothing rendered: record what a later render needs
        plant = station.plant
        sampler = builder.AddNamedSystem("render_positions", RenderPositions(
            plant.num_positions() + plant.num_velocities(), plant.num_positions(), station.scenario.policy_period))
        builder.Connect(sd.GetOutputPort("plant_state"), sampler.get_input_port())
    recorder = builder.AddNamedSystem("recorder", StepRecorder(station, policy, sampler))
    for name in ("static_rgb", "wrist_rgb", "proprioception", "ee_pose", "plant_state", "gripper_state"):
        if recorder.HasInputPort(name):
            builder.Connect(sd.GetOutputPort(name), recorder.GetInputPort(name))
    builder.Connect(policy.GetOutputPort("current_action"), recorder.GetInputPort("action"))
    builder.Connect(policy.GetOutputPort("skill"), recorder.GetInputPort("skill"))
    builder.Connect(policy.GetOutputPort("skill_scores"), recorder.GetInputPort("skill_scores"))
    diagram = builder.Build()
    diagram.set_name("closed_loop")
    simulator = Simulator(diagram)
    return ClosedLoop(diagram, station, policy, instruction, recorder, simulator, meshcat)


@dataclass
class EpisodeResult:
    """One rollout; ``rows`` holds what :class:`StepRecorder` sampled at every policy tick."""

    instance: TaskInstance
    success: bool
    duration: float
    rows: list[dict[str, np.ndarray]] = field(default_factory=list)
    init_state: np.ndarray | None = None
    period: float = 0.1  # seconds between rows
    finished: bool = True  # False: recorded only in part (a start or mid-task scene)
    colour_words: dict[str, str] | None = None  # block -> the word its instruction uses (randomised scenes)
    excursion_ticks: dict[int, int] = field(default_factory=dict)  # tick -> the expert's excursion segment
    scene: str | None = None  # the episode's scenario as JSON, where it was not rendered (state files)

    def series(self, key: str) -> np.ndarray:
        """The recorded ``key`` (e.g. ``"ee_pose"``, ``"skill_scores"``) stacked over ticks."""
        if not self.rows:
            return np.zeros((0,))
        return np.stack([r[key] for r in self.rows])

    @property
    def times(self) -> np.ndarray:
        return np.arange(len(self.rows)) * self.period

    @property
    def skills(self) -> np.ndarray:
        """The policy's skill id per tick (-1: none)."""
        return np.array([int(round(float(r["skill"][0]))) for r in self.rows], dtype=np.int64)


def run_episode(loop: ClosedLoop, instance: TaskInstance, *, record: bool = True,
                time_limit: float | None = None, meshcat_html: str | Path | None = None,
                stop_on_success: bool = True, override: tuple[float, int] | list[tuple[float, int]] | None = None,
                expert: ExpertOptions | None = None, from_skill: tuple[int, int] | None = None, max_rows: int | None = None) -> EpisodeResult:
    """Reset the world to ``instance``, run until success (held for :data:`SETTLE_TIME`) or
    the time limit, and return what happened.

    ``override = (t, skill)`` forces ``skill`` (an index into ``SKILLS``) through the loop's
    ``skill_override`` input from time ``t`` on: the next chunk the policy computes after ``t``
    is conditioned on it (a learned policy with a router; the expert ignores it). A list of
    such pairs, in time order, is a schedule (a skill plan); skill -1 hands back to the router.
    ``expert`` perturbs the scripted expert's executed chunks or inserts skill excursions into
    its plan (:class:`~sdp_drake.systems.expert.ExpertOptions`).
    ``from_skill`` is passed to :meth:`StepRecorder.reset`; the rollout then stops once
    ``max_rows`` ticks are recorded, and ``init_state`` is the state of the first one."""
    station, sim = loop.station, loop.simulator
    context = sim.get_mutable_context()
    loop.diagram.SetDefaultContext(context)
    context.SetTime(0.0)
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    set_initial_state(station.plant, plant_context, instance, np.asarray(station.scenario.home_q))
    if isinstance(loop.policy, ScriptedExpert):
        loop.policy.set_task(instance, expert or ExpertOptions())
    elif expert not in (None, ExpertOptions()):
        raise ValueError("action_noise, grasp_offset and excursions apply to the scripted expert only")
    loop.instruction.text = instance.instruction
    loop.recorder.reset(record, from_skill, frames=loop.record_frames)
    init_state = station.plant.GetPositionsAndVelocities(plant_context).copy()
    recording = meshcat_html is not None and station.visualizer is not None
    if recording:
        station.visualizer.StartRecording(set_transforms_while_recording=False)
    sim.Initialize()
    world = WorldView(station.plant, plant_context)
    limit = instance.spec.time_limit if time_limit is None else time_limit
    dt = station.scenario.policy_period
    t, success_since = 0.0, None
    pending = [] if override is None else [override] if isinstance(override, tuple) else list(override)
    source = loop.diagram.GetSubsystemByName("skill_override")
    while t < limit - 1e-9:
        while pending and t >= pending[0][0] - 1e-9:  # each set once; it holds until the next change or reset
            source.get_mutable_source_value(source.GetMyMutableContextFromRoot(context)).SetFromVector(
                [float(pending.pop(0)[1])])
        t = min(limit, t + dt)
        sim.AdvanceTo(t)
        if max_rows is not None and len(loop.recorder.rows) >= max_rows:
            break
        if check_success(world, instance):
            success_since = t if success_since is None else success_since
            if stop_on_success and t - success_since >= SETTLE_TIME - 1e-9:
                break
        else:
            success_since = None
            if getattr(loop.policy, "failed", False):  # the expert gave up
                break
    success = success_since is not None
    if recording:
        station.visualizer.StopRecording()
        station.visualizer.PublishRecording()
        Path(meshcat_html).write_text(station.meshcat.StaticHtml())
    if from_skill is not None and loop.recorder.rows:
        init_state = loop.recorder.rows[0]["plant_state"]
    excursion_ticks = dict(getattr(loop.policy, "excursion_ticks", {}))
    return EpisodeResult(instance, success, t, loop.recorder.rows, init_state, dt, excursion_ticks=excursion_ticks)


def forced_skills(result: EpisodeResult) -> np.ndarray:
    """Per recorded tick, the skill an expert excursion executed there, -1 on the plan."""
    forced = np.full(len(result.rows), -1, np.int64)
    ticks = [t for t in result.excursion_ticks if t < len(forced)]
    forced[ticks] = result.skills[ticks]
    return forced


def named_blocks(instance: TaskInstance, colour_words: dict[str, str] | None = None) -> tuple[str, ...]:
    """The blocks bound to the instance's roles, in the order its instruction names them."""
    words = instance.instruction.lower().replace(",", " ").replace(".", " ").split()
    said = {b: (colour_words or {}).get(b, colour_of(b)) for b in instance.roles.values()}
    return tuple(sorted(said, key=lambda b: words.index(said[b]) if said[b] in words else len(words)))


def episode_from_result(result: EpisodeResult, finished: bool = True):
    """The recorded rows of a rollout as a :class:`sdp_drake.demos.Episode`.

    ``finished=False`` marks a rollout cut short (``dones`` all 0, the LIBERO meaning of an
    episode that goes on): its last actions are not followed by a stop, so a dataset must not
    pad its chunks by repeating the last one."""
    rows = result.rows
    stack = result.series
    proprio = stack("proprioception")
    ee = stack("ee_pose")
    T = len(rows)
    rewards = np.zeros(T)
    dones = np.zeros(T)
    if result.success:
        rewards[-1] = 1.0
    dones[-1] = 1.0 if finished else 0.0
    forced = forced_skills(result) if result.excursion_ticks else None
    frames = "static_rgb" in rows[0]
    return Episode(
        task=result.instance.spec.name, instruction=result.instance.instruction, seed=int(result.instance.seed),
        actions=stack("action"), skills=result.skills,
        agentview_rgb=stack("static_rgb") if frames else None, eye_in_hand_rgb=stack("wrist_rgb") if frames else None,
        render_positions=None if frames else stack("render_positions"), scene=result.scene,
        joint_states=proprio[:, :6], gripper_states=proprio[:, 6:8], ee_pos=ee[:, :3], ee_ori=ee[:, 3:6],
        states=stack("plant_state"), rewards=rewards, dones=dones, init_state=result.init_state,
        named_blocks=named_blocks(result.instance, result.colour_words), forced_skills=forced,
    )


def prepare_policy(loop: ClosedLoop, policy_seed: int) -> None:
    """Reseed a learned policy's sampler (or a callable's ``reset``) for one episode; the expert
    has nothing to reseed."""
    reseed = getattr(loop.policy, "reseed", None)  # SdpPolicy and CallablePolicy have one
    if reseed is not None:
        reseed(policy_seed)
