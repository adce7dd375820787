"""A policy's closed loop in a worker process: what to build (:class:`PolicySpec`, which pickles),
built once per process and reused across episodes, and an evaluation episode's instance with the
policy's sampler reseeded for it (what makes an episode reproducible whatever the workers)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat

from sdp_drake.checkpoint_names import resolve_checkpoint as resolve_name
from sdp_drake.systems.policy_system import callable_policy_factory, resolve_policy
from sdp_drake.systems.rollout import build_closed_loop, expert_factory, prepare_policy, run_episode
from sdp_drake.systems.scenario import scenario_with
from sdp_drake.systems.scene import episode_seed, make_instance, run_scenario, scene_of
from sdp_drake.systems.sdp_policy import SHIPPED_CHECKPOINT, sdp_policy_factory
from sdp_drake.systems.tasks import load_task

EXPERT = "expert"


@dataclass(frozen=True)
class PolicySpec:
    """What every worker needs to build its closed loops (pickles)."""

    checkpoint: str                 # "expert", a policy checkpoint path, or the reference of `policy`
    scenario: str | None = None     # scenario YAML; None: the default scene
    time_limit: float | None = None  # overrides every task's limit
    threads: int = 1                # torch threads per worker
    execute_steps: int | None = None  # actions executed per chunk; None: the scenario's
    denoise_steps: int | None = None  # diffusion sampling steps per chunk; None: the checkpoint's
    sigma_range: tuple[float, float] | None = None  # the sampler's (sigma_min, sigma_max); None: the checkpoint's
    policy: str | None = None       # "MODULE:FUNCTION" of a callable policy (then checkpoint is the same text)
    phrasings: str | None = None    # a phrasing bank for the instructions (generalization "phrasing")
    skill_plan: str | None = None   # "skill:seconds, ..." executed instead of the router's choices

    @property
    def is_expert(self) -> bool:
        return self.checkpoint == EXPERT


_LOOPS: dict[tuple, Any] = {}


def closed_loop(spec: PolicySpec, *, expert: bool | None = None, cameras: bool = True, html: bool = False):
    """The process's closed loop for ``spec`` (built once, reused across episodes).

    ``expert`` forces the scripted expert (ground-truth runs); cameras are always rendered for
    a learned policy, and for the expert only when asked (videos)."""
    use_expert = spec.is_expert if expert is None else expert
    cameras = cameras or not use_expert
    key = (use_expert, spec.checkpoint, spec.policy, spec.scenario, spec.execute_steps, spec.denoise_steps,
           spec.sigma_range, cameras, html)
    if key not in _LOOPS:
        scenario = run_scenario(spec.scenario, spec.execute_steps)
        if not cameras:
            scenario = scenario_with(scenario, render_cameras=False)
        factory = (expert_factory if use_expert
                   else callable_policy_factory(resolve_policy(spec.policy)) if spec.policy
                   else sdp_policy_factory(spec.checkpoint, 0, spec.threads, spec.denoise_steps, spec.sigma_range))
        _LOOPS[key] = build_closed_loop(scenario, factory, meshcat=Meshcat() if html else None)
    return _LOOPS[key]


def expert_labels(spec: PolicySpec, instance, n: int) -> np.ndarray:
    """Ground truth for a learned policy's episode: the expert's skill per tick on the same
    instance, aligned by time; -1 after the expert's episode ended."""
    loop = closed_loop(spec, expert=True, cameras=False)
    result = run_episode(loop, instance, time_limit=spec.time_limit)
    gt = np.full(n, -1, dtype=np.int64)
    s = result.skills[:n]
    gt[: len(s)] = s
    return gt


def episode_instance(loop, task: str, seed: int, index: int, phrasings: str | None = None):
    """Episode ``index`` of evaluation ``seed``: its task instance in the loop's scene (its
    instruction from the bank ``phrasings`` if given), with the policy's sampler reseeded for it
    (what makes an evaluation episode reproducible)."""
    inst_seed = episode_seed(seed, index)
    instance = make_instance(load_task(task), inst_seed, scene_of(loop.station.scenario, phrasings))
    prepare_policy(loop, inst_seed)
    return instance


def resolve_checkpoint(value: str | None) -> Path | str:
    """The checkpoint a `--checkpoint` value names: "expert", a file, a shipped name
    (sdp_default, ...), or (None) the shipped default."""
    if value == "expert":
        return "expert"
    if value is None and not SHIPPED_CHECKPOINT.is_file():
        raise FileNotFoundError(f"checkpoint not found: {SHIPPED_CHECKPOINT} "
                                "(the shipped default is missing: train one with `sdp-drake train`)")
    return SHIPPED_CHECKPOINT if value is None else resolve_name(value)
