"""Trainer and the ``sdp-drake train`` subcommand.

Output directory layout::

    OUT/policy.safetensors   EMA weights + metadata (what inference loads)
    OUT/train_state.pt       raw + EMA weights, optimiser, step (for --resume)
    OUT/log.json             config, and per log interval: losses, router skill usage, samples/s
                             (and val_loss with a held-out split, ``val_fraction``)
    OUT/config.yaml          a training config's run: the resolved config (what --resume compares)
    OUT/tensorboard/         the same per-interval numbers as TensorBoard events (``--tensorboard``)

A run is one training config (:class:`.train_config.TrainConfig`, wrapped in a
:class:`.train_config.TrainJob`): ``--config FILE`` reads it, ``--data FILE... [--variant V]``
builds it from the files, and ``KEY=VALUE`` overrides its entries in both (``steps=200``,
``preset=tiny``, ``seed=3``, ``policy.optim.lr=1e-4``). :func:`train` runs it in four steps:
:func:`resolve_run` (data, resume, init), :func:`build_run` (data set, model, optimiser),
:func:`train_loop` and :func:`save_run`.

``init=RUN`` starts a new run from the raw and EMA weights (and normalisation statistics) of an
earlier run's train_state.pt, with a fresh optimiser and learning-rate schedule: a warm restart,
e.g. to train longer or with a changed loss weight (``policy.optim.FIELD=VALUE``).
``init=FILE.safetensors`` (or a shipped name, ``init=sdp_default``) starts both from a policy
checkpoint's EMA weights. A field that adds parameters (``model.keypoints``) may be set: the new
ones start from their initialisation and are listed in the log; one that changes or removes
parameters is an error.

All randomness of step s (batch indices, noise levels, noise, augmentation) is drawn from
generators seeded by (seed, s), so a resumed run repeats exactly what an uninterrupted run
does, and DDP ranks draw the same global batch and keep their own slice of it:
``policy.optim.batch_size`` is the global batch. Under ``torchrun`` the process group uses gloo
on CPU and nccl on GPU.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from sdp_drake.checkpoint_names import shipped_checkpoints
from sdp_drake.demos import check_readable
from sdp_drake.errors import CliError
from sdp_drake.skills import SKILLS
from sdp_drake.state_files import is_state_file

from .checkpoint import (
    CheckpointError,
    atomic_write,
    load_train_state,
    model_metadata,
    save_policy,
    save_train_state,
    staged_replace,
    train_state_from_policy,
)
from .config import FIELD_SECTIONS, VARIANTS, PolicyConfig, make_config
from .data import DemoDataset, Normalizer, augment_images, jitter_proprio, load_episodes
from .diffusion import sample_training_sigmas
from .model import SdpModel
from .train_config import RUN_CONFIG_FILE, TrainJob

POLICY_FILE = "policy.safetensors"
STATE_FILE = "train_state.pt"
LOG_FILE = "log.json"
LOGGED_LOSSES: tuple[str, ...] = ("loss", "sm", "orth", "skill_ce", "balance", "aux", "target")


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


def trained_episodes(n: int, held: list[int], fraction: float, seed: int) -> list[int]:
    """The indices (sorted) of the episodes a run trains on: of the ``n`` less the ``held`` ones,
    all, or round(fraction * their number) (at least 1) drawn by a generator of ``seed``. The
    held-out split is drawn first, so runs of one seed at any fraction validate on the same episodes."""
    excluded = set(held)
    rest = [i for i in range(n) if i not in excluded]
    if fraction >= 1.0:
        return rest
    order = torch.randperm(len(rest), generator=_step_generator(seed, -1, 2))  # drawn before training
    return sorted(rest[i] for i in order[: max(1, round(fraction * len(rest)))].tolist())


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
    message = "--tensorboard needs the tensorboard package: pip install 'sdp-drake[tensorboard]'"
    if importlib.util.find_spec("tensorboard") is None:
        raise CliError(message)
    try:
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401  # lazy: optional dependency
    except ImportError as exc:
        raise CliError(f"{message} ({str(exc).splitlines()[0]})") from None


def _tensorboard_scalars(entry: dict[str, Any]) -> dict[str, float]:
    """A log entry as TensorBoard scalars: each number under its key, the router's usage as the
    fraction of samples per skill (``skill_usage/NAME``)."""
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
    with torch.autocast(device.type, dtype=torch.bfloat16, enabled=cfg.optim.autocast == "bf16"):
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


# ---------------------------------------------------------------------- the run, step by step
@dataclass
class Plan:
    """What a run starts from (:func:`resolve_run`): its policy config, seed and data, and the
    state it resumes (``state``) or the weights it starts from (``base``, with ``init``)."""

    job: TrainJob
    cfg: PolicyConfig
    seed: int
    files: list[Path]  # the data files the config names
    data: list[Path]  # what trains: the files, state files replaced by their rendered frames
    resume: bool = False
    state: dict[str, Any] | None = None
    base: dict[str, Any] | None = None
    normalizers: dict[str, Normalizer] | None = None


@dataclass
class Run:
    """A run being trained (:func:`build_run`): model, optimiser, EMA, data, log and processes."""

    plan: Plan
    out: Path
    model: SdpModel
    opt: torch.optim.Optimizer
    ema: Ema
    dataset: DemoDataset
    log: dict[str, Any]
    rank: int = 0
    world: int = 1
    start: int = 0  # the step it begins at (a resumed run's saved step)
    net: nn.Module | None = None  # the model, or its DDP wrapper
    weights: torch.Tensor | None = None  # per-sample draw weights (data.start_weight)
    validation: tuple[SdpModel, tuple[dict[str, Any], torch.Tensor, torch.Tensor]] | None = None
    writer: Any = None  # TensorBoard's SummaryWriter on rank 0 with --tensorboard
    fp16_export: bool = False


def train(job: TrainJob, out: str | Path, *, resume: bool = False, progress: bool = True,
          tensorboard: bool = False) -> dict[str, Any]:
    """Train (or resume, ``resume``) the run of ``job`` in ``out``; returns a summary dict.

    The config's ``seed`` (default 0) picks the batches, noise and augmentations of every step,
    and the episodes ``val_fraction`` holds out. A resumed run keeps its seed and policy config:
    a value the job gives (seed, preset, a policy field) must be the run's, and only ``steps`` may
    change. A config file's run writes ``OUT/config.yaml`` once the data has loaded and resumes
    only with the same config. ``tensorboard`` (or the config's) also writes the log's entries to
    ``OUT/tensorboard``. The config's ``image_cache`` memory-maps the resized frames from a cache
    beside each data file (:mod:`.image_cache`; the same frames, not held in the process's memory)."""
    tensorboard = tensorboard or job.config.tensorboard
    if tensorboard:
        _check_tensorboard()
    out = Path(out)
    plan = resolve_run(job, out, resume, progress)
    run = build_run(plan, out)
    out.mkdir(parents=True, exist_ok=True)
    if tensorboard and run.rank == 0:
        from torch.utils.tensorboard import SummaryWriter  # lazy: optional dependency

        # purge_step: a resumed run hides the events logged after the checkpoint it resumes from
        run.writer = SummaryWriter(str(out / "tensorboard"), purge_step=run.start + 1 if plan.resume else None)
    record = job.record(plan.files)
    if record is not None and not plan.resume:
        import yaml

        atomic_write(out / RUN_CONFIG_FILE, lambda tmp: tmp.write_text(yaml.safe_dump(record, sort_keys=False)))
    run.net = run.model
    if run.world > 1:
        device = next(run.model.parameters()).device
        run.net = nn.parallel.DistributedDataParallel(run.model, device_ids=[device.index] if device.type == "cuda" else None)
    train_loop(run, progress)
    if run.start >= plan.cfg.run.steps and run.rank == 0:
        save_run(run, run.start)  # nothing left to do; make sure the outputs exist
    if run.world > 1:
        torch.distributed.barrier()
    return {"out": str(out), "steps": plan.cfg.run.steps, "start": run.start, "world_size": run.world}


def resolve_run(job: TrainJob, out: Path, resume: bool, progress: bool = True) -> Plan:
    """Step 1 of :func:`train`: ``job`` checked against what ``out`` holds, its data files (state
    files rendered), the torch threads, and the policy config it starts or resumes."""
    resume = _check_record(job, out, resume)
    cfg = job.config
    files = cfg.data_files()
    if cfg.threads is not None:
        # Two runs side by side on 2 cores, each with torch's default of 2 threads, measured
        # 23 samples/s each against 50-60 with one thread each.
        torch.set_num_threads(cfg.threads)
    values = cfg.policy_overrides(files)  # the policy fields given, block columns included
    data = training_files(files, progress)
    plan = (_resumed_plan if resume else _started_plan)(job, out, values, files, data)
    world = _dist_info()[1]
    if plan.cfg.optim.batch_size % world:
        raise ValueError(f"batch size {plan.cfg.optim.batch_size} is not divisible by the {world} DDP processes")
    return plan


def _check_record(job: TrainJob, out: Path, resume: bool) -> bool:
    """Whether the run resumes: a config file's run only with the config ``OUT/config.yaml`` holds
    (a run stopped before its first checkpoint saved nothing to go on from: it starts again)."""
    saved = (out / STATE_FILE).exists()
    if job.config_file is None:
        return resume  # the --data form keeps no record: train_state.pt holds what it resumes
    import yaml

    record = out / RUN_CONFIG_FILE
    if resume or (record.is_file() and not saved):
        if not record.is_file():
            raise CliError(f"--resume: {out} holds no {RUN_CONFIG_FILE} (not a run of a training config)")
        # a config's description is prose about the run, not part of it: editing it keeps the run
        stored, given = ({k: v for k, v in d.items() if k != "description"}
                         for d in (yaml.safe_load(record.read_text()).get("resolved", {}), job.raw))
        if stored != given:
            key = _first_difference(stored, given)
            what = "a resumed run keeps its config" if resume else "it holds the start of another run"
            raise CliError(f"{'--resume: ' if resume else ''}{key} differs from the run's config in {record}: {what}")
    elif record.exists() or saved:
        raise FileExistsError(f"{out} already holds a training run; pass --resume or choose another --out")
    return resume and saved


def _resumed_plan(train_job: TrainJob, out: Path, values: dict[str, Any], files: list[Path],
                 data: list[Path]) -> Plan:
    """The config, seed and state of the run saved in ``out``: the job may extend its ``steps``;
    any other value it gives must be the run's."""
    job = train_job.config
    if job.init is not None:
        started = (json.loads((out / LOG_FILE).read_text()) if (out / LOG_FILE).is_file() else {}).get("init", {})
        if started.get("from") != str(Path(job.init)):
            raise ValueError("--resume continues the run in --out; init starts a new one: pass one of them")
    state = load_train_state(out / STATE_FILE, job.variant)
    cfg = PolicyConfig.from_dict(state["config"])
    if job.steps is not None:
        cfg = cfg.updated(steps=job.steps)
    if "preset" in train_job.raw and job.preset != cfg.preset:
        raise CheckpointError(f"preset={job.preset} differs from the run's {cfg.preset}: cannot resume")
    for name, value in values.items():
        section = FIELD_SECTIONS[name]
        if getattr(getattr(cfg, section), name) != value:
            raise CheckpointError(f"policy.{section}.{name}={value} differs from the run's "
                                  f"{getattr(getattr(cfg, section), name)}: cannot resume")
    stored = state.get("seed")  # absent in runs saved before the seed was stored
    if "seed" in train_job.raw and stored is not None and job.seed != stored:
        raise CheckpointError(f"seed={job.seed} differs from the run's {stored}: cannot resume")
    return Plan(train_job, cfg, int(stored if stored is not None else job.seed), files, data, resume=True,
                state=state, normalizers={k: Normalizer.from_dict(v) for k, v in state["normalizers"].items()})


def _started_plan(train_job: TrainJob, out: Path, values: dict[str, Any], files: list[Path],
                  data: list[Path]) -> Plan:
    """The config of a new run: the preset's with the job's values, or with ``init`` the earlier
    run's (and its weights and statistics)."""
    job = train_job.config
    if (out / STATE_FILE).exists():
        raise FileExistsError(f"{out} already holds a training run; pass --resume or choose another --out")
    values = dict(values)
    if job.steps is not None:
        values["steps"] = job.steps
    if job.init is None:
        return Plan(train_job, make_config(job.preset, job.variant, **values), int(job.seed), files, data)
    init = Path(job.init)
    if init.suffix == ".safetensors" or (not init.exists() and str(init) in shipped_checkpoints()):
        base = train_state_from_policy(init, job.variant)
    else:
        base = load_train_state(init / STATE_FILE if init.is_dir() else init, job.variant)
    cfg = PolicyConfig.from_dict(base["config"]).updated(**values)
    return Plan(train_job, cfg, int(job.seed), files, data, base=base,
                normalizers={k: Normalizer.from_dict(v) for k, v in base["normalizers"].items()})


def build_run(plan: Plan, out: Path) -> Run:
    """Step 2 of :func:`train`: the process group, the data set (and the held-out episodes),
    the model from the seed, its optimiser and EMA, and the weights of ``init`` or the resumed state."""
    cfg, seed = plan.cfg, plan.seed
    rank, world = _dist_info()
    use_cuda = torch.cuda.is_available() and world >= 1 and os.environ.get("SDP_FORCE_CPU") != "1"
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if use_cuda else "gloo")
    device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if use_cuda else "cpu")

    episodes = load_episodes(plan.data, cfg, image_cache=plan.job.config.image_cache)
    held = held_out_episodes(len(episodes), cfg.data.val_fraction, seed)
    kept = trained_episodes(len(episodes), held, cfg.data.train_fraction, seed)
    dataset = DemoDataset([episodes[i] for i in kept], cfg, plan.normalizers)
    model = initial_model(cfg, dataset.proprio_dim, seed, dataset.normalizers).to(device)
    run = Run(plan, out, model, make_optimizer(model, cfg), Ema(model, cfg.optim.ema_decay, cfg.optim.ema_warmup),
              dataset, {"config": cfg.to_dict(), "data": [str(p) for p in plan.data], "world_size": world,
                        "entries": []}, rank, world, fp16_export=plan.job.config.fp16_export)
    if held and rank == 0:
        # statistics of the training episodes only: the held-out ones are unseen data
        inputs = validation_batch(DemoDataset([episodes[i] for i in held], cfg, dataset.normalizers), cfg, seed)
        with torch.random.fork_rng(devices=[]):  # leave the global generator as a run without the split has it
            run.validation = SdpModel(cfg, dataset.proprio_dim, dataset.normalizers).to(device), inputs
    if plan.base is not None:
        _load_init(run, device)
    if plan.state is not None:
        _load_state(run, device)
    if held:
        run.log["validation"] = {"episodes": [episodes[i].source for i in held], "fraction": cfg.data.val_fraction}
    if dataset.left_out:
        run.log["forced_skill_chunks"] = {"left_out": dataset.left_out, "samples": len(dataset)}
    if cfg.data.train_fraction < 1.0:
        run.log["train_fraction"] = {"fraction": cfg.data.train_fraction, "episodes": len(kept),
                                     "of": len(episodes) - len(held)}
    run.weights = dataset.start_weights(cfg.data.start_weight) if cfg.data.start_weight != 1.0 else None
    return run


