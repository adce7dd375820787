"""SdpModel: VLM + skill router + skill-conditioned DiT denoiser + EDM, with the inference API.

Inference (:meth:`SdpModel.predict_chunk`) runs the VLM, the router, the prompt MLP, the
hypernetwork and the cross-attention keys/values once per chunk, then only the DiT for each
of the N_d denoising steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, Sequence

import numpy as np
import torch
from torch import nn

from sdp_drake.skills import SKILLS

from .config import TARGET_SLOTS, PolicyConfig
from .data import Normalizer, resize_image
from .diffusion import edm_loss, edm_scalings, exponential_sigmas, sample_ddim
from .dit import DiT, Prepared
from .prompts import SkillPrompts, encode_prompt_ensemble, orthogonality_loss
from .router import RouterOutput, SkillRouter
from .text import FrozenTextEncoder, load_text_encoder
from .vlm import VisionLanguageModel, masked_mean


@dataclass
class Condition:
    prepared: Prepared
    router: RouterOutput | None
    prompts: torch.Tensor | None  # p (S, C)
    image_tokens: torch.Tensor  # (B, 2 N_img, C): the VLM output at both cameras' tokens
    state: torch.Tensor | None  # (B, K): the state head's prediction (normalised), if it has one
    target: torch.Tensor | None = None  # (B, d TARGET_SLOTS): the instructed target head's (normalised; d = cfg.model.target_slot_dims)
    pooled: torch.Tensor | None = None  # (B, C): the mean VLM token, what the router reads


class Observed(NamedTuple):
    """What :meth:`SdpModel.observe` computes once per chunk, whatever skill is routed."""

    cond: torch.Tensor  # (B, C): the AdaLN condition before the skill
    z_vl: torch.Tensor  # (B, N, C): the VLM tokens
    vl_mask: torch.Tensor  # (B, N)
    pooled: torch.Tensor  # (B, C): the mean VLM token, what the router reads
    image_tokens: torch.Tensor
    state: torch.Tensor | None
    target: torch.Tensor | None


class StateHead(nn.Module):
    """The auxiliary head: VLM image tokens (B, N, C) -> (B, K) simulator-state targets.

    Each token is projected to a few features and the tokens are flattened in their layout,
    so that where a feature sits in the image, not only what it is, reaches the MLP."""

    def __init__(self, tokens: int, width: int, outputs: int, features: int = 16, hidden: int = 256) -> None:
        super().__init__()
        self.project = nn.Linear(width, features)
        self.mlp = nn.Sequential(nn.Linear(tokens * features, hidden), nn.SiLU(), nn.Linear(hidden, outputs))

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.project(tokens).flatten(1))


def condition_mlp(inputs: int, width: int) -> nn.Sequential:
    """A head's prediction -> a term of the AdaLN condition. The output layer starts at zero,
    so a warm restart that adds it starts from the same predictions."""
    mlp = nn.Sequential(nn.Linear(inputs, width), nn.SiLU(), nn.Linear(width, width))
    nn.init.zeros_(mlp[2].weight)
    nn.init.zeros_(mlp[2].bias)
    return mlp


class SdpModel(nn.Module):
    """The policy. ``variant`` (in ``cfg``) selects the ablation; see :mod:`.config`.

    Plain attributes for the simulation side: ``image_size``, ``cameras`` (static,
    wrist), ``proprio_keys``, ``proprio_dim``, ``chunk_size``, ``action_dim``, ``variant``,
    ``skills``, ``instruction_free`` (True for ``dp``).
    """

    def __init__(
        self,
        cfg: PolicyConfig,
        proprio_dim: int,
        normalizers: dict[str, Normalizer] | None = None,
        text_encoder: FrozenTextEncoder | None = None,
    ) -> None:
        super().__init__()
        self.cfg = cfg
        self.variant = cfg.variant
        self.image_size = cfg.model.image_size
        self.cameras = tuple(cfg.model.cameras)
        self.proprio_keys = tuple(cfg.model.proprio_keys)
        self.proprio_dim = int(proprio_dim)
        self.chunk_size = cfg.model.chunk_size
        self.action_dim = cfg.model.action_dim
        self.skills = SKILLS
        self.instruction_free = not cfg.uses_language
        c = cfg.model.width
        need_text = cfg.uses_language or cfg.uses_skills
        # plain attribute, not a submodule: frozen weights stay out of state_dict / optimiser
        self.text_encoder = (text_encoder or load_text_encoder(cfg.model.text_encoder)) if need_text else None
        text_dim = self.text_encoder.dim if (cfg.uses_language and self.text_encoder) else 0
        self.vlm = VisionLanguageModel(
            width=c,
            heads=cfg.model.heads,
            layers=cfg.model.vlm_layers,
            channels=tuple(cfg.model.conv_channels),
            token_grid=cfg.model.token_grid,
            keypoints=cfg.model.keypoints,
            text_dim=text_dim,
            max_text_tokens=cfg.model.max_instruction_tokens,
            proprio_dim=0 if cfg.proprio_in_adaln else self.proprio_dim,
            dropout=cfg.model.dropout,
        )
        self.obs_cond = nn.Linear(c, c) if not cfg.uses_cross_attention else None
        self.proprio_cond = (
            nn.Sequential(nn.Linear(self.proprio_dim, c), nn.SiLU(), nn.Linear(c, c)) if cfg.proprio_in_adaln else None
        )
        self.prompts: SkillPrompts | None = None
        self.router: SkillRouter | None = None
        if cfg.uses_skills:
            assert self.text_encoder is not None
            self.prompts = SkillPrompts(self.text_encoder.dim, c, len(SKILLS))
            self.prompts.set_text_features(encode_prompt_ensemble(self.text_encoder, tuple(cfg.templates_used)))
            self.router = SkillRouter(c, len(SKILLS))
        self.state_head = (
            StateHead(2 * cfg.model.num_image_tokens, c, len(cfg.model.aux_state_columns)) if cfg.model.aux_state_columns else None
        )
        self.state_cond = condition_mlp(len(cfg.model.aux_state_columns), c) if cfg.model.aux_condition else None
        self.target_head = self.target_cond = None
        if cfg.model.target_blocks:
            self.target_head = StateHead(2 * cfg.model.num_image_tokens, c, cfg.model.target_slot_dims * TARGET_SLOTS)
            self.target_cond = condition_mlp(cfg.model.target_slot_dims * TARGET_SLOTS, c)
        self.dit = DiT(cfg.model, cross_attention=cfg.uses_cross_attention,
                       skill_cond=cfg.model.skill_cond if cfg.uses_skills else None)
        for name in ("action", "proprio"):
            dim = cfg.model.action_dim if name == "action" else self.proprio_dim
            self.register_buffer(f"{name}_offset", torch.zeros(dim))
            self.register_buffer(f"{name}_scale", torch.ones(dim))
        self.normalizers: dict[str, Normalizer] = {}
        if normalizers is not None:
            self.set_normalizers(normalizers)

    # ------------------------------------------------------------------ normalisation
    def set_normalizers(self, normalizers: dict[str, Normalizer]) -> None:
        for name, key in (("action", "actions"), ("proprio", "proprio")):
            n = normalizers[key]
            if len(n.offset) != getattr(self, f"{name}_offset").numel():
                raise ValueError(f"{key} normaliser has {len(n.offset)} dims, the model expects "
                                 f"{getattr(self, f'{name}_offset').numel()}")
            getattr(self, f"{name}_offset").copy_(torch.from_numpy(n.offset))
            getattr(self, f"{name}_scale").copy_(torch.from_numpy(n.scale))
        self.normalizers = dict(normalizers)

    # ------------------------------------------------------------------ building blocks
    def encode(
        self,
        static: torch.Tensor,
        wrist: torch.Tensor,
        proprio: torch.Tensor,
        instructions: Sequence[str] | None,
        skill_override: torch.Tensor | None = None,
    ) -> Condition:
        """Per-chunk work: VLM tokens, skill routing, z, generated FFN weights, AdaLN static part.

        ``proprio`` is normalised; images are (B, 3, H, W) in [0, 255].
        """
        return self.route(self.observe(static, wrist, proprio, instructions), skill_override)

    def observe(self, static: torch.Tensor, wrist: torch.Tensor, proprio: torch.Tensor,
                instructions: Sequence[str] | None) -> Observed:
        """The part of :meth:`encode` that does not depend on the skill: the VLM and the heads."""
        b = static.shape[0]
        text = mask = None
        if self.cfg.uses_language:
            if instructions is None or len(instructions) != b:
                raise ValueError("this variant needs one instruction per batch element")
            assert self.text_encoder is not None
            text, mask = self.text_encoder.instruction_tokens(list(instructions), self.cfg.model.max_instruction_tokens)
            used = int(mask.sum(1).max())  # drop padding columns no element uses (tokenizers pad right)
            text, mask = text[:, :used], mask[:, :used]
            text, mask = text.to(static.device), mask.to(static.device)
        z_vl, vl_mask = self.vlm(static, wrist, text, mask, None if self.cfg.proprio_in_adaln else proprio)
        pooled = masked_mean(z_vl, vl_mask)
        first = 0 if text is None else text.shape[1]  # VLM token order: text, static, wrist, (proprio)
        image_tokens = z_vl[:, first : first + 2 * self.cfg.model.num_image_tokens]
        state = self.state_head(image_tokens) if self.state_head is not None else None
        cond = torch.zeros(b, self.cfg.model.width, device=static.device)
        if self.state_cond is not None:
            assert state is not None
            cond = cond + self.state_cond(state.detach())  # the head stays an estimator of the state
        target = None
        if self.target_head is not None and self.target_cond is not None:
            target = self.target_head(image_tokens)
            cond = cond + self.target_cond(target.detach())
        if self.obs_cond is not None:
            cond = cond + self.obs_cond(pooled)
        if self.proprio_cond is not None:
            cond = cond + self.proprio_cond(proprio)
        return Observed(cond, z_vl, vl_mask, pooled, image_tokens, state, target)

    def route(self, seen: Observed, skill_override: torch.Tensor | None = None) -> Condition:
        """The part of :meth:`encode` that the skill changes: routing, z and the DiT's prepared condition."""
        routed = p = None
        pooled = seen.pooled
        if self.router is not None:
            assert self.prompts is not None
            p = self.prompts()
            routed = self.router(pooled, p, skill_override)
        prepared = self.dit.prepare(
            seen.cond,
            seen.z_vl if self.cfg.uses_cross_attention else None,
            seen.vl_mask if self.cfg.uses_cross_attention else None,
            routed.z if routed is not None else None,
        )
        return Condition(prepared, routed, p, seen.image_tokens, seen.state, seen.target, pooled)

    def network(self, x_in: torch.Tensor, c_noise: torch.Tensor, cond: Condition) -> torch.Tensor:
        return self.dit(x_in, c_noise, cond.prepared)

    def denoise(self, x: torch.Tensor, sigma: torch.Tensor, cond: Condition) -> torch.Tensor:
        """D(x, sigma) = c_skip x + c_out F(c_in x, c_noise)."""
        c_skip, c_out, c_in, c_noise = (t.view(-1, 1, 1) for t in edm_scalings(sigma, self.cfg.model.sigma_data))
        return c_skip * x + c_out * self.network(c_in * x, c_noise.flatten(), cond)

    # ------------------------------------------------------------------ training
    def forward(self, batch: dict[str, Any], sigma: torch.Tensor, noise: torch.Tensor) -> dict[str, torch.Tensor]:
        """Training losses of a batch (normalised proprio/actions) at the given sigma/noise."""
        # a skill excursion's samples condition the denoiser on the skill executed (policy/data.py)
        cond = self.encode(batch["static"], batch["wrist"], batch["proprio"], batch.get("instruction"),
                           batch.get("forced_skill") if self.router is not None else None)
        sm = edm_loss(lambda xi, cn: self.network(xi, cn, cond), batch["actions"], sigma, noise, self.cfg.model.sigma_data)
        out: dict[str, torch.Tensor] = {"sm": sm.mean()}
        loss = out["sm"]
        if cond.prompts is not None and cond.router is not None:
            out["orth"] = orthogonality_loss(cond.prompts, self.cfg.optim.orth_form)
            loss = loss + self.cfg.optim.orth_gamma * out["orth"]
            out["skill_index"] = cond.router.index.detach()
            if self.cfg.optim.router_balance_weight > 0:
                out["balance"] = router_balance_loss(cond.router.scores, cond.router.index)
                loss = loss + self.cfg.optim.router_balance_weight * out["balance"]
            labels = batch.get("skills")
            if self.cfg.optim.skill_label_weight > 0 and labels is not None:
                ce = nn.functional.cross_entropy(cond.router.logits, labels, ignore_index=-1, reduction="sum")
                ce = ce / labels.numel()  # per-sample mean over the local batch (DDP-consistent)
                out["skill_ce"] = ce.detach()
                loss = loss + self.cfg.optim.skill_label_weight * ce
        if cond.state is not None and "aux" in batch:
            out["aux"] = nn.functional.mse_loss(cond.state, batch["aux"])
            loss = loss + self.cfg.optim.aux_weight * out["aux"]
        if cond.target is not None and "target" in batch:
            # mean over the slots the instructions name (a drawer task names none)
            mask = batch["target_mask"]
            out["target"] = ((cond.target - batch["target"]) ** 2 * mask).sum() / mask.sum().clamp(min=1.0)
            loss = loss + self.cfg.optim.aux_weight * out["target"]
        out["loss"] = loss
        return out

    # ------------------------------------------------------------------ sampling
    @torch.no_grad()
    def sample(
        self,
        static: torch.Tensor,
        wrist: torch.Tensor,
        proprio: torch.Tensor,
        instructions: Sequence[str] | None,
        skill_override: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
        steps: int | None = None,
        sigma_range: tuple[float, float] | None = None,
    ) -> tuple[torch.Tensor, RouterOutput | None]:
        """Normalised action chunks (B, k, A) and the router's decision. ``sigma_range``
        (sigma_min, sigma_max) replaces the config's sampling range (None: keep it). Where a skill
        is forced and ``cfg.model.skill_guidance`` w is not 1, each denoising step is
        D_router + w (D_forced - D_router): the forced skill's difference from the router's choice,
        scaled w times (classifier-free guidance, with the router's skill in place of no condition)."""
        steps = self.cfg.model.num_denoise_steps if steps is None else steps  # not `or`: 0 must fail, not mean 4
        lo, hi = sigma_range or (self.cfg.model.sampling_sigma_min, self.cfg.model.sampling_sigma_max)
        sigmas = exponential_sigmas(steps, lo, hi)
        seen = self.observe(static, wrist, proprio, instructions)
        cond = self.route(seen, skill_override)
        guidance = self.cfg.model.skill_guidance
        free = None
        if skill_override is not None and guidance != 1.0 and self.router is not None:
            free = self.route(seen, None)  # the router's own skill, from the same VLM pass

        def denoiser(x_: torch.Tensor, s_: torch.Tensor) -> torch.Tensor:
            forced = self.denoise(x_, s_, cond)
            if free is None:
                return forced
            routed = self.denoise(x_, s_, free)  # equal to forced wherever nothing is forced or the router agrees
            return routed + guidance * (forced - routed)

        shape = (static.shape[0], self.chunk_size, self.action_dim)
        x = sample_ddim(denoiser, shape, sigmas, generator=generator, device=static.device)
        return x, cond.router

    def _image_tensor(self, image: np.ndarray) -> torch.Tensor:
        img = np.asarray(image)
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"expected an HxWx3 image, got shape {img.shape}")
        if img.dtype != np.uint8:
            raise ValueError(f"expected a uint8 image, got {img.dtype}")
        img = resize_image(img, self.image_size)
        if not img.flags.writeable:  # a memory-mapped cache frame: torch wants memory it may write
            img = img.copy()
        return torch.from_numpy(img).permute(2, 0, 1).unsqueeze(0).to(self.action_offset.device)

    def observation_tensors(
        self, static_rgb: np.ndarray, wrist_rgb: np.ndarray, proprio: np.ndarray
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One observation as the batch-of-one inputs of :meth:`encode` (images resized, the
        proprioception normalised), checked against what the policy expects."""
        prop = np.asarray(proprio, dtype=np.float32).reshape(-1)
        if prop.shape[0] != self.proprio_dim:
            raise ValueError(f"proprio has {prop.shape[0]} dims, the policy expects {self.proprio_dim}")
        prop_t = (torch.from_numpy(prop).to(self.action_offset.device) - self.proprio_offset) / self.proprio_scale
        return self._image_tensor(static_rgb), self._image_tensor(wrist_rgb), prop_t.unsqueeze(0)

    @torch.inference_mode()
    def predict_chunk(
        self,
        static_rgb: np.ndarray,
        wrist_rgb: np.ndarray,
        proprio: np.ndarray,
        instruction: str,
        skill_override: int | None = None,
        generator: torch.Generator | None = None,
        steps: int | None = None,
        sigma_range: tuple[float, float] | None = None,
    ) -> tuple[np.ndarray, int, np.ndarray]:
        """One action chunk for one observation, sampled in ``steps`` denoising steps (None:
        the config's ``num_denoise_steps``) over ``sigma_range`` (see :meth:`sample`).

        Returns (actions (k, 7) float32 in the data's units, chosen skill index, the router's
        8 softmax scores). Variants without a router return skill -1 and all-zero scores.
        ``skill_override`` forces a skill id (``sdp_drake.skills.SKILLS`` order); -1/None
        lets the router decide.
        """
        if self.training:
            raise RuntimeError("call .eval() before predict_chunk")
        dev = self.action_offset.device
        static, wrist, prop_t = self.observation_tensors(static_rgb, wrist_rgb, proprio)
        forced = None
        if skill_override is not None and skill_override >= 0:
            if self.router is None:
                raise ValueError(f"variant {self.variant!r} has no skills to override")
            forced = torch.tensor([int(skill_override)], device=dev)
        x, routed = self.sample(static, wrist, prop_t, [instruction], forced, generator, steps, sigma_range)
        actions = x[0].clamp(-1.0, 1.0) * self.action_scale + self.action_offset
        if routed is None:
            return actions.cpu().numpy(), -1, np.zeros(len(SKILLS), dtype=np.float32)
        return actions.cpu().numpy(), int(routed.index[0]), routed.scores[0].cpu().numpy().astype(np.float32)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


def router_balance_loss(scores: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """S * sum_i f_i P_i: f_i the fraction of the batch routed to skill i (no gradient), P_i
    the mean router probability of skill i. Equals 1 for uniform routing, S for a collapse."""
    num = scores.shape[-1]
    counts = torch.bincount(index, minlength=num).to(scores.dtype)
    total = torch.tensor(float(index.numel()), dtype=scores.dtype, device=scores.device)
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        # f over the global batch; DDP's gradient average then makes the local P_i global too,
        # so N processes take the same step as one process on the concatenated batch.
        torch.distributed.all_reduce(counts)
        torch.distributed.all_reduce(total)
    return num * (counts / total * scores.mean(0)).sum()


def build_model(cfg: PolicyConfig, proprio_dim: int, normalizers: dict[str, Normalizer] | None = None) -> SdpModel:
    return SdpModel(cfg, proprio_dim, normalizers)

