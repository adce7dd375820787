"""The base of every policy-shaped LeafSystem (scripted expert, SDP policy, baselines), and
:class:`CallablePolicy`, which makes any Python function ``obs -> chunk`` one.

All of them share one set of ports, so any of them plugs into the station unchanged:

inputs
    ``static_rgb``, ``wrist_rgb`` (ImageRgba8U), ``proprioception`` (8-vector),
    ``instruction`` (abstract ``str``; may change during a rollout), ``skill_override``
    (1-vector; -1 lets the policy choose, 0..7 forces a skill), ``controller_status``
    (the station's 3-vector [ready, executing chunk id, code]).
outputs
    ``action_chunk`` (7k), ``chunk_id`` (1), ``skill`` (1: the skill behind the current
    action), ``skill_scores`` (8), ``current_action`` (7: the target of this policy tick in the
    chunk :meth:`compute_chunk` returned; what demonstrations record as the action of the step).
    A subclass may send the controller a perturbed copy of its chunk (:meth:`executed_chunk`,
    for noise-injected demonstrations); ``current_action`` stays the unperturbed label.

Every output is served from discrete state, updated by one periodic event at the policy rate:
a new chunk is computed only when the controller is ready *and* executes our latest chunk,
so there is no algebraic loop and exactly one inference per chunk.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, EventStatus, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from sdp_drake.actions import ACTION_DIM
from sdp_drake.skills import NUM_SKILLS
from sdp_drake.systems.station import POLICY_OFFSET, rgb_pixels


class ChunkedPolicySystem(LeafSystem):
    """Subclasses implement :meth:`compute_chunk`; this class owns the ports and the timing."""

    def __init__(self, chunk_size: int, period: float, image_size: tuple[int, int] = (128, 128)):
        super().__init__()
        self.chunk_size = int(chunk_size)
        self.period = float(period)
        w, h = image_size
        self.static_rgb_port = self.DeclareAbstractInputPort("static_rgb", AbstractValue.Make(ImageRgba8U(w, h)))
        self.wrist_rgb_port = self.DeclareAbstractInputPort("wrist_rgb", AbstractValue.Make(ImageRgba8U(w, h)))
        self.proprio_port = self.DeclareVectorInputPort("proprioception", 8)
        self.instruction_port = self.DeclareAbstractInputPort("instruction", AbstractValue.Make(""))
        self.override_port = self.DeclareVectorInputPort("skill_override", 1)
        self.status_port = self.DeclareVectorInputPort("controller_status", 3)

        k = self.chunk_size
        # One discrete group: [chunk sent (7k), chunk labelled (7k), chunk_id, tick of emission,
        # scores (8), skills per action (k), tick]
        self._layout = {"chunk": slice(0, ACTION_DIM * k), "label": slice(ACTION_DIM * k, 2 * ACTION_DIM * k)}
        i = 2 * ACTION_DIM * k
        for name, n in (("chunk_id", 1), ("emit_tick", 1), ("scores", NUM_SKILLS), ("skills", k), ("tick", 1)):
            self._layout[name] = slice(i, i + n)
            i += n
        self._state = self.DeclareDiscreteState(i)
        self.DeclarePeriodicDiscreteUpdateEvent(period, POLICY_OFFSET, self._update)
        self.DeclareVectorOutputPort("action_chunk", ACTION_DIM * k, self._out("chunk"),
                                     {self.discrete_state_ticket(self._state)})
        self.DeclareVectorOutputPort("chunk_id", 1, self._out("chunk_id"), {self.discrete_state_ticket(self._state)})
        self.DeclareVectorOutputPort("skill_scores", NUM_SKILLS, self._out("scores"),
                                     {self.discrete_state_ticket(self._state)})
        self.DeclareVectorOutputPort("skill", 1, self._calc_skill, {self.discrete_state_ticket(self._state)})
        self.DeclareVectorOutputPort("current_action", ACTION_DIM, self._calc_current_action,
                                     {self.discrete_state_ticket(self._state)})

    # -- subclass API ---------------------------------------------------------------------
    def compute_chunk(self, context: Context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (chunk (k, 7), skill id per action (k,), skill scores (8,))."""
        raise NotImplementedError

    def on_initialize(self, context: Context) -> None:
        """Called before the first chunk of a rollout (subclasses reset episode memory)."""

    def sampler_state(self) -> object:
        """The random state, held outside the Drake context, that later chunks depend on (None:
        none), so that a fork can hand it back to the rollout it leaves (``eval --steer``)."""
        return None

    def restore_sampler_state(self, state: object) -> None:
        """Go on from a :meth:`sampler_state`."""

    def executed_chunk(self, chunk: np.ndarray, skills: np.ndarray) -> np.ndarray:
        """The chunk (k, 7) sent to the controller for the chunk :meth:`compute_chunk` returned;
        the same chunk unless a subclass perturbs it."""
        return chunk

    # -- helpers for subclasses -----------------------------------------------------------
    def read_image(self, port, context: Context) -> np.ndarray:
        """The RGB pixels (H, W, 3) uint8 of an ImageRgba8U input."""
        return rgb_pixels(port.Eval(context))

    def read_skill_override(self, context: Context) -> int:
        if not self.override_port.HasValue(context):
            return -1
        return int(round(self.override_port.Eval(context)[0]))

    def read_instruction(self, context: Context) -> str:
        return str(self.instruction_port.Eval(context))

    def replace_chunk(self, context: Context, chunk: np.ndarray) -> None:
        """Replace the chunk emitted at the last tick, before the controller consumes it (within
        one controller period): for a caller that has the chunk only after that tick asked for it
        (the gym environment's ``step``). ``context`` is this system's own context."""
        state = context.get_mutable_discrete_state(self._state)
        x = state.value().copy()
        chunk = as_chunk(chunk, self.chunk_size)
        x[self._layout["label"]] = chunk.ravel()
        x[self._layout["chunk"]] = np.asarray(self.executed_chunk(chunk, x[self._layout["skills"]]), float).ravel()
        state.set_value(x)

    # -- internals ------------------------------------------------------------------------
    def _out(self, name: str):
        sl = self._layout[name]

        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(context.get_discrete_state(self._state).value()[sl])

        return calc

    def _index_in_chunk(self, x: np.ndarray) -> int:
        j = int(x[self._layout["tick"]][0] - x[self._layout["emit_tick"]][0])
        return int(np.clip(j, 0, self.chunk_size - 1))

    def _calc_skill(self, context: Context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).value()
        output.SetFromVector([x[self._layout["skills"]][self._index_in_chunk(x)]])

    def _calc_current_action(self, context: Context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).value()
        chunk = x[self._layout["label"]].reshape(self.chunk_size, ACTION_DIM)
        output.SetFromVector(chunk[self._index_in_chunk(x)])

    def _update(self, context: Context, discrete_state: DiscreteValues) -> EventStatus:
        x = context.get_discrete_state(self._state).value().copy()
        L = self._layout
        tick = x[L["tick"]][0] + 1.0
        x[L["tick"]] = tick
        ready, executing, _code = self.status_port.Eval(context)
        our_id = x[L["chunk_id"]][0]
        if ready > 0.5 and executing == our_id:
            if our_id == 0:
                self.on_initialize(context)
            chunk, skills, scores = self.compute_chunk(context)
            chunk = np.asarray(chunk, float).reshape(self.chunk_size, ACTION_DIM)
            skills = np.asarray(skills).reshape(self.chunk_size)
            x[L["label"]] = chunk.ravel()
            x[L["chunk"]] = np.asarray(self.executed_chunk(chunk, skills), float).reshape(-1)
            x[L["skills"]] = skills.astype(float)
            x[L["scores"]] = np.asarray(scores, float).reshape(NUM_SKILLS)
            x[L["chunk_id"]] = our_id + 1
            x[L["emit_tick"]] = tick
        discrete_state.set_value(self._state, x)
        return EventStatus.Succeeded()