def _load_init(run: Run, device: torch.device) -> None:
    """``init``'s weights into ``run``'s model and EMA; parameters it lacks keep this run's init."""
    base, model = run.plan.base, run.model
    assert base is not None
    init = Path(run.plan.job.config.init or "")
    own = model.state_dict()
    new = [k for k in own if k not in base["model"]]
    try:
        if set(base["model"]) - set(own):
            raise RuntimeError(f"parameters not in this model: {sorted(set(base['model']) - set(own))}")
        model.load_state_dict(base["model"], strict=False)
    except RuntimeError as exc:
        raise CheckpointError(f"init={init}: its weights do not fit this config ({exc})") from None
    # parameters the earlier run lacks (e.g. keypoint tokens added) start from this run's init
    run.ema.shadow = {k: v.to(device) for k, v in base["ema"].items()} | {k: own[k].detach().clone() for k in new}
    run.log["init"] = {"from": str(init), "step": int(base["step"]), "new_parameters": new}


def _load_state(run: Run, device: torch.device) -> None:
    """The resumed state into ``run``: weights, optimiser, EMA, step and the log up to that step."""
    state = run.plan.state
    assert state is not None
    run.model.load_state_dict(state["model"])
    run.opt.load_state_dict(state["optimizer"])
    run.ema.shadow = {k: v.to(device) for k, v in state["ema"].items()}
    run.start = int(state["step"])
    run.ema.updates = run.start  # one update per optimiser step: the warm-up goes on where it was
    if (run.out / LOG_FILE).is_file():
        run.log = json.loads((run.out / LOG_FILE).read_text())
        run.log["entries"] = [e for e in run.log["entries"] if e["step"] <= run.start]


