"""Primitive-skill router: R(z_vl) = top-1(softmax(MLP(mean(z_vl)))), z = sum_i R_i p_i."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn


@dataclass
class RouterOutput:
    z: torch.Tensor  # (B, C) selected skill embedding, scaled by its router weight
    index: torch.Tensor  # (B,) int64 chosen skill (forced where a skill was forced)
    scores: torch.Tensor  # (B, S) softmax scores of the router
    logits: torch.Tensor  # (B, S)


class SkillRouter(nn.Module):
    def __init__(self, width: int, num_skills: int) -> None:
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(width, width), nn.GELU(), nn.Linear(width, num_skills))

    def forward(
        self,
        pooled: torch.Tensor,
        prompts: torch.Tensor,
        forced: torch.Tensor | None = None,
    ) -> RouterOutput:
        """``pooled``: (B, C) masked mean of z_vl (the model computes it once per chunk);
        ``forced``: (B,) int skill per element, -1 where the router decides.

        Only the top-1 weight is kept, so the router MLP receives gradient through it. A
        forced skill takes the router's top-1 weight (its confidence), so z keeps the scale
        the denoiser was trained on; only the direction p_i changes.
        """
        logits = self.mlp(pooled)
        scores = logits.softmax(-1)
        top_w, index = scores.max(-1)
        if forced is not None:
            forced = forced.to(index.device, torch.long)
            if bool((forced >= prompts.shape[0]).any()):
                raise ValueError(f"forced skill index out of range 0..{prompts.shape[0] - 1}")
            index = torch.where(forced >= 0, forced, index)
        z = top_w.unsqueeze(-1) * prompts[index]
        return RouterOutput(z=z, index=index, scores=scores, logits=logits)
