"""``StationEnv``: the station as a gymnasium environment, on ``sdp-drake eval``'s protocol.

The environment is evaluation's closed loop with a :class:`CallablePolicy` whose function
hands the observation out to ``step``'s caller: a step receives one chunk (or one action),
runs it through the station's toppra controller, and returns at the policy tick at which the
closed loop would ask for the next chunk, with what the policy would see then. Episodes,
success (held for ``SETTLE_TIME``) and time limits are evaluation's, tick for tick.
"""

from __future__ import annotations

import string
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sdp_drake.actions import ACTION_DIM, GRIPPER_MAX_OPENING
from sdp_drake.systems.policy_loop import episode_instance
from sdp_drake.systems.policy_system import as_chunk, callable_policy_factory
from sdp_drake.systems.rollout import SETTLE_TIME, build_closed_loop, run_episode
from sdp_drake.systems.scene import episode_seed, place_distractors, run_scenario, scene_of
from sdp_drake.systems.station import POLICY_OFFSET
from sdp_drake.systems.tasks import WorldView, check_success, load_task, match_instruction, sample_instance, task_names

# The box the action space declares: TCP position (m), rotation vector (rad), opening (m).
# Targets outside the arm's reach are rejected by the controller (the arm stops), not clipped.
ACTION_LOW = np.array([-1.0, -1.0, -0.1, -np.pi, -np.pi, -np.pi, 0.0])
ACTION_HIGH = np.array([1.0, 1.0, 1.2, np.pi, np.pi, np.pi, GRIPPER_MAX_OPENING])
ACTION_MODES = ("chunk", "action")
RESET_OPTIONS = ("task", "instruction", "episode")
# How far (rad, m) the observation space lets a joint or a finger pass its limit.
PROPRIO_MARGIN = (0.5, 0.01)
INSTRUCTION_MAX_LENGTH = 256
# A step stops this long after a policy tick: after the policy's update (POLICY_OFFSET), before
# the controller's next one (a controller period later) could consume the chunk it emitted.
_AFTER_TICK_FACTOR = 1.5