def train_loop(run: Run, progress: bool = True) -> None:
    """Step 3 of :func:`train`: the optimiser steps from ``run.start``, a log entry every
    ``log_every`` and a checkpoint every ``checkpoint_every`` steps (and at the last)."""
    cfg, model = run.plan.cfg, run.model
    usage = torch.zeros(len(model.skills), dtype=torch.long)
    sums: dict[str, float] = {}
    count = 0
    t_last = time.perf_counter()
    bar = None
    if progress and run.rank == 0:
        from tqdm import tqdm

        bar = tqdm(total=cfg.run.steps, initial=run.start, desc=f"train {cfg.variant}", dynamic_ncols=True)
    model.train()
    for step in range(run.start, cfg.run.steps):
        losses = train_step(run.net if run.net is not None else model, model, run.opt, run.ema, run.dataset, step, seed=run.plan.seed,
                            weights=run.weights, rank=run.rank, world=run.world)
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
            now = time.perf_counter()
            _log_interval(run, step, sums, usage, count, now - t_last)
            sums, count, t_last = {}, 0, now
            usage.zero_()
        if done % cfg.run.checkpoint_every == 0 or done == cfg.run.steps:
            save_run(run, done)
    if bar is not None:
        bar.close()
    if run.writer is not None:
        run.writer.close()


