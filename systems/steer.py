"""Does forcing a skill make the arm do that skill? Written definitions, one per skill.

A branch of ``sdp-drake eval --steer K`` forces one skill for one chunk (1 s) from a moment of
an episode and records the executed motion over that chunk: the TCP's displacement, its turn
about the world's vertical, its tilt (the turn of the approach axis), and the gripper opening
before and after. :data:`SKILL_DEFINITIONS` says, per skill, which motions count as that skill;
:func:`steerability` turns many branches into a rate per skill with a 95% Wilson interval.

The thresholds are the issue's where it gives them (move up: the TCP rises at least 2 cm and
moves less than 1 cm sideways; close: the opening shrinks by at least 1 cm or stops on an
object; yaw: the gripper turns at least 10 degrees about the vertical) and the same sizes for
the others. A gripper skill forced where the gripper already is in that state (closed and
staying closed, open and staying open) counts: the motion is what the skill asks for.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sdp_drake.skills import NUM_SKILLS, SKILLS
from sdp_drake.stats import wilson_interval

MIN_MOVE = 0.02  # m: a move or translation at least this long
MAX_DRIFT = 0.01  # m: while moving less than this along the other axes
MIN_TURN = 10.0  # degrees
MAX_TURN_DRIFT = 5.0  # degrees of the other rotation while turning, or while moving
MIN_GRIP = 0.01  # m of opening change
ON_OBJECT = 0.015  # m: fingers that stop at least this far apart hold something
CLOSED = 0.005  # m: an opening this small is closed
OPEN = 0.06  # m: an opening this wide is open (the expert opens to grasp at 0.07)


@dataclass(frozen=True)
class Motion:
    """What one chunk did: TCP displacement (m, world), turn about the vertical and tilt of the
    approach axis (degrees), gripper opening before and after (m)."""

    dp: tuple[float, float, float]
    yaw_deg: float
    tilt_deg: float
    opening_before: float
    opening_after: float

    @property
    def rise(self) -> float:
        return self.dp[2]

    @property
    def sideways(self) -> float:
        return math.hypot(self.dp[0], self.dp[1])

    @property
    def still(self) -> bool:
        return max(self.sideways, abs(self.rise)) < MAX_DRIFT

    @classmethod
    def from_record(cls, r: Mapping[str, Any]) -> "Motion":
        return cls(tuple(r["executed_dp"]), float(r["yaw_deg"]), float(r["tilt_deg"]), float(r["opening_before_m"]),
                   float(r["opening_after_m"]))


def _closed(m: Motion) -> bool:
    shrink = m.opening_before - m.opening_after
    return (shrink >= MIN_GRIP or (shrink >= 0.002 and m.opening_after >= ON_OBJECT)
            or (m.opening_before <= CLOSED and m.opening_after <= CLOSED))


def _opened(m: Motion) -> bool:
    grow = m.opening_after - m.opening_before
    return grow >= MIN_GRIP or (m.opening_before >= OPEN and m.opening_after >= m.opening_before - 0.002)


def _turned_about_vertical(m: Motion) -> bool:
    return abs(m.yaw_deg) >= MIN_TURN and m.tilt_deg < MAX_TURN_DRIFT


# skill -> (the definition in words, the test)
SKILL_DEFINITIONS: dict[str, tuple[str, Callable[[Motion], bool]]] = {
    "roll": ("the approach axis tilts at least 10 degrees", lambda m: m.tilt_deg >= MIN_TURN),
    "yaw": ("the gripper turns at least 10 degrees about the vertical, tilting less than 5", _turned_about_vertical),
    "open the gripper": ("the opening grows by at least 1 cm (or stays open)", _opened),
    "move up": ("the TCP rises at least 2 cm, moving less than 1 cm sideways",
                lambda m: m.rise >= MIN_MOVE and m.sideways < MAX_DRIFT),
    "translate": ("the TCP moves at least 2 cm sideways, less than 1 cm up or down",
                  lambda m: m.sideways >= MIN_MOVE and abs(m.rise) < MAX_DRIFT),
    "close the gripper": ("the opening shrinks by at least 1 cm, or stops on an object (or stays closed)", _closed),
    "move down": ("the TCP descends at least 2 cm, moving less than 1 cm sideways",
                  lambda m: m.rise <= -MIN_MOVE and m.sideways < MAX_DRIFT),
    "rotate": ("the gripper turns at least 10 degrees about the vertical, tilting less than 5", _turned_about_vertical),
}
assert tuple(SKILL_DEFINITIONS) == SKILLS


def steered(skill: str, motion: Motion) -> bool:
    """Whether ``motion`` is ``skill`` by its written definition."""
    return SKILL_DEFINITIONS[skill][1](motion)


def steerability(branches: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """Per forced skill and overall: branches, steered count, rate and its 95% interval."""
    counts = {s: [0, 0] for s in SKILLS}
    for b in branches:
        c = counts[b["forced_name"]]
        c[0] += bool(b["steered"])
        c[1] += 1
    rows = {s: _rate(k, n) for s, (k, n) in counts.items()}
    total = [sum(c[0] for c in counts.values()), sum(c[1] for c in counts.values())]
    return {"per_skill": rows, "overall": _rate(*total)}


def _rate(k: int, n: int) -> dict[str, Any]:
    lo, hi = wilson_interval(k, n)
    return {"steered": k, "branches": n, "rate": k / n if n else float("nan"), "ci95": [lo, hi]}


def turn_angles(r_before: np.ndarray, r_after: np.ndarray) -> tuple[float, float]:
    """(yaw about world z, tilt of the approach axis), degrees, between two TCP rotation
    matrices whose third column is the approach axis."""
    tilt = math.degrees(math.acos(float(np.clip(r_before[:, 2] @ r_after[:, 2], -1.0, 1.0))))
    # the heading of the TCP's x axis in the world's horizontal plane
    def heading(r: np.ndarray) -> float:
        return math.atan2(r[1, 0], r[0, 0])
    yaw = math.degrees((heading(r_after) - heading(r_before) + math.pi) % (2 * math.pi) - math.pi)
    return yaw, tilt


# ------------------------------------------------------------------ forcing a skill in closed loop

def forced_skill_experiment(loop, instance, t_force: float, skills: Sequence[int] = range(NUM_SKILLS),
                            seed: int = 0) -> list[dict]:
    """From the state the policy reaches at ``t_force``, force each skill through the
    ``skill_override`` input and measure the motion of the first chunk computed under it.

    Every branch restarts from the same saved context (and sampler seed). Per skill: the skill
    the policy reports, the commanded TCP displacement over the chunk, the executed TCP
    displacement, rotation, turn about the vertical, tilt and gripper opening over the chunk's
    duration, and whether that motion is the skill by :data:`SKILL_DEFINITIONS`."""
    from sdp_drake.systems.rollout import run_episode

    check_forceable(loop)
    loop.policy.reseed(seed)
    run_episode(loop, instance, record=False, time_limit=t_force, stop_on_success=False)
    return _fork_skills(loop, skills)


def steer_experiment(loop, instance, times: Sequence[float], skills: Sequence[int] = range(NUM_SKILLS),
                     seed: int = 0) -> list[dict]:
    """One free rollout of ``instance``, forking every skill at each of ``times`` (ascending):
    the branches of :func:`forced_skill_experiment` at every moment, each row with its ``t``
    and the skill the router itself chose at the last chunk before it (``router_skill``)."""
    from pydrake.systems.analysis import InitializeParams

    from sdp_drake.systems.rollout import run_episode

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
        free = context.Clone()
        rows += [{**r, "t": round(t, 3), "router_skill": own} for r in _fork_skills(loop, skills)]
        context.SetTimeStateAndParametersFrom(free)  # the free rollout goes on, the router in charge
        override.get_mutable_source_value(override.GetMyMutableContextFromRoot(context)).SetFromVector([-1.0])
        sim.Initialize(InitializeParams(suppress_initialization_events=True))
    return rows


def check_forceable(loop) -> None:
    """ValueError unless the loop's policy has a router whose skill can be forced."""
    from sdp_drake.systems.sdp_policy import SdpPolicy

    if not isinstance(loop.policy, SdpPolicy):
        raise ValueError("forced skills need a learned policy (the scripted expert ignores skill_override)")
    if loop.policy.model.router is None:
        raise ValueError(f"variant {loop.policy.variant!r} has no router: no skill to force")


