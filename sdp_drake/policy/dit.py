"""DiT denoiser over the action chunk.

* Shared AdaLN controller: noise level (+ proprioception, + obs summary for ``dp``) -> small
  MLP -> SiLU -> one zero-initialised Linear(C, 6C) giving shift/scale/gate for attention
  and FFN, shared by all blocks (plus a learned per-block offset, as PixArt's adaLN-single).
* Cross-attention to the VLM tokens, which are projected once by Linear + RMSNorm.
* Skill-dependent FFN: FFN(x) = W2_z SwiGLU(W1_z x) + FFN_ori(x), W1_z (C x 2r: value and
  gate), W2_z (r x C) generated from the skill embedding z by a hypernetwork MLP.

Everything that does not depend on the noisy action (cross-attention keys/values, the
generated FFN weights, FiLM parameters, the static part of the AdaLN condition) is built
once by :meth:`DiT.prepare` and reused for every denoising step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from torch import nn
from torch.nn import functional as F

if TYPE_CHECKING:
    from .config import ModelConfig


def modulate(x: torch.Tensor, shift: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    return x * (1 + scale.unsqueeze(1)) + shift.unsqueeze(1)


class NoiseEmbedding(nn.Module):
    """Sinusoidal features of c_noise -> MLP -> C."""

    def __init__(self, width: int, features: int = 128) -> None:
        super().__init__()
        half = features // 2
        self.register_buffer("freqs", torch.exp(-math.log(1000.0) * torch.arange(half) / half), persistent=False)
        self.mlp = nn.Sequential(nn.Linear(features, width), nn.SiLU(), nn.Linear(width, width))

    def forward(self, c_noise: torch.Tensor) -> torch.Tensor:
        arg = c_noise.float().reshape(-1, 1) * 100.0 * self.freqs  # c_noise = ln(sigma)/4 is O(1)
        return self.mlp(torch.cat([arg.sin(), arg.cos()], -1))


class Attention(nn.Module):
    """Multi-head attention; keys/values can be computed once and reused (cross-attention)."""

    def __init__(self, width: int, heads: int, cross: bool, dropout: float) -> None:
        super().__init__()
        self.heads = heads
        self.cross = cross
        self.dropout = dropout
        if cross:
            self.q = nn.Linear(width, width)
            self.kv = nn.Linear(width, 2 * width)
        else:
            self.qkv = nn.Linear(width, 3 * width)
        self.out = nn.Linear(width, width)

    def _split(self, t: torch.Tensor) -> torch.Tensor:
        b, n, c = t.shape
        return t.view(b, n, self.heads, c // self.heads).transpose(1, 2)

    def keys_values(self, ctx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        k, v = self.kv(ctx).chunk(2, -1)
        return self._split(k), self._split(v)

    def forward(
        self,
        x: torch.Tensor,
        kv: tuple[torch.Tensor, torch.Tensor] | None = None,
        mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        if self.cross:
            assert kv is not None
            q, (k, v) = self._split(self.q(x)), kv
        else:
            q, k, v = (self._split(t) for t in self.qkv(x).chunk(3, -1))
        p = self.dropout if self.training else 0.0
        o = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=p)
        b, h, n, d = o.shape
        return self.out(o.transpose(1, 2).reshape(b, n, h * d))


class SkillHyperNetwork(nn.Module):
    """z (B, C) -> per block W1_z (B, C, 2r) and W2_z (B, r, C)."""

    def __init__(self, width: int, rank: int, hidden: int, blocks: int) -> None:
        super().__init__()
        self.width, self.rank, self.blocks = width, rank, blocks
        self.trunk = nn.Sequential(nn.LayerNorm(width), nn.Linear(width, hidden), nn.SiLU())
        self.head1 = nn.Linear(hidden, blocks * width * 2 * rank)
        self.head2 = nn.Linear(hidden, blocks * rank * width)
        for head in (self.head1, self.head2):
            nn.init.normal_(head.weight, std=hidden**-0.5)
            nn.init.zeros_(head.bias)

    def forward(self, z: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        b, c, r = z.shape[0], self.width, self.rank
        h = self.trunk(z)
        w1 = self.head1(h).view(b, self.blocks, c, 2 * r) * c**-0.5
        w2 = self.head2(h).view(b, self.blocks, r, c) * r**-0.5
        return [(w1[:, i], w2[:, i]) for i in range(self.blocks)]


def skill_ffn(x: torch.Tensor, w1: torch.Tensor, w2: torch.Tensor) -> torch.Tensor:
    """W2 SwiGLU(W1 x) with per-sample weights: x (B, N, C), w1 (B, C, 2r), w2 (B, r, C)."""
    value, gate = torch.bmm(x, w1).chunk(2, -1)
    return torch.bmm(F.silu(gate) * value, w2)


@dataclass
class Prepared:
    """Per-chunk quantities reused across denoising steps."""

    cond_static: torch.Tensor  # (B, C) condition part that does not depend on sigma
    ctx_kv: list[tuple[torch.Tensor, torch.Tensor]] | None
    ctx_mask: torch.Tensor | None  # (B, 1, 1, N) bool
    skill_weights: list[tuple[torch.Tensor, torch.Tensor]] | None
    film: list[tuple[torch.Tensor, torch.Tensor]] | None
    skill_token: torch.Tensor | None  # (B, 1, C) for ``concat``


class DiTBlock(nn.Module):
    def __init__(self, width: int, heads: int, mlp_ratio: float, cross: bool, film: bool, dropout: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(width, elementwise_affine=False, eps=1e-6)
        self.attn = Attention(width, heads, cross=False, dropout=dropout)
        self.cross = None
        if cross:
            self.norm_x = nn.LayerNorm(width, eps=1e-6)
            self.cross = Attention(width, heads, cross=True, dropout=dropout)
        self.norm2 = nn.LayerNorm(width, elementwise_affine=False, eps=1e-6)
        hidden = int(width * mlp_ratio)
        self.ffn = nn.Sequential(nn.Linear(width, hidden), nn.GELU(approximate="tanh"), nn.Linear(hidden, width))
        self.film = nn.Linear(width, 2 * width) if film else None
        if self.film is not None:
            nn.init.zeros_(self.film.weight)
            nn.init.zeros_(self.film.bias)

    def forward(
        self,
        x: torch.Tensor,
        mod: torch.Tensor,
        kv: tuple[torch.Tensor, torch.Tensor] | None,
        mask: torch.Tensor | None,
        skill_w: tuple[torch.Tensor, torch.Tensor] | None,
        film: tuple[torch.Tensor, torch.Tensor] | None,
    ) -> torch.Tensor:
        sh1, sc1, g1, sh2, sc2, g2 = mod.unbind(1)
        x = x + g1.unsqueeze(1) * self.attn(modulate(self.norm1(x), sh1, sc1))
        if self.cross is not None:
            x = x + self.cross(self.norm_x(x), kv, mask)
        h = modulate(self.norm2(x), sh2, sc2)
        if film is not None:
            h = h * (1 + film[0].unsqueeze(1)) + film[1].unsqueeze(1)
        y = self.ffn(h)
        if skill_w is not None:
            y = y + skill_ffn(h, *skill_w)
        return x + g2.unsqueeze(1) * y


class DiT(nn.Module):
    """The denoiser: DiT blocks over the action chunk, sized by ``model`` (its width, heads,
    dit_blocks, mlp_ratio, skill_rank, hyper_hidden, dropout, action_dim and chunk_size), with
    cross-attention to the context (``cross_attention``) and the skill conditioning
    ``skill_cond`` (None: no skill)."""

    def __init__(self, model: ModelConfig, *, cross_attention: bool, skill_cond: str | None) -> None:
        super().__init__()
        width, blocks = model.width, model.dit_blocks
        self.skill_cond = skill_cond
        self.in_proj = nn.Linear(model.action_dim, width)
        self.pos = nn.Parameter(torch.zeros(model.chunk_size, width))
        nn.init.normal_(self.pos, std=0.02)
        self.noise_embed = NoiseEmbedding(width)
        self.ctx_proj = nn.Sequential(nn.Linear(width, width), nn.RMSNorm(width)) if cross_attention else None
        self.blocks = nn.ModuleList(
            DiTBlock(width, model.heads, model.mlp_ratio, cross_attention, skill_cond == "film", model.dropout)
            for _ in range(blocks)
        )
        # shared AdaLN controller + per-block offsets
        self.adaln = nn.Linear(width, 6 * width)
        self.block_offsets = nn.Parameter(torch.zeros(blocks, 6, width))
        self.final_adaln = nn.Linear(width, 2 * width)
        for lin in (self.adaln, self.final_adaln):
            nn.init.zeros_(lin.weight)
            nn.init.zeros_(lin.bias)
        self.final_norm = nn.LayerNorm(width, elementwise_affine=False, eps=1e-6)
        self.out = nn.Linear(width, model.action_dim)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)
        self.hyper = SkillHyperNetwork(width, model.skill_rank, model.hyper_hidden, blocks) if skill_cond == "ffn" else None
        self.skill_add = nn.Linear(width, width) if skill_cond == "add" else None
        self.skill_token = nn.Linear(width, width) if skill_cond == "concat" else None

    def prepare(
        self,
        cond_static: torch.Tensor,
        context: torch.Tensor | None,
        context_mask: torch.Tensor | None,
        z: torch.Tensor | None,
    ) -> Prepared:
        """Everything the denoising steps share: computed once per chunk."""
        ctx_kv = mask = None
        if self.ctx_proj is not None:
            assert context is not None and context_mask is not None
            ctx = self.ctx_proj(context)
            ctx_kv = [blk.cross.keys_values(ctx) for blk in self.blocks]
            mask = context_mask[:, None, None, :]
        skill_w = film = token = None
        if self.skill_cond is not None:
            assert z is not None
            if self.hyper is not None:
                skill_w = self.hyper(z)
            elif self.skill_add is not None:
                cond_static = cond_static + self.skill_add(z)
            elif self.skill_token is not None:
                token = self.skill_token(z).unsqueeze(1)
            else:
                film = [tuple(blk.film(z).chunk(2, -1)) for blk in self.blocks]  # type: ignore[misc]
        return Prepared(cond_static, ctx_kv, mask, skill_w, film, token)

    def forward(self, x: torch.Tensor, c_noise: torch.Tensor, prep: Prepared) -> torch.Tensor:
        """x: (B, k, action_dim) preconditioned noisy actions; c_noise: (B,) or scalar."""
        b, k, _ = x.shape
        cond = self.noise_embed(c_noise).expand(b, -1) + prep.cond_static
        cond = F.silu(cond)
        mod = self.adaln(cond).view(b, 6, -1)
        h = self.in_proj(x) + self.pos[:k]
        if prep.skill_token is not None:
            h = torch.cat([h, prep.skill_token], 1)
        for i, blk in enumerate(self.blocks):
            h = blk(
                h,
                mod + self.block_offsets[i],
                prep.ctx_kv[i] if prep.ctx_kv is not None else None,
                prep.ctx_mask,
                prep.skill_weights[i] if prep.skill_weights is not None else None,
                prep.film[i] if prep.film is not None else None,
            )
        h = h[:, :k]
        shift, scale = self.final_adaln(cond).chunk(2, -1)
        return self.out(modulate(self.final_norm(h), shift, scale))