def _log_interval(run: Run, step: int, sums: dict[str, float], usage: torch.Tensor, count: int,
                  seconds: float) -> None:
    """The log entry of the ``count`` steps up to ``step`` (their mean losses over the ranks,
    the router's usage, samples/s, and the held-out loss), appended and sent to TensorBoard."""
    cfg = run.plan.cfg
    stats = torch.tensor([sums.get(k, 0.0) for k in LOGGED_LOSSES] + usage.tolist(), dtype=torch.float64)
    if run.world > 1:
        torch.distributed.all_reduce(stats)
        stats[: len(LOGGED_LOSSES)] /= run.world
    done = step + 1
    entry = {
        "step": done,
        "loss": stats[0].item() / count,
        "sm": stats[1].item() / count,
        "samples_per_s": count * cfg.optim.batch_size / max(seconds, 1e-9),
        "lr": learning_rate(cfg, step),
    }
    for i, k in enumerate(LOGGED_LOSSES[2:], 2):
        if k in sums:
            entry[k] = stats[i].item() / count
    if "orth" in sums:
        entry["skill_usage"] = [int(x) for x in stats[len(LOGGED_LOSSES):].tolist()]
    if run.validation is not None:
        val_model, val_inputs = run.validation
        val_model.load_state_dict(run.ema.shadow)
        entry |= validation_losses(val_model, *val_inputs)
    run.log["entries"].append(entry)
    if run.writer is not None:
        for tag, value in _tensorboard_scalars(entry).items():
            run.writer.add_scalar(tag, value, done)
        run.writer.flush()