# ===================================================================== plain callables as policies

Observation = dict[str, Any]
PolicyFunction = Callable[[Observation], np.ndarray]


def as_chunk(value: Any, chunk_size: int) -> np.ndarray:
    """``value`` as a ``(chunk_size, 7)`` float chunk (given so or flat); else a one-line error."""
    try:
        chunk = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"an action chunk is an array of numbers, got {type(value).__name__}") from None
    if chunk.shape not in ((chunk_size, ACTION_DIM), (chunk_size * ACTION_DIM,)):
        raise ValueError(f"an action chunk for this station has shape ({chunk_size}, {ACTION_DIM}) "
                         f"(or {chunk_size * ACTION_DIM} entries flat), got {chunk.shape}")
    return chunk.reshape(chunk_size, ACTION_DIM)


class CallablePolicy(ChunkedPolicySystem):
    """Any Python callable ``fn(observation) -> chunk`` as a policy-shaped system, called once
    per chunk, so that a policy trained elsewhere runs (and is evaluated) in the station.

    The observation is :meth:`observation`'s dict, the gym environment's observation too, and
    beside it ``skill_override``: the skill forced through that input (its index, -1: none), which
    a scripted policy may follow (``eval --steer`` forks such a policy as it forks a router). When
    ``fn`` has a ``reset(seed)`` method, it is called before each rollout with the seed of
    :meth:`reseed` (evaluation passes each episode's, as :class:`SdpPolicy` reseeds its sampler).
    It reports no skill (-1)."""

    def __init__(self, fn: PolicyFunction, chunk_size: int, period: float, image_size: tuple[int, int] = (128, 128)):
        super().__init__(chunk_size, period, image_size)
        self.fn = fn
        self.seed = 0

    def observation(self, context: Context) -> Observation:
        """The two RGB images (H, W, 3) uint8, proprioception (8,) and the instruction, as copies."""
        return {"static_rgb": self.read_image(self.static_rgb_port, context),
                "wrist_rgb": self.read_image(self.wrist_rgb_port, context),
                "proprioception": np.array(self.proprio_port.Eval(context), dtype=np.float64),
                "instruction": self.read_instruction(context)}

    def reseed(self, seed: int) -> None:
        self.seed = int(seed)

    def on_initialize(self, context: Context) -> None:
        reset = getattr(self.fn, "reset", None)
        if callable(reset):
            reset(self.seed)

    def compute_chunk(self, context: Context):
        observation = {**self.observation(context), "skill_override": self.read_skill_override(context)}
        chunk = as_chunk(self.fn(observation), self.chunk_size)
        return chunk, np.full(self.chunk_size, -1.0), np.zeros(NUM_SKILLS)


