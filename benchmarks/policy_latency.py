"""Per-chunk inference latency, parameters and GFLOPs of the dp / lcdp / sdp variants at a
preset (default: ``default``); the training step's speed is benchmarks/training_step.py's.

    python benchmarks/policy_latency.py [--preset default] [--threads 2] [--repeats 50]
    python benchmarks/policy_latency.py --configs configs/train/ablation/*.yaml

``--configs`` measures the models of training configs instead (each row of the ablation table,
named after its file, built as the config trains it, untrained: latency does not depend on the
weights), their calls interleaved as the variants' are.

The last line printed is one JSON object. Latency: batch 1, both cameras (128 x 128 uint8
inputs, resized to the preset's size), N_d = 4, median over ``--repeats`` calls of
``SdpModel.predict_chunk`` after warm-up, the three variants' calls interleaved. GFLOPs: torch.utils.flop_counter over one
predict_chunk.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from sdp_drake.policy.config import make_config, parse_overrides
from sdp_drake.policy.model import SdpModel

INSTRUCTION = "put the red cube in the bowl and close the drawer"


def latency_ms(models: dict[str, SdpModel], repeats: int, rng: np.random.Generator) -> dict[str, tuple[float, float, float]]:
    """(median, min, median process-CPU) ms per predict_chunk of each model. The calls are
    interleaved, one per model in turn, so that a change in the machine's load (two threads on
    two shared cores) falls on every model alike instead of on whichever ran then."""
    imgs = [rng.integers(0, 255, (128, 128, 3), dtype=np.uint8) for _ in range(2)]
    props = {name: np.zeros(model.proprio_dim, np.float32) for name, model in models.items()}
    for name, model in models.items():
        for _ in range(10):
            model.predict_chunk(imgs[0], imgs[1], props[name], INSTRUCTION)
    times: dict[str, list[float]] = {name: [] for name in models}
    cpu: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(repeats):
        for name, model in models.items():
            t0, c0 = time.perf_counter(), time.process_time()
            model.predict_chunk(imgs[0], imgs[1], props[name], INSTRUCTION)
            times[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    return {name: (1000.0 * statistics.median(times[name]), 1000.0 * min(times[name]),
                   1000.0 * statistics.median(cpu[name])) for name in models}


def gflops(model: SdpModel) -> float:
    img = np.zeros((128, 128, 3), np.uint8)
    with FlopCounterMode(display=False) as counter:
        model.predict_chunk(img, img, np.zeros(model.proprio_dim, np.float32), INSTRUCTION)
    return counter.get_total_flops() / 1e9


def config_models(paths: list[str], overrides: dict) -> dict[str, SdpModel]:
    """The model each training config trains (untrained), named after its file; the block
    columns its data section asks for come from the default station, so no data is needed."""
    from pathlib import Path

    from sdp_drake.policy.train_config import load_train_config
    from sdp_drake.systems.station import block_state_layout  # Drake: the layout collection records

    blocks = block_state_layout()
    models = {}
    for path in paths:
        cfg, _ = load_train_config(path)
        name = Path(path).stem
        if name in models:
            raise SystemExit(f"two configs are named {name}: the rows are named after their files")
        values = cfg.policy_overrides([], blocks) | overrides
        models[name] = SdpModel(make_config(cfg.preset, cfg.variant, **values), proprio_dim=8).eval()
    return models


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="default")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    ap.add_argument("--configs", nargs="+", default=None, metavar="YAML",
                    help="training configs whose models to measure instead of the preset's variants")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    load = open("/proc/loadavg").read().split()[0] if __import__("os").path.exists("/proc/loadavg") else "?"
    result: dict = {"preset": args.preset, "overrides": args.set, "threads": args.threads, "load_avg_1min": float(load) if load != "?" else None,
                    "params_m": {}, "gflops": {}}
    if args.configs:
        models = config_models(args.configs, parse_overrides(args.set))
        result["configs"] = {name: path for name, path in zip(models, args.configs)}
    else:
        models = {v: SdpModel(make_config(args.preset, v, **parse_overrides(args.set)), proprio_dim=8).eval()
                  for v in ("dp", "lcdp", "sdp")}
    for variant, (med, best, cpu) in latency_ms(models, args.repeats, rng).items():
        model = models[variant]
        result[f"{variant}_ms"] = round(med, 2)
        result.setdefault("min_ms", {})[variant] = round(best, 2)
        result.setdefault("cpu_ms", {})[variant] = round(cpu, 2)  # process CPU time (all threads)
        result["params_m"][variant] = round(model.num_parameters() / 1e6, 3)
        result["gflops"][variant] = round(gflops(model), 4)
        print(f"{variant}: {result[f'{variant}_ms']} ms, {result['params_m'][variant]} M params, "
              f"{result['gflops'][variant]} GFLOPs", flush=True)
    if "sdp_ms" in result and "lcdp_ms" in result:
        result["sdp_over_lcdp"] = round(result["sdp_ms"] / result["lcdp_ms"], 3)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