def _fork_skills(loop, skills: Sequence[int]) -> list[dict]:
    """From the loop's current context, one branch per skill forced for one chunk; the context
    is left at the last branch's end (callers restore what they need)."""
    from pydrake.systems.analysis import InitializeParams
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


def executed_motion(ee0: np.ndarray, opening0: float, ee1: np.ndarray, opening1: float) -> dict[str, Any]:
    """What the arm did between two samples of the station's ``ee_pose`` (TCP position and
    rotation vector relative to pointing down) and gripper opening: the fields of
    :meth:`Motion.from_record`, and the distance, direction and rotation beside them."""
    from scipy.spatial.transform import Rotation

    from sdp_drake.actions import R_DOWN

    r0, r1 = (Rotation.from_rotvec(ee[3:6]) * Rotation.from_matrix(R_DOWN) for ee in (ee0, ee1))
    dp = np.asarray(ee1[:3], float) - np.asarray(ee0[:3], float)
    yaw, tilt = turn_angles(r0.as_matrix(), r1.as_matrix())
    norm = float(np.linalg.norm(dp))
    return {"executed_dp": dp.round(5).tolist(),
            "direction": (dp / norm).round(4).tolist() if norm > 1e-6 else [0.0, 0.0, 0.0],
            "distance_m": round(norm, 5), "rotation_deg": round(float(np.degrees((r1 * r0.inv()).magnitude())), 3),
            "yaw_deg": round(yaw, 3), "tilt_deg": round(tilt, 3), "opening_before_m": round(float(opening0), 5),
            "opening_after_m": round(float(opening1), 5), "gripper_change_m": round(float(opening1 - opening0), 5)}


def run_forced_job(spec, task: str, seed: int, t_force: float) -> dict:
    """Episode 0 of ``seed``: every skill forced at ``t_force`` (``sdp-drake eval --force-skill-at``)."""
    from sdp_drake.systems.collect import episode_seed
    from sdp_drake.systems.evaluate import closed_loop, make_instance, scene_of
    from sdp_drake.systems.tasks import load_task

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
    from sdp_drake.systems.tasks import task_rng

    return task_rng(instance_seed, task, 0x57EE)


def run_steer_job(spec, task: str, seed: int, index: int, k: int) -> dict:
    """Episode ``index`` of evaluation ``seed``: its free rollout's duration, then every skill
    forced at ``k`` moments drawn over it (``sdp-drake eval --steer K``)."""
    from sdp_drake.systems.evaluate import closed_loop, episode_instance
    from sdp_drake.systems.rollout import run_episode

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
    from sdp_drake.analysis import markdown_table
    from sdp_drake.stats import rate_with_interval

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
    from sdp_drake.analysis import _finish, _pyplot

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
