"""Fixtures shared by the Drake-side tests."""

import numpy as np
import pytest
import torch


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory):
    """A random tiny `sdp` checkpoint whose actions stay in reach over the blocks."""
    from sdp_drake.policy.checkpoint import save_policy
    from sdp_drake.policy.config import make_config
    from sdp_drake.policy.data import Normalizer
    from sdp_drake.policy.model import SdpModel

    def norm(lo, hi):
        lo, hi = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
        return Normalizer((hi + lo) / 2, (hi - lo) / 2, "minmax", lo, hi)

    torch.manual_seed(0)
    model = SdpModel(make_config("tiny", "sdp", chunk_size=10), 8, {
        # actions in a small box over the blocks, so that the arm moves but stays reachable
        "actions": norm([0.38, -0.1, 0.12, -0.2, -0.2, -0.4, 0.0], [0.52, 0.1, 0.28, 0.2, 0.2, 0.4, 0.08]),
        "proprio": norm([-3.2] * 6 + [0.0, 0.0], [3.2] * 6 + [0.045, 0.045]),
    }).eval()
    with torch.no_grad():  # zero-initialised layers (AdaLN, skill FFN) would hide the skill's effect
        for p in model.parameters():
            if p.requires_grad and not p.abs().any():
                p.normal_(0.0, 0.3)
    return save_policy(model, tmp_path_factory.mktemp("ckpt") / "tiny.safetensors")
