"""Forcing skills in closed loop: ``eval --steer K`` and ``--force-skill-at T``.

A branch forces one skill through the policy's ``skill_override`` input for one chunk (1 s)
from a moment of an episode, and records what the arm executed; :mod:`sdp_drake.skill_motion` says whether that
motion is the skill.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from pydrake.systems.analysis import InitializeParams

from sdp_drake.analysis import _finish, _pyplot, markdown_table
from sdp_drake.skills import NUM_SKILLS, SKILLS
from sdp_drake.stats import rate_with_interval
from sdp_drake.skill_motion import SKILL_DEFINITIONS, Motion, executed_motion, steerability, steered
from sdp_drake.systems.policy_loop import closed_loop, episode_instance
from sdp_drake.systems.policy_system import CallablePolicy
from sdp_drake.systems.rollout import run_episode
from sdp_drake.systems.scene import episode_seed, make_instance, scene_of
from sdp_drake.systems.sdp_policy import SdpPolicy
from sdp_drake.systems.tasks import load_task, task_rng

# ------------------------------------------------------------------ forcing a skill in closed loop

def forced_skill_experiment(loop, instance, t_force: float, skills: Sequence[int] = range(NUM_SKILLS),
                            seed: int = 0) -> list[dict]:
    """From the state the policy reaches at ``t_force``, force each skill through the
    ``skill_override`` input and measure the motion of the first chunk computed under it.

    Every branch restarts from the same saved context (and sampler seed). Per skill: the skill
    the policy reports, the commanded TCP displacement over the chunk, the executed TCP
    displacement, rotation, turn about the vertical, tilt and gripper opening over the chunk's
    duration, and whether that motion is the skill by :data:`SKILL_DEFINITIONS`."""

    check_forceable(loop)
    loop.policy.reseed(seed)
    run_episode(loop, instance, record=False, time_limit=t_force, stop_on_success=False)
    return _fork_skills(loop, skills)


def steer_experiment(loop, instance, times: Sequence[float], skills: Sequence[int] = range(NUM_SKILLS),
                     seed: int = 0) -> list[dict]:
    """One free rollout of ``instance``, forking every skill at each of ``times`` (ascending):
    the branches of :func:`forced_skill_experiment` at every moment, each row with its ``t``
    and the skill the router itself chose at the last chunk before it (``router_skill``)."""

    check_forceable(loop)
    loop.policy.reseed(seed)
    times = sorted(float(t) for t in times)
    run_episode(loop, instance, record=False, time_limit=times[0], stop_on_success=False)
    sim, policy = loop.simulator, loop.policy
    context = sim.get_mutable_context()
    override = loop.diagram.GetSubsystemByName("skill_override")
    rows = []
    for t in times:
        if context.get_time() < t - 1e-9:
            sim.AdvanceTo(t)
        own = int(round(policy.GetOutputPort("skill").Eval(policy.GetMyContextFromRoot(context))[0]))
        free, sampler = context.Clone(), policy.sampler_state()  # each branch reseeds the sampler
        rows += [{**r, "t": round(t, 3), "router_skill": own} for r in _fork_skills(loop, skills)]
        context.SetTimeStateAndParametersFrom(free)  # the free rollout goes on, the router in charge
        policy.restore_sampler_state(sampler)
        override.get_mutable_source_value(override.GetMyMutableContextFromRoot(context)).SetFromVector([-1.0])
        sim.Initialize(InitializeParams(suppress_initialization_events=True))
    return rows


def check_forceable(loop) -> None:
    """ValueError unless the loop's policy follows a forced skill: a learned policy with a router,
    or a callable (its observation carries ``skill_override``)."""
    if isinstance(loop.policy, CallablePolicy):
        return
    if not isinstance(loop.policy, SdpPolicy):
        raise ValueError("forced skills need a learned policy (the scripted expert ignores skill_override)")
    if loop.policy.model.router is None:
        raise ValueError(f"variant {loop.policy.variant!r} has no router: no skill to force")


def _fork_skills(loop, skills: Sequence[int]) -> list[dict]:
    """From the loop's current context, one branch per skill forced for one chunk; the context
    is left at the last branch's end (callers restore what they need)."""
    sim, station, policy = loop.simulator, loop.station, loop.policy
    context = sim.get_mutable_context()
    saved = context.Clone()
    t_start = context.get_time()
    override = loop.diagram.GetSubsystemByName("skill_override")
    sd = station.diagram
    k, dt = policy.chunk_size, station.scenario.policy_period

    def read(ctx) -> tuple[float, np.ndarray, float, np.ndarray]:
        pctx, sctx = policy.GetMyContextFromRoot(ctx), sd.GetMyContextFromRoot(ctx)
        return (float(policy.GetOutputPort("chunk_id").Eval(pctx)[0]), sd.GetOutputPort("ee_pose").Eval(sctx).copy(),
                float(sd.GetOutputPort("gripper_state").Eval(sctx)[0]), policy.GetOutputPort("skill").Eval(pctx).copy())

    out = []
    for s in skills:
        context.SetTimeStateAndParametersFrom(saved)
        override.get_mutable_source_value(override.GetMyMutableContextFromRoot(context)).SetFromVector([float(s)])
        policy.on_initialize(policy.GetMyContextFromRoot(context))  # same sampler seed in every branch
        sim.Initialize(InitializeParams(suppress_initialization_events=True))
        t = context.get_time()
        chunk0, _, _, _ = read(context)
        emitted = None
        for _ in range(5 * k):  # the next chunk starts when the controller is done with this one
            t += dt
            sim.AdvanceTo(t)
            cid, ee, grip, reported = read(context)
            if cid != chunk0:
                chunk = policy.GetOutputPort("action_chunk").Eval(policy.GetMyContextFromRoot(context)).reshape(k, 7)
                emitted = (t, ee, grip, int(round(reported[0])), chunk)
                break
        if emitted is None:
            raise RuntimeError(f"no new chunk within {5 * k} ticks of t={t_start}")
        t_e, ee0, g0, reported, chunk = emitted
        sim.AdvanceTo(t_e + k * dt)
        _, ee1, g1, _ = read(context)
        row = {
            "forced": int(s), "forced_name": SKILLS[int(s)], "reported": reported,
            "emitted_at_s": round(t_e, 3),
            "commanded_dp": (chunk[-1, :3] - ee0[:3]).round(5).tolist(),
            **executed_motion(ee0, g0, ee1, g1),
        }
        row["steered"] = steered(SKILLS[int(s)], Motion.from_record(row))
        out.append(row)
    return out


