"""Chains of instructions in one scene without reset (CALVIN-style): ``sdp-drake eval --chains``.

A chain is ``CHAIN_LENGTH`` tasks that one scene can do one after the other; the world is
reset once, and each subtask's success predicate is checked against the world as the last one
left it. The average number of tasks completed in a row is the chain's score.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sdp_drake.chain_tasks import CHAIN_LENGTH, CHAIN_TASKS
from sdp_drake.systems.expert import ScriptedExpert
from sdp_drake.systems.rollout import SETTLE_TIME, EpisodeResult, prepare_policy
from sdp_drake.systems.scene import make_instance, scene_of
from sdp_drake.systems.tasks import TaskInstance, WorldView, check_success, colour_of, load_task, set_initial_state


@dataclass(frozen=True)
class ChainStep:
    task: str
    roles: dict[str, str]


def sample_chain(rng: np.random.Generator, blocks: Sequence[str], allowed: Sequence[str] = CHAIN_TASKS,
                 length: int = CHAIN_LENGTH, drawer_open: bool = False) -> list[ChainStep]:
    """``length`` tasks that one scene can do one after the other: the drawer toggles, a block
    put in the bin or stacked (top and base) is used no more; no task twice in a row unless it
    is the only one possible."""
    free = list(blocks)
    steps: list[ChainStep] = []
    for _ in range(length):
        cands = []
        for name in allowed:
            roles = load_task(name).roles
            if name == "open_drawer" and drawer_open or name == "close_drawer" and not drawer_open:
                continue
            if len(roles) <= len(free):
                cands.append(name)
        if not cands:
            raise ValueError(f"tasks {list(allowed)} cannot form a chain of {length} in one scene")
        fresh = [c for c in cands if not steps or c != steps[-1].task]
        name = str((fresh or cands)[rng.integers(len(fresh or cands))])
        spec_roles = load_task(name).roles
        chosen = rng.choice(len(free), size=len(spec_roles), replace=False) if spec_roles else []
        roles = {r: free[i] for r, i in zip(spec_roles, chosen)}
        if name in ("block_in_bin", "stack_blocks"):
            free = [b for b in free if b not in roles.values()]
        drawer_open = {"open_drawer": True, "close_drawer": False}.get(name, drawer_open)
        steps.append(ChainStep(name, roles))
    return steps


def chain_seed(seed: int, index: int) -> int:
    """The seed of chain ``index`` of evaluation seed ``seed`` (apart from episode seeds)."""
    return int(np.random.SeedSequence([seed, index, 0xC4A1]).generate_state(1, dtype=np.uint32)[0])


def _subtask_instance(step: ChainStep, world, blocks: Sequence[str], rng: np.random.Generator, seed: int):
    """The instance of a chain step with the world as it is now: predicates that compare to an
    initial pose (push, rotate) compare to the pose at the start of this subtask."""
    spec = load_task(step.task)
    poses = {b: world.body_pose(b) for b in blocks}
    choices = {k: str(v[rng.integers(len(v))]) for k, v in sorted(spec.choices.items())}
    if "side" in choices:  # push towards the side with room (the region's y bounds, no block in the way)
        p = poses[step.roles["block"]].translation()
        def clear(side: str) -> bool:
            sign = 1.0 if side == "left" else -1.0
            if not -0.2 < p[1] + sign * 0.16 < 0.22:
                return False
            return not any(abs(q.translation()[0] - p[0]) < 0.07 and 0 < sign * (q.translation()[1] - p[1]) < 0.2
                           for n, q in poses.items() if n != step.roles["block"])
        options = [s for s in spec.choices["side"] if clear(s)] or list(spec.choices["side"])
        choices["side"] = choices["side"] if choices["side"] in options else options[0]
    template = spec.instructions[rng.integers(len(spec.instructions))]
    text = template.format(**{r: colour_of(o) for r, o in step.roles.items()}, **choices)
    return TaskInstance(spec, dict(step.roles), choices, text, poses, world.drawer_opening(), seed)


def _reset_chain_scene(loop, seed: int):
    """Reset the world once for a chain: the layout of ``seed``, the drawer closed. Returns the
    world view and the scene."""
    station, sim = loop.station, loop.simulator
    scene = scene_of(station.scenario)
    layout = make_instance(load_task("open_drawer"), seed, scene)  # no roles: a plain layout, drawer closed
    context = sim.get_mutable_context()
    loop.diagram.SetDefaultContext(context)
    context.SetTime(0.0)
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    set_initial_state(station.plant, plant_context, layout, np.asarray(station.scenario.home_q))
    prepare_policy(loop, seed)
    return WorldView(station.plant, plant_context), scene


def _run_subtask(loop, world, inst, first: bool, t: float, time_limit: float | None) -> tuple[bool, float]:
    """Give the policy subtask ``inst`` and run until its predicate has held for
    :data:`~sdp_drake.systems.rollout.SETTLE_TIME` or its time limit; returns (success, time)."""
    sim = loop.simulator
    loop.instruction.text = inst.instruction
    if isinstance(loop.policy, ScriptedExpert):
        loop.policy.set_task(inst)
        if not first:  # the first subtask initialises at its first chunk, as in run_episode
            loop.policy.on_initialize(loop.policy.GetMyContextFromRoot(sim.get_context()))
    if first:
        sim.Initialize()
    t_start, dt = t, loop.station.scenario.policy_period
    limit = inst.spec.time_limit if time_limit is None else time_limit
    success_since = None
    while t < t_start + limit - 1e-9:
        t = min(t_start + limit, t + dt)
        sim.AdvanceTo(t)
        if check_success(world, inst):
            success_since = t if success_since is None else success_since
            if t - success_since >= SETTLE_TIME - 1e-9:
                break
        else:
            success_since = None
            if getattr(loop.policy, "failed", False):  # the expert gave up
                break
    return success_since is not None, t


def run_chain(loop, seed: int, allowed: Sequence[str] = CHAIN_TASKS, time_limit: float | None = None,
              length: int = CHAIN_LENGTH) -> dict:
    """Roll out one chain of ``length`` instructions without resetting the world.

    The scene is reset once (layout of ``seed``); then for each subtask the instruction source's
    text changes (the expert gets the new task and replans from where it is), and the subtask
    runs until its predicate holds for :data:`~sdp_drake.systems.rollout.SETTLE_TIME` or its time
    limit. The chain stops at the first failure. Returns the chain's JSON record."""
    rng = np.random.default_rng(seed)
    world, scene = _reset_chain_scene(loop, seed)
    steps = sample_chain(rng, scene.blocks, allowed, length)
    loop.recorder.reset(enabled=False)
    record: dict[str, Any] = {"seed": seed, "completed": 0, "subtasks": []}
    t = 0.0
    for j, step in enumerate(steps):
        inst = _subtask_instance(step, world, scene.blocks, rng, seed)
        t_start = t
        ok, t = _run_subtask(loop, world, inst, j == 0, t, time_limit)
        record["subtasks"].append({"task": step.task, "instruction": inst.instruction, "roles": step.roles,
                                   "success": ok, "duration_s": round(t - t_start, 3)})
        if not ok:
            break
        record["completed"] += 1
    record["planned"] = [s.task for s in steps]
    return record


