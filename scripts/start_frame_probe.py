"""Can the image encoder find the blocks at the start of an episode? A supervised probe.

At an episode's first tick the arm is at the same home pose in every demonstration, so where the
blocks are, which decides where the expert's first chunk goes, can be read only from the images.
This script regresses the (x, y) of all four blocks (from each demonstration's task instance,
rebuilt from its seed) from the first ``--ticks`` frames of both cameras, by mean squared error,
and reports the median error per block on held-out demonstrations, for

* ``fresh``: the image encoder of ``--checkpoint``'s architecture (``--set`` applied, e.g.
  ``keypoints=8``) trained from scratch with the head;
* ``frozen``: the checkpoint's trained image encoder, frozen, only the head trained;
* ``mean``: every block at the training mean, for scale (blocks are placed uniformly in a
  20 x 28 cm region);
* ``own_head``: for a checkpoint trained with the auxiliary block targets (``train
  --aux-blocks``), its own state head, as trained, on the held-out start frames.

If ``fresh`` localises the blocks well, the encoder can, and a policy that ignores them at the
start (``scripts/block_sensitivity.py``) was not made to by its diffusion training::

    python scripts/start_frame_probe.py --train data/*.hdf5 --test FRESH/pick_block.hdf5 \
        --checkpoint runs/sdp_ns/policy.safetensors

Prints one JSON object (errors in mm; ``*_train_mm`` on training samples, to tell a probe that
does not fit from one that does not generalise).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json

import numpy as np
import torch
from torch import nn

from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.demos import read_episode
from sdp_drake.policy.data import DemoDataset, load_episodes
from sdp_drake.policy.train import parse_overrides
from sdp_drake.policy.vlm import ImageEncoder
from sdp_drake.systems.tasks import load_task, sample_instance


def start_samples(paths: list[str], cfg, ticks: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Images (N, 3, S, S) of both cameras and the blocks' (x, y) (N, 8), metres, sorted by name."""
    static, wrist, target = [], [], []
    for path in paths:
        for i, ep in enumerate(load_episodes([path], cfg)):
            meta = read_episode(path, i, images=False)
            poses = sample_instance(load_task(meta["task"]), meta["seed"]).block_poses
            xy = np.concatenate([poses[name].translation()[:2] for name in sorted(poses)])
            for t in range(ticks):
                static.append(ep.static[t])
                wrist.append(ep.wrist[t])
                target.append(xy)
    images = [torch.from_numpy(np.stack(x)).permute(0, 3, 1, 2) for x in (static, wrist)]
    return images[0], images[1], torch.from_numpy(np.stack(target)).float()


class Probe(nn.Module):
    """Both cameras through one image encoder, tokens flattened (their layout kept), through an
    MLP to the blocks' (x, y)."""

    def __init__(self, encoder: ImageEncoder, tokens: int, width: int, outputs: int) -> None:
        super().__init__()
        self.encoder = encoder
        self.head = nn.Sequential(nn.Linear(2 * tokens * width, 256), nn.SiLU(), nn.Linear(256, outputs))

    def forward(self, static: torch.Tensor, wrist: torch.Tensor) -> torch.Tensor:
        feats = self.encoder(torch.cat([static, wrist], 0)).flatten(1)
        b = static.shape[0]
        return self.head(torch.cat([feats[:b], feats[b:]], 1))


def fit(probe: Probe, train, steps: int, seed: int, lr: float = 3e-4) -> tuple[torch.Tensor, torch.Tensor]:
    """Trains ``probe`` on normalised targets; returns their mean and std (to unnormalise)."""
    static, wrist, target = train
    mean, std = target.mean(0), target.std(0)
    params = [p for p in probe.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-4)
    g = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        idx = torch.randint(len(target), (32,), generator=g)
        loss = ((probe(static[idx], wrist[idx]) - (target[idx] - mean) / std) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    probe.eval()
    return mean, std


@torch.no_grad()
def own_head_mm(policy, paths: list[str]) -> float:
    """Median (x, y) error of the policy's own auxiliary state head on the first frame of every
    demonstration in ``paths``, against the recorded state (mm)."""
    ds = DemoDataset.from_files(paths, policy.cfg, policy.normalizers)
    b = ds.batch(ds.start_indices(1).tolist())
    cond = policy.encode(b["static"], b["wrist"], b["proprio"], b["instruction"])
    aux = policy.normalizers["aux"]
    to_metres = lambda x: torch.from_numpy(aux.unnormalize(x.numpy()))  # noqa: E731
    return median_mm(to_metres(cond.state), to_metres(b["aux"]))


def median_mm(pred: torch.Tensor, target: torch.Tensor) -> float:
    """Median over samples and blocks of the (x, y) error, mm."""
    return round(1000 * float((pred - target).view(len(pred), -1, 2).norm(dim=-1).median()), 1)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--train", nargs="+", required=True, help="HDF5 demonstration files (any tasks)")
    p.add_argument("--test", nargs="+", required=True, help="held-out HDF5 files")
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config of the fresh encoder")
    p.add_argument("--ticks", type=int, default=3, help="start frames per demonstration (default 3)")
    p.add_argument("--steps", type=int, default=800)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lr", type=float, default=3e-4, help="AdamW learning rate (at 1e-3 a fresh encoder did not fit even its training frames)")
    args = p.parse_args()

    policy = load_policy(args.checkpoint).eval()
    cfg = policy.cfg
    train = start_samples(args.train, cfg, args.ticks)
    test = start_samples(args.test, cfg, 1)
    out: dict[str, float | int] = {"train_samples": len(train[2]), "test_samples": len(test[2])}
    out["mean_mm"] = median_mm(train[2].mean(0).expand_as(test[2]), test[2])
    torch.manual_seed(args.seed)
    fresh_cfg = dataclasses.replace(cfg, **parse_overrides(args.set)).validate()
    fresh = ImageEncoder(tuple(fresh_cfg.conv_channels), fresh_cfg.width, fresh_cfg.token_grid, fresh_cfg.keypoints)
    frozen = copy.deepcopy(policy.vlm.image_encoder).requires_grad_(False)
    for name, encoder, n in (("fresh", fresh, fresh_cfg.num_image_tokens), ("frozen", frozen, cfg.num_image_tokens)):
        probe = Probe(encoder, n, cfg.width, train[2].shape[1])
        mean, std = fit(probe, train, args.steps, args.seed, args.lr)
        with torch.no_grad():
            out[f"{name}_mm"] = median_mm(probe(*test[:2]) * std + mean, test[2])
            seen = slice(0, len(train[2]), max(1, len(train[2]) // 200))  # ~200 training samples
            out[f"{name}_train_mm"] = median_mm(probe(train[0][seen], train[1][seen]) * std + mean, train[2][seen])
    if policy.state_head is not None:
        out["own_head_mm"] = own_head_mm(policy, args.test)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
