"""Configuration of the policy, one typed dataclass per concern, presets and the ablation variants.

:class:`PolicyConfig` composes :class:`ModelConfig` (what rebuilds the network and its
sampler), :class:`DataConfig` (normalisation, augmentation, which samples train),
:class:`OptimConfig` (optimiser, schedule, noise levels and loss weights) and
:class:`RunConfig` (budget, checkpointing, logging). Field names are unique across the
sections, so ``make_config(lr=1e-4)`` and :meth:`PolicyConfig.updated` route a name to its
section; files and the command line name it with its section (``optim.lr``). Why a field
departs from the paper or the obvious value: docs/decisions.md.

Checkpoints store :meth:`PolicyConfig.to_dict` with its ``config_version``;
:func:`migrate_config` upgrades an older dict step by step, so that every checkpoint ever
written loads and behaves as when it was evaluated.

Variants (the paper's ablation ladder, each adds one idea to the previous one):

* ``dp``     – diffusion policy: image + proprioception tokens, pooled, condition the
  denoiser through AdaLN (global conditioning). No language, no skills.
* ``lcdp``   – + language: instruction tokens join the vision tokens in the VLM and the
  denoiser cross-attends to all VLM tokens (proprioception is one more context token).
* ``prior``  – + prior injection: proprioception goes through the noise-level MLP into the
  shared AdaLN controller instead of being a context token.
* ``skill``  – + skill abstraction: router over the 8 primitive-skill prompts (one
  template) and the skill-conditioned denoiser (``skill_cond``, default the skill FFN).
* ``sdp``    – + compositional prompt ensemble (all templates): the full model.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from sdp_drake.typed_config import ConfigError, coerce, from_mapping, unknown_key_message

from .diffusion import check_sigma_range

VARIANTS: tuple[str, ...] = ("dp", "lcdp", "prior", "skill", "sdp")
SKILL_CONDITIONINGS: tuple[str, ...] = ("ffn", "add", "concat", "film")
ORTH_FORMS: tuple[str, ...] = ("cos", "cos2")  # see prompts.orthogonality_loss
AUTOCASTS: tuple[str, ...] = ("none", "bf16")  # OptimConfig.autocast
FORCED_SKILL_CHUNKS: tuple[str, ...] = ("all", "verified")  # DataConfig.forced_skill_chunks
PRESETS: tuple[str, ...] = ("default", "paper", "tiny")
CAMERAS: tuple[str, ...] = ("static", "wrist")  # the station's two cameras, in the model's token order
TARGET_SLOTS = 2  # blocks an instruction names, at most (stack_blocks, two_blocks_in_bin)
CONFIG_VERSION = 6  # of PolicyConfig.to_dict's layout; migrate_config upgrades older ones

# The paper's template first; the others form the prompt ensemble (CLIP-style).
PROMPT_TEMPLATES: tuple[str, ...] = (
    "the robot arm is going to {skill}.",
    "the robot is about to {skill}.",
    "next, the robot arm will {skill}.",
    "a robot arm that is going to {skill}.",
    "the gripper of the robot arm is going to {skill}.",
    "the manipulator is going to {skill}.",
)


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def _column_indices(columns: tuple[int, ...], name: str) -> None:
    _require(all(int(c) == c and c >= 0 for c in columns), f"{name} must be column indices >= 0, got {columns}")


@dataclass(frozen=True)
class ModelConfig:
    """What rebuilds the network and its sampler; inference reads nothing else."""

    image_size: int = 96  # square side the model sees (inputs are resized with OpenCV)
    cameras: tuple[str, ...] = CAMERAS  # the cameras it sees, in token order (the file keys: demos.CAMERA_FILE_KEYS)
    proprio_keys: tuple[str, ...] = ("joint_states", "gripper_states")  # recorded obs/ keys, concatenated
    action_dim: int = 7  # TCP position, rotation vector, gripper opening
    chunk_size: int = 10  # actions predicted per chunk
    text_encoder: str = "minilm"  # "minilm" (bundled all-MiniLM-L6-v2) or a local HF dir (e.g. CLIP)
    max_instruction_tokens: int = 24  # instruction tokens kept
    prompt_templates: tuple[str, ...] = PROMPT_TEMPLATES  # sdp ensembles all, skill uses the first
    width: int = 192  # C, shared by VLM and denoiser
    heads: int = 4  # attention heads of VLM and denoiser
    conv_channels: tuple[int, ...] = (32, 64, 128)  # conv image encoder stages, shared by both cameras
    token_grid: int = 4  # token_grid ** 2 pooled tokens per image
    keypoints: int = 0  # spatial-softmax keypoint tokens per image (vlm.ImageEncoder), 0: none
    vlm_layers: int = 2  # transformer layers of the VLM
    dit_blocks: int = 4  # denoiser blocks
    mlp_ratio: float = 4.0  # hidden width of the denoiser's FFN over its width
    skill_rank: int = 16  # inner width of the skill-dependent FFN (the paper's 16)
    hyper_hidden: int = 64  # hidden width of the hypernetwork generating W1_z, W2_z
    skill_cond: str = "ffn"  # how the skill conditions the denoiser: ffn | add | concat | film
    dropout: float = 0.0  # in VLM and denoiser, train only
    sigma_data: float = 0.5  # EDM's data standard deviation (the normalised actions')
    num_denoise_steps: int = 4  # N_d, sampler steps per chunk
    sampling_sigma_min: float = 0.05  # the sampler's last noise level before 0
    sampling_sigma_max: float = 2.5  # the sampler's first noise level (5 sigma_data)
    skill_guidance: float = 1.0  # a forced skill's chunk: D_router + w (D_forced - D_router); 1: D_forced alone
    aux_state_columns: tuple[int, ...] = ()  # columns of `states` a head regresses from the image tokens; (): no head
    aux_condition: bool = False  # the head's prediction also conditions the denoiser
    target_blocks: tuple[str, ...] = ()  # colours of the aux blocks, pair by pair: a head regresses the named ones
    target_yaw_columns: tuple[int, ...] = ()  # each target block's quaternion columns: adds its yaw

    def __post_init__(self) -> None:
        _require(self.skill_cond in SKILL_CONDITIONINGS,
                 f"unknown skill_cond {self.skill_cond!r}; choose one of {SKILL_CONDITIONINGS}")
        _require(self.width % self.heads == 0, f"width {self.width} is not divisible by heads {self.heads}")
        _require(self.keypoints >= 0, f"keypoints must be >= 0, got {self.keypoints}")
        _require(tuple(self.cameras) == CAMERAS, f"cameras must be {CAMERAS}, the station's, got {self.cameras}")
        _column_indices(self.aux_state_columns, "aux_state_columns")
        _column_indices(self.target_yaw_columns, "target_yaw_columns")
        _require(not self.aux_condition or bool(self.aux_state_columns),
                 "aux_condition needs aux_state_columns (the targets of the head it reads)")
        _require(not self.target_blocks or len(self.aux_state_columns) == 2 * len(self.target_blocks),
                 f"target_blocks names {len(self.target_blocks)} blocks, so aux_state_columns must be their "
                 f"{2 * len(self.target_blocks)} (x, y) columns, got {len(self.aux_state_columns)}")
        _require(not self.target_yaw_columns or len(self.target_yaw_columns) == 4 * len(self.target_blocks),
                 f"target_yaw_columns must be the 4 quaternion columns of each of the {len(self.target_blocks)} "
                 f"target_blocks, got {len(self.target_yaw_columns)} columns")
        _require(len(set(self.target_blocks)) == len(self.target_blocks),
                 f"target_blocks has repeated colours: {self.target_blocks}")
        check_sigma_range(self.sampling_sigma_min, self.sampling_sigma_max)
        _require(math.isfinite(self.skill_guidance) and self.skill_guidance >= 0,
                 f"skill_guidance must be a finite number >= 0, got {self.skill_guidance}")

    @property
    def num_image_tokens(self) -> int:
        return self.token_grid**2 + self.keypoints

    @property
    def target_slot_dims(self) -> int:
        """Numbers per instructed-target slot: (x, y), and (cos 4 yaw, sin 4 yaw) with target_yaw_columns."""
        return 4 if self.target_yaw_columns else 2


@dataclass(frozen=True)
class DataConfig:
    """How demonstrations become training samples: normalisation, augmentation, sampling, held-out split."""

    normalization: str = "minmax"  # actions and proprioception: "minmax" -> [-1, 1], or "meanstd"
    aug_shift: int = 4  # pixels of random image shift (pad + random crop), 0 disables
    aug_color: float = 0.1  # strength of brightness/contrast jitter, 0 disables
    aug_proprio: float = 0.0  # std of Gaussian noise on the normalised proprioception, 0 disables
    start_weight: float = 1.0  # sampling weight of an episode's first chunk_size ticks; 1: uniform
    val_fraction: float = 0.0  # whole episodes held out; their EMA loss is logged as val_loss; 0: off
    train_fraction: float = 1.0  # a seeded share of the other episodes trained on (the data sized down); 1: all
    # the samples of a skill excursion (forced_skills) trained on: "all", or "verified": only those
    # whose action chunk is the skill by its written definition (sdp_drake.skill_motion)
    forced_skill_chunks: str = "all"

    def __post_init__(self) -> None:
        _require(self.normalization in ("minmax", "meanstd"), f"unknown normalization {self.normalization!r}")
        _require(self.aug_proprio >= 0, f"aug_proprio must be >= 0, got {self.aug_proprio}")
        _require(self.start_weight > 0, f"start_weight must be > 0, got {self.start_weight}")
        _require(0.0 <= self.val_fraction < 1.0, f"val_fraction must be in [0, 1), got {self.val_fraction}")
        _require(0.0 < self.train_fraction <= 1.0, f"train_fraction must be in (0, 1], got {self.train_fraction}")
        _require(self.forced_skill_chunks in FORCED_SKILL_CHUNKS, f"forced_skill_chunks must be one of "
                 f"{', '.join(FORCED_SKILL_CHUNKS)}, got {self.forced_skill_chunks!r}")


@dataclass(frozen=True)
class OptimConfig:
    """The optimiser, its schedule, the training noise levels and the weights of the losses."""

    lr: float = 3e-4  # peak learning rate
    lr_warmup_steps: int = 200  # linear warm-up to lr
    lr_schedule: str = "cosine"  # after the warm-up: "cosine" (half cosine to 0 at the last step) or "constant"
    betas: tuple[float, float] = (0.9, 0.95)  # AdamW's
    weight_decay: float = 0.05  # AdamW's, on matrices only
    grad_clip: float = 1.0  # max gradient norm, 0 disables
    batch_size: int = 32  # global batch (split across DDP ranks)
    ema_decay: float = 0.999  # of the EMA weights the policy file holds
    ema_warmup: bool = True  # decay of update t is min(ema_decay, (1 + t) / (10 + t)); False: constant
    train_sigma_loc: float | None = None  # location of ln sigma in training; None: ln(sigma_data)
    train_sigma_scale: float = 0.5  # scale of ln sigma in training
    sigma_min: float = 0.001  # training noise levels are clipped to [sigma_min, sigma_max]
    sigma_max: float = 80.0  # (the MoDE/BESO range)
    orth_gamma: float = 0.01  # weight of L_orth on the skill prompts
    orth_form: str = "cos2"  # L_orth: "cos" (the paper's mean of cosines) or "cos2" (of squared cosines)
    skill_label_weight: float = 0.05  # cross-entropy of the router against the expert's skill ids; 0: the paper's
    router_balance_weight: float = 0.01  # Switch Transformer's load balancing of the router; 0 disables
    aux_weight: float = 1.0  # weight of the auxiliary heads' regression losses
    # "bf16": the forward pass under torch.autocast in bfloat16 (matrix products and convolutions
    # 2-3.6x faster on CPUs with AVX512-BF16, docs/decisions.md); "none": float32 throughout
    autocast: str = "none"

    def __post_init__(self) -> None:
        _require(self.orth_form in ORTH_FORMS, f"orth_form must be one of {ORTH_FORMS}, not {self.orth_form!r}")
        _require(self.lr_schedule in ("cosine", "constant"),
                 f"lr_schedule must be 'cosine' or 'constant', not {self.lr_schedule!r}")
        _require(self.aux_weight >= 0, f"aux_weight must be >= 0, got {self.aux_weight}")
        _require(self.autocast in AUTOCASTS, f"autocast must be one of {AUTOCASTS}, not {self.autocast!r}")


@dataclass(frozen=True)
class RunConfig:
    """How long a run trains and how often it writes."""

    steps: int = 8000  # optimiser steps
    checkpoint_every: int = 500  # steps between checkpoints
    log_every: int = 50  # steps between log entries


SECTIONS: dict[str, type] = {"model": ModelConfig, "data": DataConfig, "optim": OptimConfig, "run": RunConfig}
# field name -> its section (the names are unique across sections, checked here)
FIELD_SECTIONS: dict[str, str] = {f.name: s for s, cls in SECTIONS.items() for f in dataclasses.fields(cls)}
assert len(FIELD_SECTIONS) == sum(len(dataclasses.fields(cls)) for cls in SECTIONS.values()), "a field name repeats"


@dataclass(frozen=True)
class PolicyConfig:
    """Everything needed to rebuild and train a model; stored in every checkpoint (to_dict)."""

    variant: str = "sdp"  # the ablation (VARIANTS)
    preset: str = "default"  # the sizes it started from (PRESETS)
    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    run: RunConfig = field(default_factory=RunConfig)

    def __post_init__(self) -> None:
        _require(self.variant in VARIANTS, f"unknown variant {self.variant!r}; choose one of {', '.join(VARIANTS)}")

    # ------------------------------------------------------------------ derived
    @property
    def uses_language(self) -> bool:
        return self.variant != "dp"

    @property
    def uses_cross_attention(self) -> bool:
        return self.variant != "dp"

    @property
    def proprio_in_adaln(self) -> bool:
        return self.variant in ("prior", "skill", "sdp")

    @property
    def uses_skills(self) -> bool:
        return self.variant in ("skill", "sdp")

    @property
    def templates_used(self) -> tuple[str, ...]:
        templates = self.model.prompt_templates
        return templates if self.variant == "sdp" else templates[:1]

    def updated(self, **changes: Any) -> "PolicyConfig":
        """A copy with fields (by name, whatever their section) changed; validated."""
        by_section: dict[str, dict[str, Any]] = {}
        for name, value in changes.items():
            if name not in FIELD_SECTIONS:
                raise ConfigError(f"policy config: {unknown_key_message(name, list(FIELD_SECTIONS))}")
            by_section.setdefault(FIELD_SECTIONS[name], {})[name] = value
        sections = {s: dataclasses.replace(getattr(self, s), **values) for s, values in by_section.items()}
        return dataclasses.replace(self, **sections)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        return {"config_version": CONFIG_VERSION, **dataclasses.asdict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "PolicyConfig":
        """The config a checkpoint stored, of any version (migrate_config); one-line ConfigError if it does not fit."""
        d = migrate_config(d)
        d.pop("config_version")
        try:
            sections = {s: from_mapping(SECTIONS[s], d.pop(s, {}), f"policy config: {s}") for s in SECTIONS}
            top = from_mapping(_TopLevel, d, "policy config")
            return cls(variant=top.variant, preset=top.preset, **sections)
        except ConfigError:
            raise
        except ValueError as exc:  # a section's own check
            raise ConfigError(f"policy config: {exc}") from None


@dataclass(frozen=True)
class _TopLevel:
    """The keys of a stored config besides its sections (checked by from_mapping)."""

    variant: str = "sdp"
    preset: str = "default"


def flat_overrides(nested: Mapping[str, Any], where: str, prefix: str = "") -> dict[str, Any]:
    """``{section: {field: value}}`` from a file or the command line, each value typed, as
    ``{field: value}`` for :meth:`PolicyConfig.updated`. ConfigError naming ``prefix`` +
    section.field; a field given without its section (the layout before version 2) gets
    one naming where it moved."""
    out: dict[str, Any] = {}
    for section, values in nested.items():
        if section in FIELD_SECTIONS:
            raise ConfigError(f"{where}: {prefix}{section} is now {prefix}{FIELD_SECTIONS[section]}.{section}")
        if section not in SECTIONS:
            unknown = unknown_key_message(str(section), list(SECTIONS))
            raise ConfigError(f"{where}: {prefix.rstrip('.') or 'policy'}: {unknown}")
        if not isinstance(values, Mapping):
            raise ConfigError(f"{where}: {prefix}{section}: expected a mapping of its fields, got {values!r}")
        hints = typing.get_type_hints(SECTIONS[section])
        for name, value in values.items():
            if name not in hints:
                raise ConfigError(f"{where}: {prefix}{section}: {unknown_key_message(str(name), list(hints))}")
            out[name] = coerce(value, hints[name], f"{where}: {prefix}{section}.{name}")
    return out


def parse_overrides(items: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """``SECTION.FIELD=VALUE`` items (JSON values, ``optim.lr=1e-4``), as a benchmark's ``--set``
    takes them, checked against PolicyConfig's sections and their types, as ``{field: value}``;
    ConfigError, one line naming the item, for an unknown key, a field without its section or a
    value of the wrong type. (``sdp-drake train`` takes ``policy.SECTION.FIELD=VALUE`` instead.)"""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = (part.strip() for part in item.split("=", 1))
        if k in ("variant", "preset"):
            raise ConfigError(f"--set {k}: use --{k}")
        section, _, name = k.rpartition(".")
        nested = {section: {name: _json_value(v)}} if section else {name: None}
        out |= flat_overrides(nested, f"--set {item}")
    return out


def _json_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


# ---------------------------------------------------------------------- migration
def migrate_config(d: Mapping[str, Any]) -> dict[str, Any]:
    """A stored config of any version upgraded, one version at a time, to CONFIG_VERSION's
    layout (not yet checked field by field: from_dict does that). ConfigError for a version this
    code does not know. Each step is frozen: it reproduces what the code of its time did."""
    d = dict(d)
    version = d.get("config_version", 1)  # version 1 predates the field
    if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= CONFIG_VERSION:
        raise ConfigError(f"policy config has config_version {version!r}; this code reads versions 1 to "
                          f"{CONFIG_VERSION} (a newer sdp-drake wrote it?)")
    for step in _MIGRATIONS[version - 1 :]:
        d = step(d)
    return d


# field -> the value that reproduces what the code did before the field was added (all in version 1)
_V1_FIELDS_ADDED_LATER: dict[str, Any] = {
    "orth_form": "cos", "aug_proprio": 0.0, "keypoints": 0, "start_weight": 1.0, "aux_state_columns": (),
    "aux_weight": 1.0, "aux_condition": False, "target_blocks": (), "target_yaw_columns": (), "ema_warmup": False,
    "val_fraction": 0.0,
}
_V1_CAMERA_KEYS = {"agentview_rgb": "static", "eye_in_hand_rgb": "wrist"}  # the LIBERO file keys it stored
# the sections of version 2 and their fields, frozen here: later versions move fields in their own step
_V2_SECTIONS: dict[str, tuple[str, ...]] = {
    "model": ("image_size", "cameras", "proprio_keys", "action_dim", "chunk_size", "text_encoder",
              "max_instruction_tokens", "prompt_templates", "width", "heads", "conv_channels", "token_grid",
              "keypoints", "vlm_layers", "dit_blocks", "mlp_ratio", "skill_rank", "hyper_hidden", "skill_cond",
              "dropout", "sigma_data", "num_denoise_steps", "sampling_sigma_min", "sampling_sigma_max",
              "aux_state_columns", "aux_condition", "target_blocks", "target_yaw_columns"),
    "data": ("normalization", "aug_shift", "aug_color", "aug_proprio", "start_weight", "val_fraction"),
    "optim": ("lr", "lr_warmup_steps", "lr_schedule", "betas", "weight_decay", "grad_clip", "batch_size",
              "ema_decay", "ema_warmup", "train_sigma_loc", "train_sigma_scale", "sigma_min", "sigma_max",
              "orth_gamma", "orth_form", "skill_label_weight", "router_balance_weight", "aux_weight"),
    "run": ("steps", "checkpoint_every", "log_every"),
}


def _v1_to_v2(flat: dict[str, Any]) -> dict[str, Any]:
    """Version 1, one flat mapping (checkpoints up to the config split), to the split layout."""
    flat = {**_V1_FIELDS_ADDED_LATER, **flat}
    # before the sampler had its own range it sampled over the training range (v1's defaults 0.001, 80)
    flat.setdefault("sampling_sigma_min", flat.get("sigma_min", 0.001))
    flat.setdefault("sampling_sigma_max", flat.get("sigma_max", 80.0))
    cameras = tuple(flat.pop("camera_keys", _V1_CAMERA_KEYS))
    if not set(cameras) <= set(_V1_CAMERA_KEYS):
        raise ConfigError(f"policy config: camera_keys {cameras} are not the LIBERO cameras {tuple(_V1_CAMERA_KEYS)}")
    flat["cameras"] = tuple(_V1_CAMERA_KEYS[c] for c in cameras)
    if flat.pop("extra", {}):
        raise ConfigError("policy config: a non-empty 'extra' (no version read it): not a config this code wrote")
    out: dict[str, Any] = {"config_version": 2, **{k: flat.pop(k) for k in ("variant", "preset") if k in flat}}
    for section, names in _V2_SECTIONS.items():
        out[section] = {k: flat.pop(k) for k in names if k in flat}
    if flat:
        raise ConfigError(f"policy config (version 1): unknown fields {sorted(flat)}")
    return out


def _v2_to_v3(d: dict[str, Any]) -> dict[str, Any]:
    """Version 2 to 3: ``train_fraction`` is new in the data section; 1.0 (every episode) is what
    version 2 trained on."""
    return {**d, "config_version": 3, "data": {**d.get("data", {}), "train_fraction": 1.0}}


def _v3_to_v4(d: dict[str, Any]) -> dict[str, Any]:
    """Version 3 to 4: ``autocast`` is new in the optim section; "none" (float32) is what
    version 3 trained in."""
    return {**d, "config_version": 4, "optim": {**d.get("optim", {}), "autocast": "none"}}


def _v4_to_v5(d: dict[str, Any]) -> dict[str, Any]:
    """Version 4 to 5: ``skill_guidance`` is new in the model section; 1.0 (a forced skill's chunk
    sampled from the forced skill alone) is how version 4 sampled."""
    return {**d, "config_version": 5, "model": {**d.get("model", {}), "skill_guidance": 1.0}}


def _v5_to_v6(d: dict[str, Any]) -> dict[str, Any]:
    """Version 5 to 6: ``forced_skill_chunks`` is new in the data section; "all" (every sample of
    an excursion) is what version 5 trained on."""
    return {**d, "config_version": 6, "data": {**d.get("data", {}), "forced_skill_chunks": "all"}}


_MIGRATIONS = (_v1_to_v2, _v2_to_v3, _v3_to_v4, _v4_to_v5, _v5_to_v6)  # _MIGRATIONS[v - 1] upgrades version v to v + 1


# ---------------------------------------------------------------------- presets
_PRESET_OVERRIDES: dict[str, dict[str, Any]] = {
    # Sized for 2 CPU cores: see docs/policy.md for the measurements behind it.
    "default": {},
    # The paper's scale (12 DiT blocks, 224 x 224 images, batch 64) for users with GPUs.
    "paper": dict(
        image_size=224,
        width=1024,
        heads=16,
        conv_channels=(64, 128, 256, 512),
        token_grid=7,
        vlm_layers=4,
        dit_blocks=12,
        hyper_hidden=256,
        batch_size=64,
        steps=100000,
        checkpoint_every=2000,
        dropout=0.1,
    ),
    # A few-thousand-parameter model for tests.
    "tiny": dict(
        image_size=32,
        width=32,
        heads=2,
        conv_channels=(8, 16),
        token_grid=2,
        vlm_layers=1,
        dit_blocks=2,
        hyper_hidden=16,
        skill_rank=4,
        max_instruction_tokens=12,
        batch_size=8,
        steps=20,
        lr_warmup_steps=2,
        checkpoint_every=5,
        log_every=5,
    ),
}


def make_config(preset: str = "default", variant: str = "sdp", **overrides: Any) -> PolicyConfig:
    """The config of ``preset`` for ``variant``, with fields (by name: ``lr=1e-4``) overridden."""
    if preset not in _PRESET_OVERRIDES:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    return PolicyConfig(variant=variant, preset=preset).updated(**{**_PRESET_OVERRIDES[preset], **overrides})