def sample_chain_ending(rng: np.random.Generator, blocks: Sequence[str], task: str, prefix: int,
                        allowed: Sequence[str] = CHAIN_TASKS) -> list[ChainStep]:
    """A chain of ``prefix`` tasks followed by ``task`` (drawn as :func:`sample_chain` draws,
    the draws that end otherwise discarded); ValueError when none ends in ``task``."""
    if task not in allowed:
        raise ValueError(f"{task!r} cannot end a chain; chainable: {', '.join(allowed)}")
    for _ in range(1000):
        steps = sample_chain(rng, blocks, allowed, prefix + 1)
        if steps[-1].task == task:
            return steps
    raise ValueError(f"no chain of {prefix} tasks that {task!r} can follow was drawn")


def run_after_chain(loop, task: str, seed: int, prefix: int, time_limit: float | None = None):
    """The scripted expert's episode of ``task`` in the scene as ``prefix`` chained tasks leave
    it (the arm where the last one ended, the drawer and the blocks where they were left), an
    :class:`~sdp_drake.systems.rollout.EpisodeResult` of that episode alone, or None when a
    task of the chain fails. The chain is drawn from ``seed``; the cameras render nothing
    before the recorded episode, which reads them first (systems/frame_hold.py)."""
    if not isinstance(loop.policy, ScriptedExpert):  # its prefix is run without images
        raise ValueError("run_after_chain runs the scripted expert's loop only")
    if prefix < 1:
        raise ValueError(f"after_tasks must be >= 1, got {prefix}")
    rng = np.random.default_rng(seed)
    world, scene = _reset_chain_scene(loop, seed)
    steps = sample_chain_ending(rng, scene.blocks, task, prefix)
    loop.recorder.reset(enabled=False)
    t = 0.0
    for j, step in enumerate(steps):
        inst = _subtask_instance(step, world, scene.blocks, rng, seed)
        last = j == len(steps) - 1
        if last:  # record from this tick on; the holds sample it (their update at t is still to run)
            loop.recorder.reset(enabled=True)
        t_start = t
        ok, t = _run_subtask(loop, world, inst, j == 0, t, time_limit)
        if not ok:
            return None
    rows = loop.recorder.rows
    return EpisodeResult(inst, True, t - t_start, rows, rows[0]["plant_state"], loop.station.scenario.policy_period)


def chain_summary(completed: Sequence[int], length: int = CHAIN_LENGTH) -> dict:
    """Success rate for 1..length tasks in a row and the average length, of one set of chains."""
    c = np.asarray(completed, int)
    return {"in_a_row": [float((c >= k).mean()) for k in range(1, length + 1)], "average_length": float(c.mean())}
