"""``sdp-drake plot-log RUN``: a training run's log.json as one PNG, four panels against the
optimiser step: the loss and its parts (and the held-out ``val_loss``), the learning rate, the
router's skill usage (fraction of samples per skill) and the training speed (samples/s).

RUN is a run folder (its ``log.json``) or a log file itself (the shipped
``models/checkpoints/NAME.log.json``). matplotlib only, on the Agg backend: no torch, no Drake.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from sdp_drake.analysis import SKILL_COLOURS, _pyplot
from sdp_drake.errors import CliError
from sdp_drake.skills import SKILLS

LOG_FILE = "log.json"
NOT_LOSSES = ("step", "lr", "samples_per_s", "skill_usage")  # every other number in an entry is a loss


def log_path(run: str | Path) -> Path:
    """The log file of ``run``: its folder's log.json, or the file it names."""
    run = Path(run)
    path = run / LOG_FILE if run.is_dir() else run
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist (give a training run's folder or its {LOG_FILE})")
    return path


def load_entries(path: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The log and its entries; ValueError, one line, for a file that is not a log or has none."""
    try:
        log = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path} is not a training log (not JSON: {exc})") from None
    entries = log.get("entries") if isinstance(log, dict) else None
    if not isinstance(entries, list):
        raise ValueError(f"{path} is not a training log (no 'entries' list)")
    if not entries:
        raise ValueError(f"{path} has no entries: the run has not reached its first log interval")
    if not all(isinstance(e, dict) and isinstance(e.get("step"), (int, float)) for e in entries):
        raise ValueError(f"{path} is not a training log (an entry without a step)")
    return log, entries


def _series(entries: list[dict[str, Any]], key: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of the entries that hold ``key``."""
    rows = [(e["step"], e[key]) for e in entries if isinstance(e.get(key), (int, float))]
    steps, values = zip(*rows) if rows else ((), ())
    return np.asarray(steps, float), np.asarray(values, float)


def plot_log(log: dict[str, Any], entries: list[dict[str, Any]], path: str | Path, title: str = ""):
    """Draw the four panels and save them as PNG at ``path``; returns the Figure."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    (ax_loss, ax_lr), (ax_usage, ax_speed) = axes
    losses = [k for k in dict.fromkeys(k for e in entries for k in e) if k not in NOT_LOSSES]
    drawn = []
    for key in losses:
        steps, values = _series(entries, key)
        if len(steps):
            style = "--" if key.startswith("val_") else "-"
            ax_loss.plot(steps, values, style, lw=2.2 if key in ("loss", "val_loss") else 1.2, label=key)
            drawn.append(values)
    if drawn and all(np.all(v > 0) for v in drawn):
        ax_loss.set_yscale("log")  # the parts span orders of magnitude
    ax_loss.set_title("loss and its parts")
    ax_loss.legend(fontsize=8, ncol=2)
    for ax, key, name in ((ax_lr, "lr", "learning rate"), (ax_speed, "samples_per_s", "samples / s")):
        steps, values = _series(entries, key)
        ax.plot(steps, values, color="k")
        ax.set_title(name if len(steps) else f"{name} (not logged)")
    rows = [(e["step"], e["skill_usage"]) for e in entries if e.get("skill_usage")]
    if rows:
        steps = np.asarray([s for s, _ in rows], float)
        counts = np.asarray([u for _, u in rows], float)
        share = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1.0)
        names = [SKILLS[i] if i < len(SKILLS) else f"skill {i}" for i in range(share.shape[1])]
        colours = [SKILL_COLOURS[i % len(SKILL_COLOURS)] for i in range(share.shape[1])]
        ax_usage.stackplot(steps, share.T, labels=names, colors=colours)
        ax_usage.set_ylim(0, 1)
        ax_usage.legend(fontsize=7, ncol=2, loc="upper left")
        ax_usage.set_title("router skill usage (fraction of samples)")
    else:
        ax_usage.set_title("router skill usage (not logged: a variant without a router)")
    for ax in (ax_usage, ax_speed):
        ax.set_xlabel("optimiser step")
    variant = log.get("config", {}).get("variant")
    fig.suptitle(" ".join(x for x in (title, f"({variant})" if variant else "") if x))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return fig


def _run(args: argparse.Namespace) -> int:
    path = log_path(args.run_dir)
    try:
        log, entries = load_entries(path)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    out = args.out if args.out is not None else (path.with_suffix(".png") if path.name != LOG_FILE
                                                  else path.parent / "log.png")
    plot_log(log, entries, out, title=path.parent.name if path.name == LOG_FILE else path.name)
    print(f"wrote {out}")
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("plot-log",
                              description=__doc__.splitlines()[0].replace("``", ""))
    p.add_argument("run_dir", metavar="RUN", help=f"a training run's folder (its {LOG_FILE}) or a log file")
    p.add_argument("--out", type=Path, default=None, metavar="PNG",
                   help="the PNG to write (default: RUN/log.png, or NAME.png beside a log file NAME.json)")
    p.set_defaults(run=_run)
