"""`sdp-drake plot-log RUN`: a training log as one PNG; bad logs are one-line errors."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from sdp_drake.cli import main
from sdp_drake.policy.plot_log import load_entries, plot_log

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _entries(n: int = 6) -> list[dict]:
    """Entries of a constructed sdp run: known losses, a learning rate, usage and speed."""
    return [{"step": 10 * (i + 1), "loss": 1.0 / (i + 1), "sm": 0.5 / (i + 1), "orth": 0.01, "val_loss": 1.2 / (i + 1),
             "lr": 1e-4 * (i + 1), "samples_per_s": 50.0 + i, "skill_usage": [i, 1, 2, 3, 4, 5, 6, 7]}
            for i in range(n)]


def _run(tmp_path: Path, entries: list[dict]) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.json").write_text(json.dumps({"config": {"variant": "sdp"}, "entries": entries}))
    return run


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_plot_log_writes_a_png_of_the_four_panels(tmp_path: Path, capsys) -> None:
    run = _run(tmp_path, _entries())
    assert main(["plot-log", str(run)]) == 0
    png = run / "log.png"  # the default: beside log.json
    assert f"wrote {png}" in capsys.readouterr().out
    assert _png_size(png) == (1200, 800)  # 12 x 8 inches at 100 dpi
    assert png.stat().st_size > 20_000
    import matplotlib.image

    pixels = matplotlib.image.imread(str(png))
    assert pixels[..., :3].std() > 0.05  # drawn, not blank
    assert main(["plot-log", str(run / "log.json"), "--out", str(tmp_path / "other.png")]) == 0
    assert _png_size(tmp_path / "other.png") == (1200, 800)


def test_the_panels_hold_the_logs_numbers(tmp_path: Path) -> None:
    entries = _entries()
    log, read = load_entries(_run(tmp_path, entries) / "log.json")
    fig = plot_log(log, read, tmp_path / "x.png")
    loss_ax, lr_ax, usage_ax, speed_ax = fig.axes[:4]
    lines = {line.get_label(): line for line in loss_ax.get_lines()}
    assert set(lines) == {"loss", "sm", "orth", "val_loss"}
    np.testing.assert_allclose(lines["loss"].get_ydata(), [e["loss"] for e in entries])
    np.testing.assert_allclose(lines["val_loss"].get_xdata(), [e["step"] for e in entries])
    assert loss_ax.get_yscale() == "log"
    np.testing.assert_allclose(lr_ax.get_lines()[0].get_ydata(), [e["lr"] for e in entries])
    np.testing.assert_allclose(speed_ax.get_lines()[0].get_ydata(), [e["samples_per_s"] for e in entries])
    # the stacked usage: the top of the first band is the first skill's share of the samples
    first = usage_ax.collections[0].get_paths()[0].vertices[:, 1].max()
    assert first == pytest.approx(max(e["skill_usage"][0] / sum(e["skill_usage"]) for e in entries))


@pytest.mark.parametrize("text, message", [
    (json.dumps({"config": {}, "entries": []}), "has no entries"),
    ("{not json", "not JSON"),
    (json.dumps({"config": {}}), "no 'entries' list"),
    (json.dumps({"entries": [{"loss": 1.0}]}), "without a step"),
])
def test_bad_logs_are_one_line_errors_and_write_nothing(tmp_path: Path, capsys, text: str, message: str) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.json").write_text(text)
    assert main(["plot-log", str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (run / "log.png").exists()
    assert main(["plot-log", str(tmp_path / "nowhere")]) == 2
    assert "does not exist" in capsys.readouterr().err
