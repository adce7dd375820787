"""Writes policy_v1_tiny.safetensors and policy_v1_tiny_expected.npz, the pinned checkpoint the
config migration is tested against (tests/policy/test_config_migration.py).

Ran once, against commit 676b174 (the last before the policy config was split by concern), so
the checkpoint holds that code's flat, unversioned config (camera keys the LIBERO ones) and the
chunks are what that code predicted. Do not rerun it on later code: the point is that later
code reproduces these numbers from this file.

The model is the ``tiny`` preset, variant sdp, with 2 keypoints per image; its seeded weights
are perturbed by seeded noise so that no output layer is zero and every input moves the chunk.
Its normalisers come from random data, its inputs are non-square 40 x 36 images (resized to 32)
and raw proprioception; the sampler is seeded.

    python tests/artifacts/make_policy_v1_tiny.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from sdp_drake.policy.checkpoint import save_policy
from sdp_drake.policy.config import make_config
from sdp_drake.policy.data import Normalizer
from sdp_drake.policy.model import SdpModel

HERE = Path(__file__).resolve().parent
PROPRIO_DIM = 8
INSTRUCTIONS = ("put the red block in the bin", "stack the blue block on the green block")
SAMPLER_SEED = 7


def main() -> None:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    normalizers = {
        "actions": Normalizer.fit(rng.normal(0.3, 0.2, (200, 7)), "minmax"),
        "proprio": Normalizer.fit(rng.normal(-0.1, 0.5, (200, PROPRIO_DIM)), "minmax"),
    }
    model = SdpModel(make_config("tiny", "sdp", keypoints=2), PROPRIO_DIM, normalizers)
    noise = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn(p.shape, generator=noise))
    model.eval()
    path = save_policy(model, HERE / "policy_v1_tiny.safetensors", step=3)
    n = len(INSTRUCTIONS)
    static = rng.integers(0, 256, (n, 40, 36, 3), dtype=np.uint8)
    wrist = rng.integers(0, 256, (n, 40, 36, 3), dtype=np.uint8)
    proprio = rng.normal(-0.1, 0.5, (n, PROPRIO_DIM)).astype(np.float32)
    chunks, skills, scores = [], [], []
    for i, instruction in enumerate(INSTRUCTIONS):
        generator = torch.Generator().manual_seed(SAMPLER_SEED)
        chunk, skill, score = model.predict_chunk(static[i], wrist[i], proprio[i], instruction, generator=generator)
        chunks.append(chunk), skills.append(skill), scores.append(score)
    np.savez(HERE / "policy_v1_tiny_expected.npz", static=static, wrist=wrist, proprio=proprio,
             instructions=np.array(INSTRUCTIONS), sampler_seed=SAMPLER_SEED, chunks=np.stack(chunks),
             skills=np.array(skills), router_scores=np.stack(scores))
    print(path, path.stat().st_size, "bytes;", "skills", skills)


if __name__ == "__main__":
    main()
