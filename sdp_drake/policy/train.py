"""Trainer and the ``sdp-drake train`` subcommand.

Output directory layout::

    OUT/policy.safetensors   EMA weights + metadata (what inference loads)
    OUT/train_state.pt       raw + EMA weights, optimiser, step (for --resume)
    OUT/log.json             config, and per log interval: losses, router skill usage, samples/s
                             (and val_loss with a held-out split, ``val_fraction``)
    OUT/tensorboard/         the same per-interval numbers as TensorBoard events (``--tensorboard``)

``--init RUN`` starts a new run from the raw and EMA weights (and normalisation statistics)
of an earlier run's train_state.pt, with a fresh optimiser and learning-rate schedule: a
warm restart, e.g. to train longer or with a changed loss weight (``--set``). ``--init
FILE.safetensors`` (or a shipped name, ``--init sdp_default``) starts both from a policy
checkpoint's EMA weights. A field that adds parameters (``model.keypoints``) may be set: the new
ones start from their initialisation and are listed in the log; one that changes or removes
parameters is an error.

All randomness of step s (batch indices, noise levels, noise, augmentation) is drawn from
generators seeded by (seed, s), so a resumed run repeats exactly what an uninterrupted run
does, and DDP ranks draw the same global batch and keep their own slice of it:
``--batch-size`` is the global batch. Under ``torchrun`` the process group uses gloo on
CPU and nccl on GPU.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Sequence

import h5py
import torch
from torch import nn

from sdp_drake.checkpoint_names import shipped_checkpoints
from sdp_drake.typed_config import ConfigError

from .checkpoint import (
    CheckpointError, atomic_write, load_train_state, model_metadata, save_policy, save_train_state, staged_replace,
    train_state_from_policy,
)
from .config import PRESETS, VARIANTS, PolicyConfig, flat_overrides, make_config
from .data import DemoDataset, Normalizer, augment_images, jitter_proprio, load_episodes
from .diffusion import sample_training_sigmas
from .model import SdpModel
from .train_config import RUN_CONFIG_FILE, load_train_config, run_record

POLICY_FILE = "policy.safetensors"
STATE_FILE = "train_state.pt"
LOG_FILE = "log.json"
LOGGED_LOSSES: tuple[str, ...] = ("loss", "sm", "orth", "skill_ce", "balance", "aux", "target")


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``--set SECTION.FIELD=VALUE`` items (JSON values, ``--set optim.lr=1e-4``) checked against
    PolicyConfig's sections and their types, as ``{field: value}``; ConfigError, one line naming the
    item, for an unknown key, a field without its section or a value of the wrong type."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = (part.strip() for part in item.split("=", 1))
        if k in ("variant", "preset"):
            raise ConfigError(f"--set {k}: use --{k}")
        section, _, name = k.rpartition(".")
        nested = {section: {name: _parse_value(v)}} if section else {name: None}
        out |= flat_overrides(nested, f"--set {item}")
    return out


class Ema:
    """Exponential moving average of all floating-point parameters and buffers. With ``warmup``
    the decay of update t (0-based; ``updates`` counts them, a resumed run sets it) is
    min(decay, (1 + t) / (10 + t)) (OptimConfig.ema_warmup), without it ``decay`` from the first."""

    def __init__(self, model: nn.Module, decay: float, warmup: bool = False) -> None:
        self.decay = decay
        self.warmup = warmup
        self.updates = 0
        self.shadow = {k: v.detach().clone() for k, v in model.state_dict().items()}

    def decay_at(self, t: int) -> float:
        """The decay of update ``t`` (0-based)."""
        return min(self.decay, (1 + t) / (10 + t)) if self.warmup else self.decay

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        decay = self.decay_at(self.updates)
        self.updates += 1
        for k, v in model.state_dict().items():
            if v.is_floating_point():
                self.shadow[k].lerp_(v.detach(), 1.0 - decay)
            else:
                self.shadow[k].copy_(v)


def _dist_info() -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    return rank, world


def _step_generator(seed: int, step: int, stream: int) -> torch.Generator:
    return torch.Generator().manual_seed((seed * 1_000_003 + step) * 7 + stream)


def make_optimizer(model: nn.Module, cfg: PolicyConfig) -> torch.optim.Optimizer:
    decay = [p for p in model.parameters() if p.requires_grad and p.dim() >= 2]
    no_decay = [p for p in model.parameters() if p.requires_grad and p.dim() < 2]
    groups = [{"params": decay, "weight_decay": cfg.optim.weight_decay}, {"params": no_decay, "weight_decay": 0.0}]
    return torch.optim.AdamW(groups, lr=cfg.optim.lr, betas=tuple(cfg.optim.betas))


def learning_rate(cfg: PolicyConfig, step: int) -> float:
    """The learning rate of optimiser step `step` (0-based): linear warm-up, then cosine to 0."""
    if step < cfg.optim.lr_warmup_steps:
        return cfg.optim.lr * (step + 1) / cfg.optim.lr_warmup_steps
    if cfg.optim.lr_schedule == "constant":
        return cfg.optim.lr
    span = max(cfg.run.steps - cfg.optim.lr_warmup_steps, 1)
    progress = min((step - cfg.optim.lr_warmup_steps) / span, 1.0)
    return cfg.optim.lr * 0.5 * (1.0 + math.cos(math.pi * progress))


def training_sigmas(cfg: PolicyConfig, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """``n`` noise levels from the config's training distribution (log-normal around
    ``train_sigma_loc``, ln(sigma_data) by default, clipped to [sigma_min, sigma_max])."""
    loc = cfg.optim.train_sigma_loc if cfg.optim.train_sigma_loc is not None else math.log(cfg.model.sigma_data)
    return sample_training_sigmas(n, loc=loc, scale=cfg.optim.train_sigma_scale, sigma_min=cfg.optim.sigma_min,
                                  sigma_max=cfg.optim.sigma_max, generator=generator)


def sample_indices(n: int, batch_size: int, generator: torch.Generator,
                   weights: torch.Tensor | None = None) -> torch.Tensor:
    """The sample indices of one global batch: uniformly (``weights`` None) or in proportion
    to ``weights``; without replacement unless the dataset is smaller than the batch."""
    if weights is None:
        if batch_size <= n:
            return torch.randperm(n, generator=generator)[:batch_size]
        return torch.randint(n, (batch_size,), generator=generator)
    return torch.multinomial(weights, batch_size, replacement=batch_size > n, generator=generator)


def held_out_episodes(n: int, fraction: float, seed: int) -> list[int]:
    """The indices (sorted) of the episodes a run with ``seed`` holds out for validation:
    round(fraction * n) of ``n``, at least 1 and at most n - 1, drawn by a generator of that seed."""
    if fraction <= 0:
        return []
    if n < 2:
        raise ValueError(f"val_fraction {fraction} holds out whole episodes: the data has {n}, at least 2 are needed")
    count = min(max(1, round(fraction * n)), n - 1)
    order = torch.randperm(n, generator=_step_generator(seed, -1, 0))  # "step -1": drawn before training
    return sorted(order[:count].tolist())


def validation_batch(dataset: DemoDataset, cfg: PolicyConfig,
                     seed: int) -> tuple[dict[str, Any], torch.Tensor, torch.Tensor]:
    """The fixed batch the held-out loss is measured on: up to ``cfg.optim.batch_size`` of ``dataset``'s
    samples, their noise levels and noise, drawn once by a generator of ``seed``; no augmentation."""
    g = _step_generator(seed, -1, 1)
    idx = torch.randperm(len(dataset), generator=g)[: cfg.optim.batch_size]
    sigma = training_sigmas(cfg, len(idx), g)
    noise = torch.randn(len(idx), cfg.model.chunk_size, cfg.model.action_dim, generator=g)
    return dataset.batch(idx.tolist()), sigma, noise


@torch.no_grad()
def validation_losses(model: SdpModel, batch: dict[str, Any], sigma: torch.Tensor,
                      noise: torch.Tensor) -> dict[str, float]:
    """``val_loss`` (the training objective) and ``val_sm`` (its diffusion part) of ``model``
    in eval mode on a :func:`validation_batch`."""
    device = next(model.parameters()).device
    batch = {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
    losses = model.eval()(batch, sigma.to(device), noise.to(device))
    return {"val_loss": float(losses["loss"]), "val_sm": float(losses["sm"])}


def _check_tensorboard() -> None:
    """A one-line error now, before anything is written, if TensorBoard logging cannot work."""
    from sdp_drake.errors import CliError

    message = "--tensorboard needs the tensorboard package: pip install 'sdp-drake[tensorboard]'"
    if importlib.util.find_spec("tensorboard") is None:
        raise CliError(message)
    try:
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401
    except ImportError as exc:
        raise CliError(f"{message} ({str(exc).splitlines()[0]})") from None


def _tensorboard_scalars(entry: dict[str, Any]) -> dict[str, float]:
    """A log entry as TensorBoard scalars: each number under its key, the router's usage as the
    fraction of samples per skill (``skill_usage/NAME``)."""
    from sdp_drake.skills import SKILLS

    out = {k: float(v) for k, v in entry.items() if k not in ("step", "skill_usage")}
    usage = entry.get("skill_usage")
    if usage:
        out |= {f"skill_usage/{name}": n / max(sum(usage), 1) for name, n in zip(SKILLS, usage)}
    return out


def initial_model(cfg: PolicyConfig, proprio_dim: int, seed: int = 0,
                  normalizers: dict[str, Normalizer] | None = None) -> SdpModel:
    """The untrained model a run with ``seed`` starts from (e.g. to compare the skill prompts
    before and after training)."""
    torch.manual_seed(seed)
    return SdpModel(cfg, proprio_dim, normalizers)


def train_step(net: nn.Module, model: SdpModel, opt: torch.optim.Optimizer, ema: Ema, dataset: DemoDataset,
               step: int, *, seed: int = 0, weights: torch.Tensor | None = None, rank: int = 0,
               world: int = 1) -> dict[str, torch.Tensor]:
    """Optimiser step ``step`` of :func:`train`: the step's samples, noise levels and noise from
    ``seed`` (this rank's slice of the global batch), its augmentation, forward through ``net``
    (``model`` itself or its DDP wrapper), backward, learning rate, clipping, AdamW and EMA.
    Returns the losses."""
    cfg = model.cfg
    device = next(model.parameters()).device
    local_b = cfg.optim.batch_size // world
    g = _step_generator(seed, step, 0)
    idx = sample_indices(len(dataset), cfg.optim.batch_size, g, weights)
    sigma = training_sigmas(cfg, cfg.optim.batch_size, g)
    noise = torch.randn(cfg.optim.batch_size, cfg.model.chunk_size, cfg.model.action_dim, generator=g)
    sl = slice(rank * local_b, (rank + 1) * local_b)
    batch = dataset.batch(idx[sl].tolist())
    ga = _step_generator(seed, step, 1 + rank)
    for cam in ("static", "wrist"):
        if cfg.data.aug_shift > 0 or cfg.data.aug_color > 0:
            batch[cam] = augment_images(batch[cam], cfg.data.aug_shift, cfg.data.aug_color, ga)
        batch[cam] = batch[cam].to(device)
    batch["proprio"] = jitter_proprio(batch["proprio"], cfg.data.aug_proprio, ga)
    for key in ("proprio", "actions", "skills", "forced_skill", "aux", "target", "target_mask"):
        if key in batch:
            batch[key] = batch[key].to(device)
    losses = net(batch, sigma[sl].to(device), noise[sl].to(device))
    opt.zero_grad(set_to_none=True)
    losses["loss"].backward()
    for group in opt.param_groups:
        group["lr"] = learning_rate(cfg, step)
    if cfg.optim.grad_clip > 0:
        nn.utils.clip_grad_norm_(model.parameters(), cfg.optim.grad_clip)
    opt.step()
    ema.update(model)
    return losses


def train(
    data: Sequence[str | Path],
    out: str | Path,
    *,
    variant: str = "sdp",
    preset: str = "default",
    steps: int | None = None,
    batch_size: int | None = None,
    seed: int | None = None,
    resume: bool = False,
    init: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    fp16_export: bool = False,
    progress: bool = True,
    run_config: dict[str, Any] | None = None,
    tensorboard: bool = False,
    image_cache: bool = True,
) -> dict[str, Any]:
    """Train (or resume) a policy; returns a summary dict.

    ``seed`` (default 0) picks the batches, noise and augmentations of every step, and the
    episodes ``val_fraction`` holds out; a resumed run keeps the seed it was started with (giving
    another one is an error). ``run_config`` (a training config's record) is written to
    ``OUT/config.yaml`` once the data has loaded. ``tensorboard`` also writes the log's entries
    to ``OUT/tensorboard``. ``image_cache`` memory-maps the resized frames from a cache beside
    each data file (:mod:`.image_cache`; the same frames, not held in the process's memory)."""
    rank, world = _dist_info()
    if tensorboard:
        _check_tensorboard()
    out = Path(out)
    state_path = out / STATE_FILE
    if resume and init is not None:
        raise ValueError("--resume continues the run in --out; --init starts a new one: pass one of them")
    base = None
    if resume:
        state = load_train_state(state_path, variant)
        cfg = PolicyConfig.from_dict(state["config"])
        normalizers = {k: Normalizer.from_dict(v) for k, v in state["normalizers"].items()}
        if steps is not None:
            cfg = cfg.updated(steps=steps)
        if batch_size is not None and batch_size != cfg.optim.batch_size:
            raise CheckpointError(f"--batch-size {batch_size} differs from the run's {cfg.optim.batch_size}: cannot resume")
        stored = state.get("seed")  # absent in runs saved before the seed was stored
        if seed is not None and stored is not None and seed != stored:
            raise CheckpointError(f"--seed {seed} differs from the run's {stored}: cannot resume")
        seed = stored if seed is None else seed
    else:
        if state_path.exists():
            raise FileExistsError(f"{out} already holds a training run; pass --resume or choose another --out")
        values = dict(overrides or {})
        if steps is not None:
            values["steps"] = steps
        if batch_size is not None:
            values["batch_size"] = batch_size
        normalizers = None
        state = None
        if init is not None:
            init = Path(init)
            if init.suffix == ".safetensors" or (not init.exists() and str(init) in shipped_checkpoints()):
                base = train_state_from_policy(init, variant)
            else:
                base = load_train_state(init / STATE_FILE if init.is_dir() else init, variant)
            cfg = PolicyConfig.from_dict(base["config"]).updated(**values)
            normalizers = {k: Normalizer.from_dict(v) for k, v in base["normalizers"].items()}
        else:
            cfg = make_config(preset, variant, **values)
    seed = 0 if seed is None else int(seed)
    if cfg.optim.batch_size % world:
        raise ValueError(f"batch size {cfg.optim.batch_size} is not divisible by the {world} DDP processes")

    use_cuda = torch.cuda.is_available() and world >= 1 and os.environ.get("SDP_FORCE_CPU") != "1"
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if use_cuda else "gloo")
    device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if use_cuda else "cpu")

    episodes = load_episodes(data, cfg, image_cache=image_cache)
    held = held_out_episodes(len(episodes), cfg.data.val_fraction, seed)
    dataset = DemoDataset([e for i, e in enumerate(episodes) if i not in held], cfg, normalizers)
    model = initial_model(cfg, dataset.proprio_dim, seed, dataset.normalizers).to(device)
    opt = make_optimizer(model, cfg)
    ema = Ema(model, cfg.optim.ema_decay, cfg.optim.ema_warmup)
    val_model, val_inputs = None, None
    if held and rank == 0:
        # statistics of the training episodes only: the held-out ones are unseen data
        val_inputs = validation_batch(DemoDataset([episodes[i] for i in held], cfg, dataset.normalizers), cfg, seed)
        with torch.random.fork_rng(devices=[]):  # leave the global generator as a run without the split has it
            val_model = SdpModel(cfg, dataset.proprio_dim, dataset.normalizers).to(device)
    start = 0
    log: dict[str, Any] = {"config": cfg.to_dict(), "data": [str(p) for p in data], "world_size": world, "entries": []}
    if base is not None:
        own = model.state_dict()
        new = [k for k in own if k not in base["model"]]
        try:
            if set(base["model"]) - set(own):
                raise RuntimeError(f"parameters not in this model: {sorted(set(base['model']) - set(own))}")
            model.load_state_dict(base["model"], strict=False)
        except RuntimeError as exc:
            raise CheckpointError(f"--init {init}: its weights do not fit this config ({exc})") from None
        # parameters the earlier run lacks (e.g. keypoint tokens added) start from this run's init
        ema.shadow = {k: v.to(device) for k, v in base["ema"].items()} | {k: own[k].detach().clone() for k in new}
        log["init"] = {"from": str(init), "step": int(base["step"]), "new_parameters": new}
    if state is not None:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        ema.shadow = {k: v.to(device) for k, v in state["ema"].items()}
        start = int(state["step"])
        ema.updates = start  # one update per optimiser step: the warm-up goes on where it was
        if (out / LOG_FILE).is_file():
            log = json.loads((out / LOG_FILE).read_text())
            log["entries"] = [e for e in log["entries"] if e["step"] <= start]
    if held:
        log["validation"] = {"episodes": [episodes[i].source for i in held], "fraction": cfg.data.val_fraction}
    out.mkdir(parents=True, exist_ok=True)
    writer = None
    if tensorboard and rank == 0:
        from torch.utils.tensorboard import SummaryWriter

        # purge_step: a resumed run hides the events logged after the checkpoint it resumes from
        writer = SummaryWriter(str(out / "tensorboard"), purge_step=start + 1 if resume else None)
    if run_config is not None and not resume:
        import yaml

        atomic_write(out / RUN_CONFIG_FILE, lambda tmp: tmp.write_text(yaml.safe_dump(run_config, sort_keys=False)))
    net: nn.Module = model
    if world > 1:
        net = nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if use_cuda else None)

    weights = dataset.start_weights(cfg.data.start_weight) if cfg.data.start_weight != 1.0 else None
    usage = torch.zeros(len(model.skills), dtype=torch.long)
    sums: dict[str, float] = {}
    count = 0
    t_last = time.perf_counter()

    def save(step: int) -> None:
        if rank != 0:
            return
        # Both files staged, then renamed back to back: a kill leaves a matching pair.
        with staged_replace(state_path, out / POLICY_FILE) as (state_tmp, policy_tmp):
            save_train_state(
                state_tmp,
                {
                    "model": model.state_dict(),
                    "ema": ema.shadow,
                    "optimizer": opt.state_dict(),
                    "step": step,
                    "seed": seed,
                    "variant": cfg.variant,
                    "config": cfg.to_dict(),
                    "normalizers": {k: v.to_dict() for k, v in model.normalizers.items()},
                    "metadata": model_metadata(model, step),
                },
            )
            save_policy(model, policy_tmp, state_dict=ema.shadow, step=step, fp16=fp16_export)
        atomic_write(out / LOG_FILE, lambda tmp: tmp.write_text(json.dumps(log, indent=1)))

    bar = None
    if progress and rank == 0:
        from tqdm import tqdm

        bar = tqdm(total=cfg.run.steps, initial=start, desc=f"train {cfg.variant}", dynamic_ncols=True)
    model.train()
    for step in range(start, cfg.run.steps):
        losses = train_step(net, model, opt, ema, dataset, step, seed=seed, weights=weights, rank=rank, world=world)
        loss_value = float(losses["loss"].detach())
        if not math.isfinite(loss_value):
            raise FloatingPointError(f"loss became {loss_value} at step {step + 1}")
        for k, v in losses.items():
            if k != "skill_index":
                sums[k] = sums.get(k, 0.0) + float(v.detach())
        if "skill_index" in losses:
            usage += torch.bincount(losses["skill_index"].cpu(), minlength=len(model.skills))
        count += 1
        done = step + 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{loss_value:.4f}")
        if done % cfg.run.log_every == 0 or done == cfg.run.steps:
            stats = torch.tensor([sums.get(k, 0.0) for k in LOGGED_LOSSES] + usage.tolist(), dtype=torch.float64)
            if world > 1:
                torch.distributed.all_reduce(stats)
                stats[: len(LOGGED_LOSSES)] /= world
            now = time.perf_counter()
            entry = {
                "step": done,
                "loss": stats[0].item() / count,
                "sm": stats[1].item() / count,
                "samples_per_s": count * cfg.optim.batch_size / max(now - t_last, 1e-9),
                "lr": learning_rate(cfg, step),
            }
            for i, k in enumerate(LOGGED_LOSSES[2:], 2):
                if k in sums:
                    entry[k] = stats[i].item() / count
            if "orth" in sums:
                entry["skill_usage"] = [int(x) for x in stats[len(LOGGED_LOSSES):].tolist()]
            if val_model is not None and val_inputs is not None:
                val_model.load_state_dict(ema.shadow)
                entry |= validation_losses(val_model, *val_inputs)
            log["entries"].append(entry)
            if writer is not None:
                for tag, value in _tensorboard_scalars(entry).items():
                    writer.add_scalar(tag, value, done)
                writer.flush()
            sums, count, t_last = {}, 0, now
            usage.zero_()
        if done % cfg.run.checkpoint_every == 0 or done == cfg.run.steps:
            save(done)
    if bar is not None:
        bar.close()
    if writer is not None:
        writer.close()
    if start >= cfg.run.steps and rank == 0:
        save(start)  # nothing left to do; make sure the outputs exist
    if world > 1:
        torch.distributed.barrier()
    return {"out": str(out), "steps": cfg.run.steps, "start": start, "world_size": world}


