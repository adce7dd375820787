"""Memory and time of loading training data with the frames held in memory against the image
cache (sdp_drake/policy/image_cache.py), and the cost of gathering batches from each.

    python benchmarks/data_loading.py [--data 'data/sdp/**/*.hdf5'] [--preset default] [--batches 50]

Each mode runs in a fresh process, one after the other on the same files: ``held`` (frames
decoded, resized and kept in the process), ``build`` (caches removed first, then built),
``mapped`` (the caches read back). Per mode: load seconds, the process's anonymous memory
after loading (RssAnon: what the OS cannot drop under pressure) and its file-backed memory
(RssFile: page cache, shared with another training on the same data and dropped under
pressure), and milliseconds per gathered batch (``DemoDataset.batch`` at the preset's batch
size). ``full_recipe_gb`` scales the held frames to the tick count of the full recipe named by
``--recipe-ticks``. ``--train-steps N`` then times N training steps (``train_step``, the training loop's own: gather,
augmentation, forward, backward, clipping, AdamW, EMA) of one model on batches from the held and
the mapped frames in turn, in one process, so that a change in the machine's load falls on both. The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import glob
import json
import shutil
import subprocess
import sys
from pathlib import Path

# Ticks of configs/data/{sdp,random,excursions}.yaml together, estimated: each job's episodes x
# its recorded seconds x 10 Hz, whole episodes at the collected demos' mean length per task.
FULL_RECIPE_TICKS = 396_000

_CHILD = r"""
import json, sys, time
import numpy as np
from sdp_drake.policy.config import make_config
from sdp_drake.policy.data import DemoDataset, load_episodes

files, preset, batches, cache = json.loads(sys.argv[1])
cfg = make_config(preset, "sdp")
t0 = time.perf_counter()
episodes = load_episodes(files, cfg, image_cache=cache)
load_s = time.perf_counter() - t0
dataset = DemoDataset(episodes, cfg)
rng = np.random.default_rng(0)
t0 = time.perf_counter()
for _ in range(batches):
    dataset.batch(rng.integers(0, len(dataset), cfg.optim.batch_size).tolist())
batch_ms = 1000 * (time.perf_counter() - t0) / max(batches, 1)
status = dict(line.split(":", 1) for line in open("/proc/self/status") if ":" in line)
kb = lambda key: int(status[key].split()[0])
frames = sum(e.static.nbytes + e.wrist.nbytes for e in episodes)
print(json.dumps({"load_s": load_s, "batch_ms": batch_ms, "rss_anon_gb": kb("RssAnon") / 2**20,
                  "rss_file_gb": kb("RssFile") / 2**20, "frames_gb": frames / 2**30,
                  "ticks": sum(len(e.actions) for e in episodes), "episodes": len(episodes)}))
"""


_ALTERNATE = r"""
import json, statistics, sys, time
import torch
from sdp_drake.policy.config import make_config
from sdp_drake.policy.data import DemoDataset, load_episodes
from sdp_drake.policy.model import SdpModel
from sdp_drake.policy.train import Ema, make_optimizer, train_step

files, preset, steps = json.loads(sys.argv[1])
cfg = make_config(preset, "sdp")
sets = {m: DemoDataset(load_episodes(files, cfg, image_cache=m == "mapped"), cfg) for m in ("held", "mapped")}
torch.manual_seed(0)
model = SdpModel(cfg, sets["held"].proprio_dim, sets["held"].normalizers).train()
opt, ema = make_optimizer(model, cfg), Ema(model, cfg.optim.ema_decay)
times = {m: [] for m in sets}
for i in range(steps + 2):
    for m, ds in sets.items():  # step i draws the same samples from either: the same work
        t0 = time.perf_counter()
        train_step(model, model, opt, ema, ds, i)
        if i >= 2:  # warm-up steps excluded
            times[m].append(time.perf_counter() - t0)
print(json.dumps({m: 1000 * statistics.median(t) for m, t in times.items()}))
"""


def run_child(code: str, payload: list) -> dict:
    proc = subprocess.run([sys.executable, "-c", code, json.dumps(payload)], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(proc.stderr[-3000:])
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_mode(files: list[str], preset: str, batches: int, cache: bool) -> dict:
    return run_child(_CHILD, [files, preset, batches, cache])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", nargs="+", default=["data/sdp/**/*.hdf5"], help="HDF5 files or globs")
    p.add_argument("--preset", default="default", help="the policy preset (its image size and batch size)")
    p.add_argument("--batches", type=int, default=50, help="batches gathered per mode")
    p.add_argument("--recipe-ticks", type=int, default=FULL_RECIPE_TICKS, help="ticks to scale the memory to")
    p.add_argument("--train-steps", type=int, default=0, help="training steps timed on each, alternating (0: none)")
    args = p.parse_args()
    from sdp_drake.demos import parts_dir
    from sdp_drake.policy.image_cache import cache_dir

    # finished files only: not the shards of a file being written, nor a file still growing
    files = sorted({f for pattern in args.data for f in glob.glob(pattern, recursive=True)
                    if not Path(f).parent.name.endswith(".parts") and not parts_dir(f).exists()})
    if not files:
        raise SystemExit(f"no data files match {' '.join(args.data)}")
    held = run_mode(files, args.preset, args.batches, cache=False)
    for f in files:
        shutil.rmtree(cache_dir(f), ignore_errors=True)
    build = run_mode(files, args.preset, args.batches, cache=True)
    mapped = run_mode(files, args.preset, args.batches, cache=True)
    gb_per_tick = held["frames_gb"] / held["ticks"]
    steps = run_child(_ALTERNATE, [files, args.preset, args.train_steps]) if args.train_steps > 0 else {}
    print(json.dumps({
        "files": len(files), "episodes": held["episodes"], "ticks": held["ticks"], "preset": args.preset,
        "held": held, "build": build, "mapped": mapped,
        "anon_gb_saved": held["rss_anon_gb"] - mapped["rss_anon_gb"],
        "load_speedup_mapped": held["load_s"] / mapped["load_s"],
        "batch_ms_ratio_mapped_to_held": mapped["batch_ms"] / held["batch_ms"],
        "train_step_ms": steps, "train_steps": args.train_steps,
        "full_recipe_ticks": args.recipe_ticks, "full_recipe_frames_gb": gb_per_tick * args.recipe_ticks,
        "cache_disk_gb": sum(f.stat().st_size for d in map(cache_dir, files) for f in Path(d).glob("*.npy")) / 2**30,
    }))


if __name__ == "__main__":
    main()
