"""Compositional prompt ensemble (CPE): the 8 primitive-skill prompts p (8 x C).

Each skill is written into every template, encoded by the frozen text encoder, and the
unit-norm embeddings are averaged over templates and renormalised (CLIP's prompt
ensemble). The result is fixed (a buffer, stored in checkpoints so inference needs no
re-encoding); only the MLP f that maps it to p is trained.
"""

from __future__ import annotations

import torch
from torch import nn

from sdp_drake.skills import SKILLS

from .config import ORTH_FORMS
from .text import FrozenTextEncoder


def encode_prompt_ensemble(
    encoder: FrozenTextEncoder, templates: tuple[str, ...], skills: tuple[str, ...] = SKILLS
) -> torch.Tensor:
    """(num_skills, dim) ensemble embedding of ``templates`` x ``skills``."""
    if not templates:
        raise ValueError("at least one prompt template is needed")
    texts = [t.format(skill=s) for s in skills for t in templates]
    emb = encoder.sentence_embeddings(texts).view(len(skills), len(templates), -1)
    return nn.functional.normalize(emb.mean(1), dim=-1)


class SkillPrompts(nn.Module):
    """p = f(CPE): a trainable MLP over the frozen ensemble embeddings."""

    def __init__(self, text_dim: int, width: int, num_skills: int = len(SKILLS)) -> None:
        super().__init__()
        self.register_buffer("text_features", torch.zeros(num_skills, text_dim))
        self.mlp = nn.Sequential(nn.Linear(text_dim, width), nn.GELU(), nn.Linear(width, width))

    def set_text_features(self, features: torch.Tensor) -> None:
        self.text_features.copy_(features)

    def forward(self) -> torch.Tensor:
        return self.mlp(self.text_features)


def orthogonality_loss(p: torch.Tensor, form: str = "cos") -> torch.Tensor:
    """L_orth = (1/n^2) sum_{i != j} cos(p_i, p_j) (``form="cos"``: the paper's formula, its 1/64
    for 8 skills), or the same mean of squared cosines (``form="cos2"``).

    The paper's sum runs over all i, j; the diagonal adds the constant n/n^2 (= 1/8) with no
    gradient, so it is left out. The paper's form is not minimised by orthogonal prompts:
    sum_{i != j} cos = |sum_i u_i|^2 - n, so any unit vectors summing to zero reach its minimum
    -1/n, two antipodal groups included, which is where our training took the prompts. The
    squared form is 0 exactly when the prompts are orthogonal.
    """
    if form not in ORTH_FORMS:
        raise ValueError(f"orthogonality form must be one of {ORTH_FORMS}, not {form!r}")
    u = nn.functional.normalize(p, dim=-1)
    cos = u @ u.T
    if form == "cos2":
        cos = cos.square()
    return (cos.sum() - cos.diagonal().sum()) / p.shape[0] ** 2