def callable_policy_factory(fn: PolicyFunction):
    """A ``policy_factory`` for :func:`sdp_drake.systems.rollout.build_closed_loop`."""
    def factory(station) -> CallablePolicy:
        sc = station.scenario
        static = next(c for c in sc.cameras if c.name == "static")
        return CallablePolicy(fn, sc.chunk_size, sc.policy_period, (static.width, static.height))
    return factory


def resolve_policy(reference: str) -> PolicyFunction:
    """The callable that ``MODULE:NAME`` or ``FILE.py:NAME`` names; ``MODULE`` is imported from
    ``sys.path`` or else the working directory (appended to ``sys.path``, as a CLI user expects)."""
    module_name, sep, name = str(reference).rpartition(":")
    if not sep or not module_name or not name:
        raise ValueError(f"a policy is given as MODULE:FUNCTION or FILE.py:FUNCTION, got {reference!r}")
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            if not path.is_file():
                raise ValueError(f"policy file {path} does not exist")
            spec = importlib.util.spec_from_file_location(path.stem, path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        else:
            if os.getcwd() not in sys.path:
                sys.path.append(os.getcwd())
            module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"cannot import the policy's module {module_name!r}: {exc}") from None
    fn: Any = module
    for part in name.split("."):
        if not hasattr(fn, part):
            raise ValueError(f"module {module_name!r} has no {name!r} (from the policy {reference!r})")
        fn = getattr(fn, part)
    if not callable(fn):
        raise ValueError(f"{reference!r} is a {type(fn).__name__}, not a callable obs -> chunk")
    return fn
