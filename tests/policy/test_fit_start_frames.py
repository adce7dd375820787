"""scripts/fit_start_frames.py: training on first frames only fits them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from sdp_drake.policy.train import train



def test_training_on_first_frames_fits_them(demo_file: Path, tmp_path: Path, capsys, monkeypatch, load_script) -> None:
    # An untrained denoiser returns its input, so a sample keeps the noise of the sampler's last
    # level: 0.05 (normalised) over the default range, spreading the chunk ends by itself; over
    # [0.001, 80] almost none, so both demonstrations get one chunk before the fit.
    train([demo_file], tmp_path / "run", variant="lcdp", preset="tiny", steps=2, progress=False,
          overrides={"sampling_sigma_min": 0.001, "sampling_sigma_max": 80.0})
    script = load_script("fit_start_frames")
    checkpoint = tmp_path / "run" / "policy.safetensors"
    before = checkpoint.read_bytes()
    monkeypatch.setattr(sys, "argv", ["fit_start_frames.py", "--checkpoint", str(checkpoint), "--train", str(demo_file),
                                      "--test", str(demo_file), "--steps", "150", "--report", "150", "--lr", "3e-3"])
    script.main()
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    first, last = out["rows"][0], out["rows"][-1]
    assert last["step"] == 150 and last["test"] == last["train"]  # the same file on both sides
    # the two demonstrations' first chunks end 156 mm apart (0.09 m along each axis), 78 mm
    # either side of their midpoint, their x, y spread 45 mm: from one chunk for both, near the
    # midpoint, to each its own
    assert first["train"][1] < 20 and last["train"][1] > 30
    assert last["train"][0] < 0.3 * first["train"][0]
    assert checkpoint.read_bytes() == before