def register(subparsers: Any) -> None:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "train", help="train a policy on HDF5 demonstrations", description=__doc__.splitlines()[0]
    )
    p.add_argument("--config", type=Path, default=None, metavar="YAML",
                   help="a training config (configs/train/NAME.yaml): data, variant, preset, steps, seed and "
                   "policy fields; KEY=VALUE arguments after it override its entries (steps=200, policy.optim.lr=1e-4)")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="with --config: override a config entry")
    p.add_argument("--data", nargs="+", default=None, metavar="FILE", help="HDF5 files (LIBERO layout)")
    p.add_argument("--variant", choices=VARIANTS, default=None, help="default sdp")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--steps", type=int, help="total optimiser steps (default: the preset's)")
    p.add_argument("--preset", choices=PRESETS, default=None, help="default: default")
    p.add_argument("--resume", action="store_true", help="continue the run saved in --out")
    p.add_argument("--init", metavar="RUN", help="start from the weights of an earlier run (its directory or "
                   "train_state.pt, or a policy .safetensors or shipped name such as sdp_default) with a fresh "
                   "optimiser and schedule; --set may change loss weights")
    p.add_argument("--batch-size", type=int, help="global batch size (split across DDP processes)")
    p.add_argument("--seed", type=int, default=None, help="default 0; a resumed run keeps its own")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config field, SECTION.FIELD=VALUE (JSON value; optim.lr=1e-4)")
    p.add_argument("--aux-blocks", action="store_true",
                   help="also regress every block's recorded (x, y) from the image tokens (aux_state_columns; needs drake)")
    p.add_argument("--instructed-target", action="store_true",
                   help="with --aux-blocks: also regress the (x, y) of the blocks the instruction names and condition "
                   "the denoiser on them (target_blocks)")
    p.add_argument("--target-yaw", action="store_true",
                   help="with --instructed-target: each named block's target also carries its yaw as "
                   "(cos 4 yaw, sin 4 yaw) (target_yaw_columns)")
    p.add_argument("--fp16-export", action="store_true", help="store policy.safetensors in float16")
    p.add_argument("--tensorboard", action="store_true",
                   help="also log to OUT/tensorboard (pip install 'sdp-drake[tensorboard]'; with --config: or "
                   "its tensorboard: true)")
    p.add_argument("--no-image-cache", action="store_true",
                   help="hold the resized frames in memory instead of memory-mapping them from a cache beside each "
                   "data file (FILE.hdf5.cache/; with --config: image_cache=false)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads (default: torch's; use 1 per run when runs share the cores)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=run)


def _run_config(args: argparse.Namespace) -> int:
    """``sdp-drake train --config FILE [KEY=VALUE ...] --out DIR [--resume]``."""
    import yaml

    from sdp_drake.errors import CliError

    flags = {"--data": args.data, "--variant": args.variant, "--preset": args.preset, "--steps": args.steps,
             "--seed": args.seed, "--batch-size": args.batch_size, "--init": args.init, "--threads": args.threads,
             "--set": args.set or None, "--aux-blocks": args.aux_blocks or None,
             "--instructed-target": args.instructed_target or None, "--target-yaw": args.target_yaw or None,
             "--fp16-export": args.fp16_export or None, "--no-image-cache": args.no_image_cache or None}
    given = [k for k, v in flags.items() if v is not None]
    if given:
        raise CliError(f"--config sets {', '.join(given)} itself: override its entries as KEY=VALUE instead")
    cfg, raw = load_train_config(args.config, args.overrides)
    out = Path(args.out)
    record = out / RUN_CONFIG_FILE
    saved = (out / STATE_FILE).exists()
    if args.resume or (record.is_file() and not saved):
        if not record.is_file():
            raise CliError(f"--resume: {out} holds no {RUN_CONFIG_FILE} (not a run of a training config)")
        stored = yaml.safe_load(record.read_text()).get("resolved", {})
        if stored != raw:
            key = _first_difference(stored, raw)
            what = "a resumed run keeps its config" if args.resume else "it holds the start of another run"
            raise CliError(f"{'--resume: ' if args.resume else ''}{key} differs from the run's config in {record}: {what}")
    elif record.exists() or saved:
        raise FileExistsError(f"{out} already holds a training run; pass --resume or choose another --out")
    # A run stopped before its first checkpoint saved nothing to go on from: it starts again.
    resume = args.resume and saved
    files = cfg.data_files()
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    summary = train(training_files(files, not args.no_progress), out, variant=cfg.variant, preset=cfg.preset,
                    steps=cfg.steps, seed=cfg.seed,
                    resume=resume, overrides=cfg.policy_overrides(files), fp16_export=cfg.fp16_export,
                    progress=not args.no_progress, run_config=run_record(args.config, raw, args.overrides, files),
                    tensorboard=cfg.tensorboard or args.tensorboard, image_cache=cfg.image_cache)
    if int(os.environ.get("RANK", "0")) == 0:
        print(json.dumps(summary))
    return 0


def training_files(files: list[Path], progress: bool = True) -> list[Path]:
    """``files``, each checked readable (one line naming a truncated one), with every state file
    (``collect --images none``) replaced by its frames, rendered first where missing."""
    from sdp_drake.demos import check_readable
    from sdp_drake.state_files import is_state_file

    for path in files:
        check_readable(path)
    if not any(is_state_file(p) for p in files):
        return list(files)
    from sdp_drake.systems.render import with_frames  # imported here: sdp_drake.policy stays free of Drake

    return with_frames(list(files), workers=max(1, min(2, os.cpu_count() or 1)), progress=progress)


def _first_difference(a: Any, b: Any, prefix: str = "") -> str:
    """The dotted key of the first entry where nested mappings ``a`` and ``b`` differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if a.get(k) != b.get(k):
                return _first_difference(a.get(k), b.get(k), f"{prefix}{k}.")
    return prefix.rstrip(".") or "the config"


def run(args: argparse.Namespace) -> int:
    from sdp_drake.errors import CliError

    if args.config is not None:
        return _run_config(args)
    if args.overrides:
        raise CliError(f"KEY=VALUE overrides ({args.overrides[0]}) need --config; without one use --set KEY=VALUE")
    if not args.data:
        raise CliError("give --config FILE, or --data FILE...")
    args.variant = args.variant or "sdp"
    args.preset = args.preset or "default"
    for f in args.data:
        if not Path(f).is_file():
            raise FileNotFoundError(f"dataset file {f} does not exist")
        if not h5py.is_hdf5(f):
            raise CliError(f"dataset file {f} is not an HDF5 file")
    if args.steps is not None and args.steps < 0:
        raise CliError("--steps must be >= 0")
    if args.resume and (args.set or args.aux_blocks or args.instructed_target or args.target_yaw):
        raise CliError("--set, --aux-blocks, --instructed-target and --target-yaw cannot change a run being resumed")
    if args.instructed_target and not args.aux_blocks:
        raise CliError("--instructed-target reads the blocks' positions that --aux-blocks loads: pass both")
    if args.target_yaw and not args.instructed_target:
        raise CliError("--target-yaw adds the yaw to the instructed target: pass --instructed-target too")
    if args.threads is not None:
        if args.threads < 1:
            raise CliError(f"--threads must be >= 1, got {args.threads}")
        # Two runs side by side on 2 cores, each with torch's default of 2 threads, measured
        # 23 samples/s each against 50-60 with one thread each.
        torch.set_num_threads(args.threads)
    overrides = parse_overrides(args.set)
    if args.aux_blocks:  # the columns the data files record (no Drake here)
        from sdp_drake.policy.train_config import block_columns, block_overrides

        overrides |= block_overrides(block_columns([Path(p) for p in args.data]), args.instructed_target,
                                     args.target_yaw)
    summary = train(
        training_files([Path(p) for p in args.data], not args.no_progress),
        args.out,
        variant=args.variant,
        preset=args.preset,
        steps=args.steps,
        batch_size=args.batch_size,
        seed=args.seed,
        resume=args.resume,
        init=args.init,
        overrides=overrides,
        fp16_export=args.fp16_export,
        progress=not args.no_progress,
        tensorboard=args.tensorboard,
        image_cache=not args.no_image_cache,
    )
    if int(os.environ.get("RANK", "0")) == 0:
        print(json.dumps(summary))
    return 0