class StationEnv(gym.Env):
    """The SDP station with one task instance per episode, as ``sdp-drake eval`` runs it.

    ``task``: the task of every reset that names none (None: one drawn per reset).
    ``scenario``: a scenario YAML (None: the default scene). ``action_mode``: ``"chunk"``, one
    ``(k, 7)`` chunk per step (the first ``execute_steps`` of it executed, default all), or
    ``"action"``, one 7-D action per step and policy tick (``execute_steps`` 1).
    ``time_limit`` (s) replaces every task's. See docs/gym.md for the spaces and the protocol.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task: str | None = None, scenario: str | Path | None = None, action_mode: str = "chunk",
                 execute_steps: int | None = None, time_limit: float | None = None,
                 render_mode: str | None = None):
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
        if action_mode == "action" and execute_steps not in (None, 1):
            raise ValueError(f"action_mode 'action' executes one action per step; execute_steps={execute_steps}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if time_limit is not None and not time_limit > 0:
            raise ValueError(f"time_limit must be > 0 seconds, got {time_limit}")
        if task is not None:
            _task_spec(task)
        self.task, self.action_mode, self.time_limit, self.render_mode = task, action_mode, time_limit, render_mode
        scenario_run = run_scenario(None if scenario is None else str(scenario),
                                    1 if action_mode == "action" else execute_steps)
        self._loop = build_closed_loop(scenario_run, callable_policy_factory(self._hand_out))
        self.station = self._loop.station
        sc = self.station.scenario
        self.chunk_size, self.period = sc.chunk_size, sc.policy_period
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.period)}
        cams = {c.name: c for c in sc.cameras}
        self.observation_space = spaces.Dict({
            "static_rgb": spaces.Box(0, 255, (cams["static"].height, cams["static"].width, 3), np.uint8),
            "wrist_rgb": spaces.Box(0, 255, (cams["wrist"].height, cams["wrist"].width, 3), np.uint8),
            "proprioception": spaces.Box(*_proprioception_bounds(self.station.arm), (8,), np.float64),
            "instruction": spaces.Text(INSTRUCTION_MAX_LENGTH, charset=string.printable),
        })
        shape = (ACTION_DIM,) if action_mode == "action" else (self.chunk_size, ACTION_DIM)
        self.action_space = spaces.Box(np.broadcast_to(ACTION_LOW, shape), np.broadcast_to(ACTION_HIGH, shape),
                                       shape, np.float64)
        self.instance = None  # the episode's TaskInstance (privileged: roles, initial poses)
        self._base_seed: int | None = None
        self._episode = 0
        self._request: dict[str, Any] | None = None
        self._over = True

    # -- gymnasium API --------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new episode: instance ``episode_seed(seed, i)`` of the task, as evaluation's episode
        ``i`` of ``seed``; ``i`` counts resets since the last seeded one (or ``options["episode"]``).
        ``options``: ``task`` (a name), ``instruction`` (text; it picks the task and roles when it
        is one of the tasks' phrasings), ``episode`` (the index ``i``)."""

        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; known: {', '.join(RESET_OPTIONS)}")
        if seed is not None:
            self._base_seed, self._episode = int(seed), 0
        elif self._base_seed is None:
            self._base_seed, self._episode = int(self.np_random.integers(2**31)), 0
        else:
            self._episode += 1
        if "episode" in options:
            episode = options["episode"]
            if not isinstance(episode, (int, np.integer)) or episode < 0:
                raise ValueError(f"options['episode'] must be an int >= 0, got {episode!r}")
            self._episode = int(episode)
        self.instance = self._instance(options.get("task", self.task), options.get("instruction"))
        # time_limit 0 writes the instance into the world and initialises, simulating nothing
        run_episode(self._loop, self.instance, record=False, time_limit=0.0)
        plant = self.station.plant
        self._world = WorldView(plant, plant.GetMyContextFromRoot(self._loop.simulator.get_context()))
        self._limit = self.instance.spec.time_limit if self.time_limit is None else self.time_limit
        self._t, self._success_since, self._over, self._request = 0.0, None, False, None
        self._loop.simulator.AdvanceTo(self._after_tick(0.0))  # the first tick asks for a chunk
        if self._request is None:
            raise RuntimeError("the policy was not asked for a first chunk")
        return self._take_request(), self._info()

    def step(self, action):
        """Execute one chunk (or action) until the next policy tick that asks for a chunk, the
        episode's success (held ``SETTLE_TIME``) or its time limit."""

        if self.instance is None or self._over:
            raise RuntimeError("the episode is over or not started: call reset() first")
        policy = self._loop.policy
        policy.replace_chunk(policy.GetMyMutableContextFromRoot(self._loop.simulator.get_mutable_context()),
                             self._as_chunk(action))
        self._request = None
        settled = at_limit = False
        while not (settled or at_limit):
            self._t = min(self._limit, self._t + self.period)
            self._loop.simulator.AdvanceTo(self._t)
            if check_success(self._world, self.instance):
                self._success_since = self._t if self._success_since is None else self._success_since
                settled = self._t - self._success_since >= SETTLE_TIME - 1e-9
            else:
                self._success_since = None
            at_limit = self._t >= self._limit - 1e-9
            if not (settled or at_limit):
                self._loop.simulator.AdvanceTo(self._after_tick(self._t))
                if self._request is not None:
                    break
        terminated = settled or (at_limit and self._success_since is not None)
        truncated = at_limit and not terminated
        self._over = terminated or truncated
        obs = self._take_request() if self._request is not None else self._observe()
        return obs, float(terminated), terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        """The static camera's latest frame (H, W, 3) uint8 in ``"rgb_array"`` mode, else None."""
        if self.render_mode != "rgb_array":
            return None
        return self._observe()["static_rgb"]

    # -- privileged access (experts, debugging) -------------------------------------------
    def station_output(self, name: str) -> np.ndarray:
        """The value of a vector output of the station (``plant_state``, ``controller_status``,
        ``ee_pose``, ...; see :mod:`sdp_drake.systems.station`) now, as a copy."""
        diagram = self.station.diagram
        if not diagram.HasOutputPort(name):
            raise ValueError(f"the station has no output {name!r}")
        context = diagram.GetMyContextFromRoot(self._loop.simulator.get_context())
        return np.array(diagram.GetOutputPort(name).Eval(context), dtype=float)

    # -- internals ------------------------------------------------------------------------
    def _hand_out(self, obs: dict[str, Any]) -> np.ndarray:
        """The closed loop's policy function: keep the observation for ``step``'s caller and
        emit a placeholder, which ``step`` replaces before the controller reads it. The env's
        observation is the space's keys (a callable in evaluation also gets ``skill_override``)."""
        self._request = {k: obs[k] for k in self.observation_space.spaces}
        return np.zeros((self.chunk_size, ACTION_DIM))

    def _take_request(self) -> dict[str, Any]:
        obs, self._request = self._request, None
        return obs

    def _observe(self) -> dict[str, Any]:
        policy = self._loop.policy
        return policy.observation(policy.GetMyContextFromRoot(self._loop.simulator.get_context()))

    def _after_tick(self, t: float) -> float:
        return t + _AFTER_TICK_FACTOR * POLICY_OFFSET

    def _as_chunk(self, action) -> np.ndarray:
        if self.action_mode == "chunk":
            return as_chunk(action, self.chunk_size)
        return np.tile(as_chunk(action, 1), (self.chunk_size, 1))  # only its first row is executed

    def _instance(self, task: str | None, instruction: str | None):
        """Evaluation's instance of this episode; with an instruction, its task and roles."""

        if instruction is None:
            if task is None:
                names = task_names()
                task = names[int(self.np_random.integers(len(names)))]
            _task_spec(task)
            return episode_instance(self._loop, task, self._base_seed, self._episode)
        if not isinstance(instruction, str) or instruction not in self.observation_space["instruction"]:
            raise ValueError(f"an instruction is a string of 1 to {INSTRUCTION_MAX_LENGTH} printable ASCII "
                             f"characters, got {instruction!r}")
        scene = scene_of(self.station.scenario)
        matched = match_instruction(instruction, list(scene.blocks))
        if matched is None and task is None:
            raise ValueError(f"instruction {instruction!r} is none of the tasks' phrasings (see `sdp-drake tasks`); "
                             "give options['task'] as well")
        if matched is not None and task is not None and matched[0].name != task:
            raise ValueError(f"instruction {instruction!r} is one of task {matched[0].name!r}'s, not {task!r}'s")
        spec, roles, choices = matched if matched is not None else (_task_spec(task), None, None)
        inst = sample_instance(spec, episode_seed(self._base_seed, self._episode), list(scene.blocks), roles,
                               choices, instruction)
        if scene.distractors:
            inst = replace(inst, block_poses={**inst.block_poses, **place_distractors(inst, scene.distractors,
                                                                                      inst.seed)})
        return inst

    def _info(self) -> dict[str, Any]:
        return {"task": self.instance.spec.name, "instance_seed": int(self.instance.seed),
                "time_s": round(self._t, 9), "is_success": self._over and self._success_since is not None,
                "chunk_status": int(self.station_output("controller_status")[2])}


def _proprioception_bounds(arm) -> tuple[np.ndarray, np.ndarray]:
    """The joints' limits and the fingers' travel, widened by what contact lets them overshoot."""
    finger = arm.gripper_limits.opening_max / 2
    return (np.r_[arm.arm_limits.position_lower - PROPRIO_MARGIN[0], -PROPRIO_MARGIN[1], -PROPRIO_MARGIN[1]],
            np.r_[arm.arm_limits.position_upper + PROPRIO_MARGIN[0], finger + PROPRIO_MARGIN[1],
                  finger + PROPRIO_MARGIN[1]])


def _task_spec(name: str):
    """The task called ``name``; a ValueError that lists the known tasks otherwise."""

    try:
        return load_task(name)
    except KeyError as exc:
        raise ValueError(exc.args[0]) from None
