"""A policy whose skill FFN acts ``gain`` times as strongly: how much steering the conditioning's
strength alone gives, with no training (``sdp-drake diagnose skill-gain``).

The hypernetwork makes each block's W2_z linearly from its second head (sdp_drake.policy.dit), and
the skill FFN's output is linear in W2_z, so scaling that head's weight and bias by ``gain``
scales every block's skill FFN output by exactly ``gain``; the rest of the model is unchanged.
Gain 0 switches the skill FFN off: the skill then no longer reaches the chunk.
"""

from __future__ import annotations

import math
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


def write_scaled_checkpoint(checkpoint: str | Path, gain: float, out: str | Path) -> Path:
    """``checkpoint`` (a file or a shipped name) with its skill FFN scaled by ``gain``, written to
    ``out``, which must not exist."""
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} already exists; refusing to write over it")
    model = scale_skill_ffn(load_policy(checkpoint), gain)
    return save_policy(model, out, step=int(read_metadata(checkpoint).get("step", 0)))
