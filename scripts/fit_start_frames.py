"""Can a policy fit the first frames of its demonstrations, and does that carry to new scenes?

Trains a checkpoint further on nothing but the samples of each training demonstration's first
``--ticks`` ticks (the diffusion loss, plus its auxiliary losses), and reports after every
``--report`` steps the median distance between the sampled first chunk's end and the expert's,
on the training demonstrations' first frames and on held-out ones, with the spread of the
sampled chunk ends (mean over x, y of their standard deviation). A policy that fits the
training starts but not the held-out ones memorises the scenes instead of reading where the
instructed block is::

    python scripts/fit_start_frames.py --checkpoint runs/sdp_aux/policy.safetensors \
        --train data/pick_block.hdf5 --test FRESH/pick_block.hdf5 --steps 300

Prints one JSON object (mm) as its last line; the checkpoint file is not changed.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.data import DemoDataset
from sdp_drake.policy.model import SdpModel
from sdp_drake.policy.train import make_optimizer, training_sigmas


@torch.no_grad()
def start_error_mm(model: SdpModel, data: DemoDataset, seed: int = 0) -> tuple[float, float]:
    """(median chunk-end error, spread of the chunk ends) over the first frames of ``data``."""
    model.eval()
    b = data.batch(data.start_indices(1).tolist())
    x, _ = model.sample(b["static"].float(), b["wrist"].float(), b["proprio"], b["instruction"],
                        generator=torch.Generator().manual_seed(seed))
    scale = model.action_scale.numpy()[:3]
    ends = x.numpy()[:, -1, :3] * scale
    error = np.linalg.norm(ends - b["actions"].numpy()[:, -1, :3] * scale, axis=1)
    return round(1000 * float(np.median(error)), 1), round(1000 * float(ends[:, :2].std(0).mean()), 1)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--train", nargs="+", required=True, help="HDF5 files whose first frames are trained on")
    p.add_argument("--test", nargs="+", required=True, help="held-out HDF5 files")
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--ticks", type=int, default=3, help="first ticks of each demonstration trained on")
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--report", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    model = load_policy(args.checkpoint)
    cfg = model.cfg
    train, test = (DemoDataset.from_files(f, cfg, model.normalizers) for f in (args.train, args.test))
    pool = train.start_indices(args.ticks)
    opt = make_optimizer(model, cfg)
    for group in opt.param_groups:
        group["lr"] = args.lr
    g = torch.Generator().manual_seed(args.seed)
    rows = [{"step": 0, "train": start_error_mm(model, train), "test": start_error_mm(model, test)}]
    print(json.dumps(rows[-1]), flush=True)
    for step in range(1, args.steps + 1):
        model.train()
        b = train.batch(pool[torch.randint(len(pool), (cfg.batch_size,), generator=g).numpy()].tolist())
        b["static"], b["wrist"] = b["static"].float(), b["wrist"].float()
        sigma = training_sigmas(cfg, cfg.batch_size, g)
        loss = model(b, sigma, torch.randn(cfg.batch_size, cfg.chunk_size, cfg.action_dim, generator=g))["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        if step % args.report == 0 or step == args.steps:
            rows.append({"step": step, "train": start_error_mm(model, train), "test": start_error_mm(model, test)})
            print(json.dumps(rows[-1]), flush=True)
    print(json.dumps({"checkpoint": args.checkpoint, "ticks": args.ticks, "lr": args.lr,
                      "columns": "[median chunk-end error, spread], mm", "rows": rows}))


if __name__ == "__main__":
    main()