def run_forced_job(spec, task: str, seed: int, t_force: float) -> dict:
    """Episode 0 of ``seed``: every skill forced at ``t_force`` (``sdp-drake eval --force-skill-at``)."""

    loop = closed_loop(spec)
    inst_seed = episode_seed(seed, 0)
    instance = make_instance(load_task(task), inst_seed, scene_of(loop.station.scenario))
    rows = forced_skill_experiment(loop, instance, t_force, seed=inst_seed)
    return {"task": task, "seed": seed, "instance_seed": instance.seed, "instruction": instance.instruction,
            "t_force": t_force, "branches": rows}


def steer_times(rng: np.random.Generator, duration: float, k: int, period: float = 0.1) -> list[float]:
    """``k`` moments drawn uniformly from the whole of an episode of ``duration`` seconds, on the
    policy's tick grid, at least one chunk before its end (a fork needs a chunk to run)."""
    last = max(period, duration - 1.0)
    return sorted(round(float(t) / period) * period for t in rng.uniform(period, last, size=k))


def steer_rng(task: str, instance_seed: int) -> np.random.Generator:
    """The stream that draws an episode's fork moments: the task's name is in it, so tasks whose
    instances share a seed are not forked at the same fractions of their episodes."""

    return task_rng(instance_seed, task, 0x57EE)