def save_run(run: Run, step: int) -> None:
    """Step 4 of :func:`train` (rank 0): train_state.pt, policy.safetensors and log.json at ``step``."""
    if run.rank != 0:
        return
    out, model, ema, cfg = run.out, run.model, run.ema, run.plan.cfg
    # Both files staged, then renamed back to back: a kill leaves a matching pair.
    with staged_replace(out / STATE_FILE, out / POLICY_FILE) as (state_tmp, policy_tmp):
        save_train_state(
            state_tmp,
            {
                "model": model.state_dict(),
                "ema": ema.shadow,
                "optimizer": run.opt.state_dict(),
                "step": step,
                "seed": run.plan.seed,
                "variant": cfg.variant,
                "config": cfg.to_dict(),
                "normalizers": {k: v.to_dict() for k, v in model.normalizers.items()},
                "metadata": model_metadata(model, step),
            },
        )
        save_policy(model, policy_tmp, state_dict=ema.shadow, step=step, fp16=run.fp16_export)
    atomic_write(out / LOG_FILE, lambda tmp: tmp.write_text(json.dumps(run.log, indent=1)))


# ---------------------------------------------------------------------- the subcommand
EPILOG = """\
KEY=VALUE sets any entry of the training config (configs/train/*.yaml; YAML values), e.g.
  steps=200 preset=tiny seed=3 threads=1 fp16_export=true image_cache=false
  init=RUN (an earlier run, a policy .safetensors or a shipped name such as sdp_default)
  data.aux_blocks=true data.instructed_target=true data.target_yaw=true
  policy.optim.batch_size=32 policy.optim.lr=1e-4 policy.run.checkpoint_every=500
A resumed run keeps its config: with --config the same one; with --data steps may grow.
"""


