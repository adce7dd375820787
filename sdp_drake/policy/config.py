"""Configuration of the policy: one flat dataclass, presets and the ablation variants.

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
from dataclasses import dataclass, field
from typing import Any

from .diffusion import check_sigma_range

VARIANTS: tuple[str, ...] = ("dp", "lcdp", "prior", "skill", "sdp")
SKILL_CONDITIONINGS: tuple[str, ...] = ("ffn", "add", "concat", "film")
ORTH_FORMS: tuple[str, ...] = ("cos", "cos2")  # see prompts.orthogonality_loss
PRESETS: tuple[str, ...] = ("default", "paper", "tiny")
TARGET_SLOTS = 2  # blocks an instruction names, at most (stack_blocks, two_blocks_in_bin)

# The paper's template first; the others form the prompt ensemble (CLIP-style).
PROMPT_TEMPLATES: tuple[str, ...] = (
    "the robot arm is going to {skill}.",
    "the robot is about to {skill}.",
    "next, the robot arm will {skill}.",
    "a robot arm that is going to {skill}.",
    "the gripper of the robot arm is going to {skill}.",
    "the manipulator is going to {skill}.",
)


@dataclass
class PolicyConfig:
    """Everything needed to rebuild a model; stored verbatim in every checkpoint."""

    variant: str = "sdp"
    preset: str = "default"
    # --- observation / action interface
    image_size: int = 96  # square side the model sees (inputs are resized with OpenCV)
    camera_keys: tuple[str, ...] = ("agentview_rgb", "eye_in_hand_rgb")  # static, wrist
    proprio_keys: tuple[str, ...] = ("joint_states", "gripper_states")
    action_dim: int = 7
    chunk_size: int = 10
    # --- text
    text_encoder: str = "minilm"  # "minilm" (bundled all-MiniLM-L6-v2) or a local HF dir (e.g. CLIP)
    max_instruction_tokens: int = 24
    prompt_templates: tuple[str, ...] = PROMPT_TEMPLATES
    # --- widths
    width: int = 192  # C, shared by VLM and denoiser (256 measured ~30% slower per chunk)
    heads: int = 4
    # --- image encoder (conv, trained from scratch, shared by both cameras)
    conv_channels: tuple[int, ...] = (32, 64, 128)
    token_grid: int = 4  # token_grid ** 2 pooled tokens per image
    keypoints: int = 0  # spatial-softmax keypoint tokens per image (vlm.ImageEncoder), 0: none
    # --- VLM transformer
    vlm_layers: int = 2
    # --- denoiser
    dit_blocks: int = 4
    mlp_ratio: float = 4.0
    skill_rank: int = 16  # inner width of the skill-dependent FFN (the paper's 16)
    hyper_hidden: int = 64  # hidden width of the hypernetwork generating W1_z, W2_z
    skill_cond: str = "ffn"  # ffn | add | concat | film
    dropout: float = 0.0
    # --- diffusion (EDM)
    sigma_data: float = 0.5
    sigma_min: float = 0.001
    sigma_max: float = 80.0
    train_sigma_loc: float | None = None  # None: ln(sigma_data)
    train_sigma_scale: float = 0.5
    num_denoise_steps: int = 4  # N_d
    # The sampler's schedule: N_d sigmas log-spaced from sampling_sigma_max down to
    # sampling_sigma_min, then 0. Training's noise levels (log-logistic around sigma_data, scale
    # 0.5) put 98% of them in [0.05, 5]; sigma_min/sigma_max above only truncate them. Four
    # steps from 80 to 0.001 (the MoDE/BESO range) spend the first where the denoiser hardly
    # trained and the last where its output hardly counts (c_skip = 0.999996). 2.5 is 5
    # sigma_data: noise that size already hides the data (the prior N(0, 2.5^2) is 2% off in
    # std). On a two-mode mixture in the actions' range, 4 steps over [0.05, 2.5] keep the modes
    # and their weights as 16 over [0.001, 80] do (tests/policy/test_diffusion.py). Checkpoints
    # from before these fields sample over [sigma_min, sigma_max], as when they were evaluated.
    sampling_sigma_min: float = 0.05
    sampling_sigma_max: float = 2.5
    # --- losses
    orth_gamma: float = 0.01
    # "cos": the paper's mean of pairwise cosines, which antipodal groups of prompts minimise
    # as well as orthogonal ones (our first runs ended with 2 directions for 8 skills);
    # "cos2": the mean of squared cosines, zero only for orthogonal prompts.
    orth_form: str = "cos2"
    # Cross-entropy of the router's logits against the expert's skill ids, where the data has
    # them (ours does, LIBERO files do not: -1 is ignored). Not in the paper, whose router learns
    # only through the diffusion loss: trained that way ours stayed uniform (0.125 +- 0.001 over
    # whole episodes) and forcing any skill moved the chunk by < 0.1 mm. 0 gives the paper's router.
    skill_label_weight: float = 0.05
    # Load balancing of the top-1 router (Switch Transformer's S * sum_i f_i P_i, as MoDE uses
    # for its experts). Not in the paper; without it the router collapsed onto one skill in
    # our runs (all 1600 samples of 200 steps routed to "move up"). 0 disables it.
    router_balance_weight: float = 0.01
    # --- normalisation of actions / proprioception: "minmax" -> [-1, 1], or "meanstd"
    normalization: str = "minmax"
    # --- augmentation (train only)
    aug_shift: int = 4  # pixels of random shift (pad + random crop), 0 disables
    aug_color: float = 0.1  # strength of brightness/contrast jitter, 0 disables
    # Std of Gaussian noise added to the normalised proprioception (train only; [-1, 1] spans
    # the data's range). Every episode starts from the same home pose and the expert moves in
    # straight lines, so the arm's position part-way predicts where it is heading: without noise
    # our policies learned to extrapolate proprioception and to ignore where the block is in
    # the images (a block-sensitivity probe: gain ~0; docs/decisions.md), a "copycat" shortcut that fails in
    # closed loop. 0 disables.
    aug_proprio: float = 0.0
    # Sampling weight, relative to the others, of the samples in an episode's first chunk_size
    # ticks (train only). There the arm is at the same home pose in every episode, so only the
    # images tell where to go, and those frames are ~1 in 7 of a pick_block demonstration. 1: uniform sampling.
    start_weight: float = 1.0
    # Auxiliary regression (train only) of these columns of each demo's recorded simulator
    # ``states`` (e.g. every block's x, y: ``sdp-drake train --aux-blocks``) from the VLM's image
    # tokens, by a small head, weighted by aux_weight. Not in the paper. Trained on the diffusion
    # loss alone our encoders did not locate the blocks at the start of an episode (a probe on
    # the frozen encoder: 70 mm median error), while the same architecture trained to this
    # objective did (20 mm; docs/decisions.md). (): off.
    aux_state_columns: tuple[int, ...] = ()
    aux_weight: float = 1.0
    # Also condition the denoiser on the head's prediction (through an MLP into the AdaLN
    # condition, where the proprioception goes; no gradient into the head). With the head alone
    # the encoder located the blocks to 20 mm on held-out first frames, yet the denoiser, which
    # reads the image tokens only through cross-attention, did not use it: its first chunk moved
    # 0.05 of a block displacement where the expert's moves 0.49.
    aux_condition: bool = False
    # The instructed target (``sdp-drake train --instructed-target``): the colour words of the
    # blocks whose (x, y) are aux_state_columns, pair by pair in that order. When set, a second
    # head regresses the (x, y) of the first TARGET_SLOTS blocks the instruction names (slots it
    # does not name are left out of the loss) and its prediction conditions the denoiser as
    # aux_condition's does. Not in the paper. Conditioned on every block's position (stage 8)
    # the denoiser still had to pick the instructed one, and at the start it did not: its first
    # chunk moved 0.02 of a block displacement where the expert's, 0.44 times the instructed
    # block's (x, y) plus a constant, moves 0.49. (): off.
    target_blocks: tuple[str, ...] = ()
    # The instructed target's yaw (``sdp-drake train --target-yaw``): the quaternion (qw, qx,
    # qy, qz) columns of ``states`` of each target_blocks block, four by four in that order.
    # When set, each target slot also carries its block's yaw as (cos 4 yaw, sin 4 yaw), which
    # the head regresses and the denoiser is conditioned on: a block's faces repeat every 90
    # degrees, so this is the yaw a grasp must match, and it is continuous. Not in the paper.
    # Without it, two from-scratch runs (training items 19 and 20) turned the jaws to about
    # -56 degrees whatever the block's yaw (sdp-drake diagnose trace), and failed the grasps of
    # blocks 40-50 degrees off that. With it (item 21) the head did not learn the yaw from the
    # start images in 15,000 steps, its positions got worse, and fewer episodes succeeded. (): off.
    target_yaw_columns: tuple[int, ...] = ()
    # --- optimisation
    # Peak learning rate, reached after a linear warm-up and decayed to 0 at `steps` by a half
    # cosine (as Diffusion Policy trains). A run of a few thousand steps, all a 2-core machine
    # allows in an hour, converges much further this way than at a constant 1e-4.
    lr: float = 3e-4
    lr_warmup_steps: int = 200
    lr_schedule: str = "cosine"  # "cosine" or "constant"
    betas: tuple[float, float] = (0.9, 0.95)
    weight_decay: float = 0.05
    ema_decay: float = 0.999
    # Warm the EMA up: the decay of update t (0-based) is min(ema_decay, (1 + t) / (10 + t)), so
    # after n updates the random initial weights keep 1 / C(n + 9, 9) of the average (2e-19 after
    # 500) where a constant 0.999 keeps 0.999^n (61% after 500, the first default checkpoint).
    # False: the constant decay, as runs before this field trained.
    ema_warmup: bool = True
    # Fraction of the demonstrations (whole episodes, a draw seeded by the run's seed) held out of
    # training; every log interval the EMA weights' loss on a fixed batch of their samples is
    # logged as val_loss. 0: off, every episode trains.
    val_fraction: float = 0.0
    batch_size: int = 32  # global batch (split across DDP ranks)
    steps: int = 8000
    checkpoint_every: int = 500
    log_every: int = 50
    grad_clip: float = 1.0
    extra: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ derived
    @property
    def num_image_tokens(self) -> int:
        return self.token_grid**2 + self.keypoints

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
    def target_slot_dims(self) -> int:
        """Numbers per instructed-target slot: (x, y), and (cos 4 yaw, sin 4 yaw) with target_yaw_columns."""
        return 4 if self.target_yaw_columns else 2

    @property
    def templates_used(self) -> tuple[str, ...]:
        return self.prompt_templates if self.variant == "sdp" else self.prompt_templates[:1]

    def validate(self) -> "PolicyConfig":
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; choose one of {', '.join(VARIANTS)}")
        if self.skill_cond not in SKILL_CONDITIONINGS:
            raise ValueError(f"unknown skill_cond {self.skill_cond!r}; choose one of {SKILL_CONDITIONINGS}")
        if self.normalization not in ("minmax", "meanstd"):
            raise ValueError(f"unknown normalization {self.normalization!r}")
        if self.orth_form not in ORTH_FORMS:
            raise ValueError(f"orth_form must be one of {ORTH_FORMS}, not {self.orth_form!r}")
        if self.lr_schedule not in ("cosine", "constant"):
            raise ValueError(f"lr_schedule must be 'cosine' or 'constant', not {self.lr_schedule!r}")
        if self.width % self.heads:
            raise ValueError(f"width {self.width} is not divisible by heads {self.heads}")
        if not self.aug_proprio >= 0:
            raise ValueError(f"aug_proprio must be >= 0, got {self.aug_proprio}")
        if self.keypoints < 0:
            raise ValueError(f"keypoints must be >= 0, got {self.keypoints}")
        if not self.start_weight > 0:
            raise ValueError(f"start_weight must be > 0, got {self.start_weight}")
        if any(int(c) != c or c < 0 for c in self.aux_state_columns):
            raise ValueError(f"aux_state_columns must be column indices >= 0, got {self.aux_state_columns}")
        if self.aux_condition and not self.aux_state_columns:
            raise ValueError("aux_condition needs aux_state_columns (the targets of the head it reads)")
        if self.target_blocks and len(self.aux_state_columns) != 2 * len(self.target_blocks):
            raise ValueError(f"target_blocks names {len(self.target_blocks)} blocks, so aux_state_columns must be their "
                             f"{2 * len(self.target_blocks)} (x, y) columns, got {len(self.aux_state_columns)}")
        if self.target_yaw_columns and len(self.target_yaw_columns) != 4 * len(self.target_blocks):
            raise ValueError(f"target_yaw_columns must be the 4 quaternion columns of each of the {len(self.target_blocks)} "
                             f"target_blocks, got {len(self.target_yaw_columns)} columns")
        if any(int(c) != c or c < 0 for c in self.target_yaw_columns):
            raise ValueError(f"target_yaw_columns must be column indices >= 0, got {self.target_yaw_columns}")
        if len(set(self.target_blocks)) != len(self.target_blocks):
            raise ValueError(f"target_blocks has repeated colours: {self.target_blocks}")
        if not self.aux_weight >= 0:
            raise ValueError(f"aux_weight must be >= 0, got {self.aux_weight}")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ValueError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if len(self.camera_keys) != 2:
            raise ValueError("camera_keys must name exactly two cameras: static, wrist")
        check_sigma_range(self.sampling_sigma_min, self.sampling_sigma_max)
        return self

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "PolicyConfig":
        names = {f.name: f for f in dataclasses.fields(cls)}
        # checkpoints from before a field existed were trained with its then-only behaviour
        d = {**_FIELDS_ADDED_LATER, **d}
        d.setdefault("sampling_sigma_min", d.get("sigma_min", cls.sigma_min))
        d.setdefault("sampling_sigma_max", d.get("sigma_max", cls.sigma_max))
        unknown = set(d) - set(names)
        if unknown:
            raise ValueError(f"unknown config fields: {sorted(unknown)}")
        kwargs = {}
        for k, v in d.items():
            kwargs[k] = tuple(v) if isinstance(v, list) else v
        return cls(**kwargs).validate()


# field -> the value that reproduces what the code did before the field was added
_FIELDS_ADDED_LATER: dict[str, Any] = {"orth_form": "cos", "aug_proprio": 0.0, "keypoints": 0, "start_weight": 1.0,
                                      "aux_state_columns": (), "aux_weight": 1.0, "aux_condition": False,
                                      "target_blocks": (), "target_yaw_columns": (), "ema_warmup": False,
                                      "val_fraction": 0.0}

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
    """The config of ``preset`` for ``variant``, with field ``overrides`` applied."""
    if preset not in _PRESET_OVERRIDES:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    values = dict(_PRESET_OVERRIDES[preset])
    values.update(overrides)
    return PolicyConfig(variant=variant, preset=preset, **values).validate()
