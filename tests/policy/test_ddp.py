"""DDP: 2 CPU processes (gloo, torchrun) take the same steps as 1 process on the whole batch."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import torch

from sdp_drake.cli import main

# conv_channels: the tiny preset's 8-channel first conv feeds GroupNorm(8, 8), one channel per
# group, which cancels that conv's bias exactly; its gradient is then rounding noise, which Adam
# scales to full-size steps that differ with the process layout (measured: 1.2e-5 apart after 3
# steps, every other parameter within 1e-6). With 16 channels each group has two and the bias
# has a real gradient.
ARGS = ["preset=tiny", "--variant", "sdp", "--no-progress", "policy.optim.batch_size=8", "steps=3",
        "policy.data.aug_shift=0", "policy.data.aug_color=0", "policy.model.dropout=0.0",
        "policy.model.conv_channels=[16, 16]"]


def test_two_process_ddp_matches_single_process(demo_file: Path, tmp_path: Path) -> None:
    single, multi = tmp_path / "single", tmp_path / "ddp"
    assert main(["train", "--data", str(demo_file), "--out", str(single), *ARGS]) == 0
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           "-m", "sdp_drake.cli", "train", "--data", str(demo_file), "--out", str(multi), *ARGS]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-3000:]
    a = torch.load(single / "train_state.pt", weights_only=False)
    b = torch.load(multi / "train_state.pt", weights_only=False)
    assert a["step"] == b["step"] == 3
    for k, v in a["model"].items():
        assert torch.allclose(v, b["model"][k], atol=1e-5, rtol=0), k
    # the steps did something: raw weights have moved away from their EMA
    assert any(not torch.equal(a["model"][k], a["ema"][k]) for k in a["model"] if a["model"][k].is_floating_point())
