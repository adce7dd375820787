"""Policies whose skill acts more strongly, with no training: how much steering the conditioning's
strength alone gives. Two ways, each written as a checkpoint for ``sdp-drake eval --steer``:

- the skill FFN scaled by ``gain`` (``sdp-drake diagnose skill-gain``), which changes every chunk;
- a forced skill guided with weight ``w`` (``sdp-drake diagnose skill-guidance``), the checkpoint's
  ``model.skill_guidance`` (SdpModel.sample), which changes only the chunks where a skill is forced.

The hypernetwork makes each block's W2_z linearly from its second head (sdp_drake.policy.dit), and
the skill FFN's output is linear in W2_z, so scaling that head's weight and bias by ``gain``
scales every block's skill FFN output by exactly ``gain``; the rest of the model is unchanged.
Gain 0 switches the skill FFN off: the skill then no longer reaches the chunk.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import torch

from sdp_drake.policy.checkpoint import load_policy, read_metadata, save_policy
from sdp_drake.policy.model import SdpModel


def scale_skill_ffn(model: SdpModel, gain: float) -> SdpModel:
    """Scale ``model``'s skill FFN output by ``gain`` in place; ValueError where it has none."""
    if not math.isfinite(gain) or gain < 0:
        raise ValueError(f"the gain must be a finite number >= 0, got {gain}")
    hyper = model.dit.hyper
    if hyper is None:
        raise ValueError(f"a {model.variant} policy with skill conditioning {model.cfg.model.skill_cond!r} has no "
                         "skill FFN to scale (only the ffn conditioning of sdp has one)")
    with torch.no_grad():
        hyper.head2.weight.mul_(gain)
        hyper.head2.bias.mul_(gain)
    return model


def guide_forced_skills(model: SdpModel, weight: float) -> SdpModel:
    """Set ``model``'s skill guidance to ``weight`` in place; ValueError where it has no router."""
    if model.router is None:
        raise ValueError(f"a {model.variant} policy has no router: no skill can be forced, so none can be guided")
    model.cfg = dataclasses.replace(model.cfg, model=dataclasses.replace(model.cfg.model, skill_guidance=weight))
    return model  # ModelConfig checks the weight


def write_scaled_checkpoint(checkpoint: str | Path, gain: float, out: str | Path) -> Path:
    """``checkpoint`` (a file or a shipped name) with its skill FFN scaled by ``gain``, written to
    ``out``, which must not exist."""
    return _write(checkpoint, out, lambda model: scale_skill_ffn(model, gain))


def write_guided_checkpoint(checkpoint: str | Path, weight: float, out: str | Path) -> Path:
    """``checkpoint`` with its forced skills guided by ``weight``, written to ``out`` (must not exist)."""
    return _write(checkpoint, out, lambda model: guide_forced_skills(model, weight))


def _write(checkpoint: str | Path, out: str | Path, change: Callable[[SdpModel], SdpModel]) -> Path:
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} already exists; refusing to write over it")
    model = change(load_policy(checkpoint))
    return save_policy(model, out, step=int(read_metadata(checkpoint).get("step", 0)))
