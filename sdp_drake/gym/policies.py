"""Plain callables ``obs -> chunk`` for :class:`~sdp_drake.gym.env.StationEnv` and
``sdp-drake eval --policy``: the scripted expert over an env, and a policy checkpoint."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.systems.rollout import expert_factory
from sdp_drake.systems.sdp_policy import SHIPPED_CHECKPOINT


class ExpertPolicy:
    """The scripted expert as a callable over one :class:`StationEnv`. It plans from the world's
    privileged state, which it reads from the env (the observation holds no object poses), and
    starts a new plan whenever the env has a new episode. ``failed``: it gave up, as in
    evaluation (where that ends the episode)."""

    def __init__(self, env: Any):
        self.env = env.unwrapped
        self.expert = expert_factory(self.env.station)
        self.context = self.expert.CreateDefaultContext()
        self._instance = None

    @property
    def failed(self) -> bool:
        return bool(self.expert.failed)

    def __call__(self, obs: dict[str, Any]) -> np.ndarray:
        env, expert, context = self.env, self.expert, self.context
        expert.plant_state_port.FixValue(context, env.station_output("plant_state"))
        expert.status_port.FixValue(context, env.station_output("controller_status"))
        if env.instance is not self._instance:  # a new episode: plan it from the start
            expert.set_task(env.instance)
            expert.on_initialize(context)
            self._instance = env.instance
        chunk, _skills, _scores = expert.compute_chunk(context)
        return chunk


class CheckpointPolicy:
    """A policy checkpoint (``sdp``, ``lcdp``, ``dp``, ...) as a callable, as a policy trained
    elsewhere would be wrapped. ``reset(seed)`` reseeds its sampler (evaluation calls it with
    each episode's seed, so ``eval --policy`` with it scores as ``eval --checkpoint`` does)."""

    def __init__(self, checkpoint: str | Path | None = None, seed: int = 0, threads: int | None = 1,
                 denoise_steps: int | None = None, sigma_range: tuple[float, float] | None = None):
        self.model = load_policy(SHIPPED_CHECKPOINT if checkpoint is None else checkpoint)
        self.threads, self.denoise_steps, self.sigma_range = threads, denoise_steps, sigma_range
        self.reset(seed)

    def reset(self, seed: int = 0) -> None:
        self.generator = torch.Generator().manual_seed(int(seed))

    def __call__(self, obs: dict[str, Any]) -> np.ndarray:
        if self.threads is not None:
            torch.set_num_threads(self.threads)
        with torch.inference_mode():
            actions, _skill, _scores = self.model.predict_chunk(
                obs["static_rgb"], obs["wrist_rgb"], obs["proprioception"], obs["instruction"],
                generator=self.generator, steps=self.denoise_steps, sigma_range=self.sigma_range)
        return np.asarray(actions, dtype=float)
