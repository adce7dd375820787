"""The SDP policy (or any of its baseline variants) as a policy-shaped Drake LeafSystem.

Ports are those of :class:`~sdp_drake.systems.policy_system.ChunkedPolicySystem`; the chunk,
the chosen skill and the router's 8 scores live in discrete state and change only when the
controller is ready for the next chunk, with exactly one inference per chunk.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from pydrake.systems.framework import Context

from sdp_drake.models import MODELS_DIR
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.diffusion import check_sigma_range
from sdp_drake.policy.model import SdpModel
from sdp_drake.systems.policy_system import ChunkedPolicySystem

PROPRIO_LAYOUT = ("joint_states", "gripper_states")   # what the station's `proprioception` port is

# The trained default policy, committed so that `sdp-drake sim` works out of the box, and the
# `dp` baseline trained on the same data for the same steps (to swap in, e.g. in notebook 02).
SHIPPED_CHECKPOINT: Path = MODELS_DIR / "checkpoints" / "sdp_default.safetensors"
SHIPPED_BASELINE: Path = MODELS_DIR / "checkpoints" / "dp_default.safetensors"


class PolicyLayoutError(ValueError):
    """The checkpoint does not fit the station's ports; the message says what differs."""


class SdpPolicy(ChunkedPolicySystem):
    """Wrap a checkpoint of :mod:`sdp_drake.policy` (``sdp``, ``lcdp``, ``dp``, ...).

    ``image_size`` is the (width, height) of the station's cameras; images of another size at
    run time are an error (the checkpoint was trained on the station's cameras). ``seed`` makes
    the diffusion sampler reproducible (one torch generator per system). ``threads`` is torch's
    thread count during inference: 1 by default, since the simulation already keeps one core
    busy and two threads on two shared cores measured 3x slower (benchmarks/policy_latency.py).
    ``denoise_steps`` and ``sigma_range`` ((sigma_min, sigma_max)) replace the checkpoint's
    sampler settings (None: keep them).
    """

    def __init__(self, checkpoint: str | Path | SdpModel, chunk_size: int, period: float,
                 image_size: tuple[int, int] = (128, 128), seed: int = 0, threads: int | None = 1,
                 denoise_steps: int | None = None, sigma_range: tuple[float, float] | None = None):
        if denoise_steps is not None and denoise_steps < 1:
            raise ValueError(f"denoise_steps must be >= 1, got {denoise_steps}")
        if sigma_range is not None:
            check_sigma_range(*sigma_range)
        model = checkpoint if isinstance(checkpoint, SdpModel) else load_policy(checkpoint)
        self.model = model
        self.checkpoint = None if isinstance(checkpoint, SdpModel) else Path(checkpoint)
        _check_layout(model, chunk_size, self.checkpoint)
        super().__init__(chunk_size, period, image_size)
        self._image_size = tuple(image_size)
        self._seed = int(seed)
        self._generator = torch.Generator().manual_seed(self._seed)
        self._threads = threads
        self.denoise_steps = denoise_steps  # None: the checkpoint's num_denoise_steps
        self.sigma_range = None if sigma_range is None else tuple(sigma_range)
        self.inference_times: list[float] = []

    @property
    def variant(self) -> str:
        return self.model.variant

    def on_initialize(self, context: Context) -> None:
        self._generator = torch.Generator().manual_seed(self._seed)
        self.inference_times = []

    def reseed(self, seed: int) -> None:
        self._seed = int(seed)

    def sampler_state(self) -> torch.Tensor:
        return self._generator.get_state()

    def restore_sampler_state(self, state: object) -> None:
        self._generator.set_state(state)

    def compute_chunk(self, context: Context):
        static = self.read_image(self.static_rgb_port, context)
        wrist = self.read_image(self.wrist_rgb_port, context)
        for name, img in (("static_rgb", static), ("wrist_rgb", wrist)):
            if (img.shape[1], img.shape[0]) != self._image_size:
                raise PolicyLayoutError(f"{name} is {img.shape[1]}x{img.shape[0]}, this SdpPolicy was built "
                                        f"for {self._image_size[0]}x{self._image_size[1]} cameras")
        proprio = self.proprio_port.Eval(context)
        override = self.read_skill_override(context)
        if self._threads is not None:
            torch.set_num_threads(self._threads)
        start = time.perf_counter()
        with torch.inference_mode():
            actions, skill, scores = self.model.predict_chunk(
                static, wrist, proprio, self.read_instruction(context),
                skill_override=override if override >= 0 and self.model.router is not None else None,
                generator=self._generator, steps=self.denoise_steps, sigma_range=self.sigma_range)
        self.inference_times.append(time.perf_counter() - start)
        skills = np.full(self.chunk_size, float(skill))
        return np.asarray(actions, float), skills, np.asarray(scores, float)


def _check_layout(model: SdpModel, chunk_size: int, origin: Path | None) -> None:
    where = f"checkpoint {origin}" if origin else "the policy"
    problems = []
    # (the cameras need no check: every config's are the station's two, ModelConfig.cameras)
    if tuple(model.proprio_keys) != PROPRIO_LAYOUT or model.proprio_dim != 8:
        problems.append(f"proprioception {tuple(model.proprio_keys)} of {model.proprio_dim} dims "
                        f"(the station gives {PROPRIO_LAYOUT}, 8 dims)")
    if model.chunk_size != chunk_size:
        problems.append(f"action chunks of {model.chunk_size} (the station's controller takes {chunk_size})")
    if model.action_dim != 7:
        problems.append(f"{model.action_dim}-D actions (the station takes 7-D)")
    if problems:
        raise PolicyLayoutError(f"{where} does not fit the station: " + "; ".join(problems))


def sdp_policy_factory(checkpoint: str | Path | SdpModel, seed: int = 0, threads: int | None = 1,
                       denoise_steps: int | None = None, sigma_range: tuple[float, float] | None = None):
    """A ``policy_factory`` for :func:`sdp_drake.systems.rollout.build_closed_loop`."""
    def factory(station):
        sc = station.scenario
        static = sc.cameras[[c.name for c in sc.cameras].index("static")]
        return SdpPolicy(checkpoint, sc.chunk_size, sc.policy_period, (static.width, static.height), seed, threads,
                         denoise_steps, sigma_range)
    return factory


def add_sampler_arguments(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """--denoise-steps and --sigma-range, the diffusion sampler's settings (eval and sim)."""
    p.add_argument("--denoise-steps", type=int, default=None, metavar="N",
                   help="sampling steps per chunk (default: the checkpoint's)")
    p.add_argument("--sigma-range", type=float, nargs=2, default=None, metavar=("MIN", "MAX"),
                   help="the sampler's noise levels (default: the checkpoint's)")
