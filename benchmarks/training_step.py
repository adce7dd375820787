"""Where a training step of a training config's model spends its time, and what the levers
within reach on a CPU do to it.

    python benchmarks/training_step.py [--config configs/train/sdp.yaml] [--data FILE ...]
                                       [--steps 6] [--rounds 3] [--compile] [--ddp-steps 40]

In one process, on batches of the config's size from ``--data`` (default: two of the
candidate's files), with the config's model and threads:

- ``shares``: the torch profiler's self CPU time of three steps of ``train_step``, as training
  runs them (gather, augmentation, forward, backward, clipping, AdamW, EMA), by kind of
  operator: convolutions, matrix products, attention, normalisation, activations, the
  optimiser's and the EMA's element-wise updates, the rest;
- ``samples_per_s`` per setting, timed in interleaved rounds so that a change in the machine's
  load falls on every setting: ``eager`` (what ``sdp-drake train`` does), ``channels_last``
  (the image encoder's weights in NHWC, oneDNN's preferred layout, in which the frames already
  arrive), ``bf16`` (the forward pass under ``torch.autocast`` in bfloat16, as
  ``policy.optim.autocast: bf16`` trains) and, with
  ``--compile``, ``compile`` (``torch.compile`` of the vision-language model and the DiT, the
  parts that see only tensors; the compile is the first step, reported apart as ``compile_s``).

``--ddp-steps N`` also trains the config ``N`` steps as ``sdp-drake train`` does, once as one
process with the config's threads and once under ``torchrun`` as two processes of one thread
each (DDP, gloo), and reports the samples/s of each run's ``log.json`` after its first entry.
The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_DATA = ["data/sdp/demos/pick_block.hdf5", "data/sdp/demos/stack_blocks.hdf5"]
KINDS = {  # operator-name fragments -> kind; the first that matches counts
    "conv": ("convolution", "conv2d"),
    "matmul": ("::mm", "addmm", "bmm", "linear", "matmul"),
    "attention": ("attention",),
    "norm": ("norm",),
    "activation": ("silu", "gelu", "softmax", "sigmoid"),
    "optimiser": ("adamw", "lerp", "addcdiv", "addcmul", "sqrt", "foreach"),
}


def kind_of(name: str) -> str:
    low = name.lower()
    return next((k for k, parts in KINDS.items() if any(p in low for p in parts)), "other")


def _setup(config: str, data: list[str]):
    import torch

    from sdp_drake.policy.config import make_config
    from sdp_drake.policy.data import DemoDataset, load_episodes
    from sdp_drake.policy.train_config import load_train_config

    train_cfg, _ = load_train_config(config, [])
    files = [Path(f) for f in data]
    cfg = make_config(train_cfg.preset, train_cfg.variant, **train_cfg.policy_overrides(files))
    if train_cfg.threads:
        torch.set_num_threads(train_cfg.threads)
    return cfg, DemoDataset(load_episodes(files, cfg), cfg)


def _trainer(cfg, dataset, setting: str):
    """A fresh model, optimiser and EMA, and a function running training step ``i`` on them as
    ``sdp-drake train`` does (:func:`sdp_drake.policy.train.train_step`)."""
    import dataclasses

    import torch

    from sdp_drake.policy.train import Ema, initial_model, make_optimizer, train_step

    cfg = dataclasses.replace(cfg, optim=dataclasses.replace(cfg.optim, autocast="bf16" if setting == "bf16" else "none"))

    model = initial_model(cfg, dataset.proprio_dim, 0, dataset.normalizers)
    opt, ema = make_optimizer(model, cfg), Ema(model, cfg.optim.ema_decay, cfg.optim.ema_warmup)
    if setting == "compile":  # the tensor-only parts: the text encoder's string cache would recompile per batch
        model.vlm.compile()
        model.dit.compile()
    if setting == "channels_last":  # the frames already arrive channels-last (HWC arrays permuted)
        model.vlm.image_encoder.to(memory_format=torch.channels_last)
    model.train()
    return lambda i: train_step(model, model, opt, ema, dataset, i)


def shares(step) -> dict[str, float]:
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for i in range(3):
            step(100 + i)
    totals: dict[str, float] = {}
    for event in prof.key_averages():
        totals[kind_of(event.key)] = totals.get(kind_of(event.key), 0.0) + event.self_cpu_time_total
    whole = sum(totals.values())
    return {k: round(v / whole, 3) for k, v in sorted(totals.items(), key=lambda kv: -kv[1])}


def ddp_speeds(config: str, data: list[str], steps: int) -> dict[str, float]:
    """samples/s of ``sdp-drake train`` as one process and as two DDP processes of one thread."""
    every = max(steps // 4, 1)
    args = ["--config", config, "data.recipe=null", f"data.files=[{','.join(data)}]", f"steps={steps}",
            f"policy.run.log_every={every}", "--no-progress"]
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        runs = {"one_process": [sys.executable, "-m", "sdp_drake.cli", "train", *args],
                "ddp_2x1_thread": [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node",
                                   "2", "-m", "sdp_drake.cli", "train", *args, "threads=1"]}
        for name, cmd in runs.items():
            run_dir = Path(tmp) / name
            subprocess.run([*cmd, "--out", str(run_dir)], check=True, stdout=subprocess.DEVNULL)
            entries = json.loads((run_dir / "log.json").read_text())["entries"][1:]  # the first holds the warm-up
            out[name] = round(sum(e["samples_per_s"] for e in entries) / len(entries), 1)
    out["ratio_ddp_to_one"] = round(out["ddp_2x1_thread"] / out["one_process"], 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/train/sdp.yaml")
    ap.add_argument("--data", nargs="+", default=DEFAULT_DATA)
    ap.add_argument("--steps", type=int, default=6, help="timed steps per setting and round")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--compile", action="store_true", help="also time torch.compile (minutes of compiling)")
    ap.add_argument("--ddp-steps", type=int, default=0, help="also train N steps as 1 process and as 2 DDP processes")
    args = ap.parse_args()
    missing = [f for f in args.data if not Path(f).is_file()]
    if missing:
        raise SystemExit(f"no data file {missing[0]}: collect it first (sdp-drake collect --recipe configs/data/sdp.yaml --out data/sdp)")

    cfg, dataset = _setup(args.config, args.data)
    settings = ["eager", "channels_last", "bf16"] + (["compile"] if args.compile else [])
    steps = {s: _trainer(cfg, dataset, s) for s in settings}
    result: dict = {"config": args.config, "data": args.data, "batch": cfg.optim.batch_size,
                    "threads": __import__("torch").get_num_threads()}
    for s in settings:  # the first step of each: allocations, and for compile the compile
        t0 = time.perf_counter()
        steps[s](0)
        if s == "compile":
            result["compile_s"] = round(time.perf_counter() - t0, 1)
    result["shares"] = shares(steps["eager"])
    seconds = {s: 0.0 for s in settings}
    for r in range(args.rounds):
        for s in settings:
            t0 = time.perf_counter()
            for i in range(args.steps):
                steps[s](1 + r * args.steps + i)
            seconds[s] += time.perf_counter() - t0
    n = args.rounds * args.steps * cfg.optim.batch_size
    result["samples_per_s"] = {s: round(n / seconds[s], 1) for s in settings}
    result["ratio_to_eager"] = {s: round(seconds["eager"] / seconds[s], 3) for s in settings}
    if args.ddp_steps:
        result["ddp"] = ddp_speeds(args.config, args.data, args.ddp_steps)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