def run_steer_job(spec, task: str, seed: int, index: int, k: int) -> dict:
    """Episode ``index`` of evaluation ``seed``: its free rollout's duration, then every skill
    forced at ``k`` moments drawn over it (``sdp-drake eval --steer K``)."""

    loop = closed_loop(spec)
    instance = episode_instance(loop, task, seed, index, spec.phrasings)
    free = run_episode(loop, instance, record=False, time_limit=spec.time_limit)
    times = steer_times(steer_rng(task, instance.seed), free.duration, k, loop.station.scenario.policy_period)
    instance = episode_instance(loop, task, seed, index, spec.phrasings)  # reseeds the sampler as for the free run
    rows = steer_experiment(loop, instance, times, seed=instance.seed)
    return {"task": task, "seed": seed, "index": index, "instance_seed": instance.seed,
            "instruction": instance.instruction, "free_success": bool(free.success),
            "free_duration_s": round(free.duration, 3), "times": times, "branches": rows}


def steer_summary(episodes: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Steerability of ``run_steer_job`` records, and beside it how often the router itself chose
    each skill at the same moments."""
    branches = [b for e in episodes for b in e["branches"]]
    moments = {(e["task"], e["seed"], e["index"], b["t"]): b["router_skill"] for e in episodes for b in e["branches"]}
    chosen = list(moments.values())
    share = {s: (chosen.count(i) / len(chosen) if chosen else float("nan")) for i, s in enumerate(SKILLS)}
    return {**steerability(branches), "moments": len(moments), "router_share": share,
            "definitions": {s: text for s, (text, _) in SKILL_DEFINITIONS.items()}}


def steer_markdown(summary: Mapping[str, Any]) -> list[str]:
    """The steerability table of an evaluation report, as Markdown lines."""

    lines = [f"## Steering: every skill forced for one chunk at {summary['moments']} moments", "",
             "A branch counts when the executed motion is the forced skill by its definition; 95% Wilson "
             "intervals. *Router's own choice*: how often the router picked the skill at those moments.", ""]
    rows = [[s, summary["definitions"][s], rate_with_interval(r["steered"], r["branches"]),
             f"{100 * summary['router_share'][s]:.0f}%"] for s, r in summary["per_skill"].items()]
    o = summary["overall"]
    rows.append(["**all skills**", "", f"**{rate_with_interval(o['steered'], o['branches'])}**", ""])
    return lines + [markdown_table(["Forced skill", "Counts when", "Steered", "Router's own choice"], rows), ""]


def steer_matrix(branches: Iterable[Mapping[str, Any]]) -> np.ndarray:
    """(8, 8): row i, column j the share of branches forcing skill i whose motion meets skill j's
    definition (the diagonal is the steered rate; a good policy has little off it, bar the two
    vertical turns, yaw and rotate, which share a definition)."""
    hits, counts = np.zeros((NUM_SKILLS, NUM_SKILLS)), np.zeros(NUM_SKILLS)
    for b in branches:
        m = Motion.from_record(b)
        counts[b["forced"]] += 1
        hits[b["forced"]] += [steered(s, m) for s in SKILLS]
    with np.errstate(invalid="ignore"):
        return hits / counts[:, None]


def plot_steer_matrix(branches: Iterable[Mapping[str, Any]], path: str | None = None, title: str | None = None):
    """The forced skill (rows) against the skills the executed motion is (columns), as a heat map."""

    m = steer_matrix(list(branches))
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 5.4))
    image = ax.imshow(m, vmin=0, vmax=1, cmap="viridis")
    for i in range(NUM_SKILLS):
        for j in range(NUM_SKILLS):
            if not np.isnan(m[i, j]):
                ax.text(j, i, f"{100 * m[i, j]:.0f}", ha="center", va="center", fontsize=7,
                        color="white" if m[i, j] < 0.6 else "black")
    ax.set_xticks(range(NUM_SKILLS))
    ax.set_yticks(range(NUM_SKILLS))
    ax.set_xticklabels(SKILLS, rotation=60, ha="right", fontsize=8)
    ax.set_yticklabels(SKILLS, fontsize=8)
    ax.set_xlabel("the executed motion is (by definition)")
    ax.set_ylabel("forced skill")
    ax.set_title(title or "forced skill against executed motion (% of branches)", fontsize=10)
    fig.colorbar(image, ax=ax, shrink=0.8)
    return _finish(fig, path)