def register(subparsers: Any) -> None:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "train",
        description="Train a policy: one training config, read from --config or built from --data,\n"
        "with KEY=VALUE overriding its entries.",
        usage="%(prog)s (--config YAML | --data FILE [FILE ...] [--variant V]) --out DIR [options] [KEY=VALUE ...]",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = p.add_argument_group("what to train (one training config)")
    what.add_argument("--config", type=Path, default=None, metavar="YAML",
                      help="a training config, configs/train/NAME.yaml")
    what.add_argument("--data", nargs="+", default=None, metavar="FILE",
                      help="or: HDF5 files (LIBERO layout), the config's data.files")
    what.add_argument("--variant", choices=VARIANTS, default=None, help="with --data (default sdp)")
    what.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="override a config entry (below)")
    where = p.add_argument_group("where")
    where.add_argument("--out", required=True, metavar="DIR", help="the run folder")
    where.add_argument("--resume", action="store_true", help="continue the run saved in --out")
    shown = p.add_argument_group("what it shows")
    shown.add_argument("--tensorboard", action="store_true",
                       help="also log to OUT/tensorboard (pip install 'sdp-drake[tensorboard]')")
    shown.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``sdp-drake train``: the job of the arguments, run by :func:`train`."""
    if args.config is not None:
        given = [k for k, v in (("--data", args.data), ("--variant", args.variant)) if v is not None]
        if given:
            raise CliError(f"--config sets {', '.join(given)} itself: override its entries as KEY=VALUE instead")
        job = TrainJob.from_file(args.config, args.overrides)
    elif args.data:
        # --data takes the words after it: a KEY=VALUE among them (no such file) is an override
        late = [a for a in args.data if "=" in a and not Path(a).exists()]
        files = [a for a in args.data if a not in late]
        if not files:
            raise CliError("--data names no files")
        job = TrainJob.from_data(files, args.variant, [*late, *args.overrides])
    else:
        raise CliError("give --config FILE, or --data FILE...")
    summary = train(job, args.out, resume=args.resume, progress=not args.no_progress, tensorboard=args.tensorboard)
    if int(os.environ.get("RANK", "0")) == 0:
        print(json.dumps(summary))
    return 0


def training_files(files: list[Path], progress: bool = True) -> list[Path]:
    """``files``, each checked readable (one line naming a truncated one), with every state file
    (``collect --images none``) replaced by its frames, rendered first where missing."""
    for path in files:
        check_readable(path)
    if not any(is_state_file(p) for p in files):
        return list(files)
    from sdp_drake.systems.render import with_frames  # lazy: keeps sdp_drake.policy free of Drake

    return with_frames(list(files), workers=max(1, min(2, os.cpu_count() or 1)), progress=progress)


def _first_difference(a: Any, b: Any, prefix: str = "") -> str:
    """The dotted key of the first entry where nested mappings ``a`` and ``b`` differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if a.get(k) != b.get(k):
                return _first_difference(a.get(k), b.get(k), f"{prefix}{k}.")
    return prefix.rstrip(".") or "the config"
