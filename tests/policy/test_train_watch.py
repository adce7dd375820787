"""Training you can watch and reproduce: the EMA's warm-up, the held-out split and its
val_loss, TensorBoard events."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from conftest import pinned_v1_config, write_demo_file
from torch import nn

from sdp_drake.cli import main
from sdp_drake.policy.checkpoint import load_policy, read_metadata
from sdp_drake.policy.config import PolicyConfig, make_config
from sdp_drake.policy.data import DemoDataset, load_episodes
from sdp_drake.policy.train import Ema, held_out_episodes, trained_episodes, validation_batch
from sdp_drake.skills import SKILLS

TINY = ["preset=tiny", "--no-progress", "policy.optim.batch_size=4"]


class _Toy(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.zeros(3, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.long))


def _ema_after(values: list[np.ndarray], decay: float, warmup: bool) -> tuple[np.ndarray, int]:
    """The EMA of a toy model whose weights were values[0], then values[1], ... after each update."""
    model = _Toy()
    with torch.no_grad():
        model.w.copy_(torch.from_numpy(values[0]))
    ema = Ema(model, decay, warmup)
    for t, v in enumerate(values[1:]):
        with torch.no_grad():
            model.w.copy_(torch.from_numpy(v))
            model.count.fill_(t + 1)
        ema.update(model)
    return ema.shadow["w"].numpy(), int(ema.shadow["count"])


def test_ema_warm_up_equals_the_closed_form_weighted_average() -> None:
    rng = np.random.default_rng(0)
    k = 12
    values = [rng.normal(size=3) for _ in range(k + 1)]  # the initial weights, then after each of k steps
    shadow, count = _ema_after(values, decay=0.999, warmup=True)
    # decay_u = u / (u + 9) for update u = 1..k: the weight of values[u] telescopes to
    # C(u + 8, 8) / C(k + 9, 9) (the initial weights' is 1 / C(k + 9, 9); hockey stick: they sum to 1)
    weights = np.array([math.comb(u + 8, 8) for u in range(k + 1)]) / math.comb(k + 9, 9)
    assert weights.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(shadow, weights @ np.stack(values), rtol=1e-12)
    assert count == k  # integer buffers are copied, not averaged
    assert weights[0] < 1e-5  # the random initial weights are all but gone after 12 steps


def test_ema_warm_up_stops_at_the_configured_decay_and_old_runs_keep_a_constant_one() -> None:
    rng = np.random.default_rng(1)
    values = [rng.normal(size=3) for _ in range(21)]
    d = 0.5  # (1 + t) / (10 + t) reaches 0.5 at t = 8: updates 1..8 warm up, 9..20 use 0.5
    warm = np.array([math.comb(u + 8, 8) for u in range(9)]) / math.comb(17, 9) @ np.stack(values[:9])
    expected = d**12 * warm + sum((1 - d) * d ** (20 - u) * values[u] for u in range(9, 21))
    np.testing.assert_allclose(_ema_after(values, d, warmup=True)[0], expected, rtol=1e-12)
    constant = d**20 * values[0] + sum((1 - d) * d ** (20 - u) * values[u] for u in range(1, 21))
    np.testing.assert_allclose(_ema_after(values, d, warmup=False)[0], constant, rtol=1e-12)


def test_old_runs_resume_with_the_constant_decay() -> None:
    assert make_config("tiny").optim.ema_warmup is True
    old = pinned_v1_config()
    del old["ema_warmup"], old["val_fraction"]  # a config stored before these fields existed
    assert PolicyConfig.from_dict(old).optim.ema_warmup is False and PolicyConfig.from_dict(old).data.val_fraction == 0.0
    shipped = json.loads(read_metadata("dp_default")["config"])  # trained before the warm-up
    assert "ema_warmup" not in shipped and PolicyConfig.from_dict(shipped).optim.ema_warmup is False


def _episode_files(tmp_path: Path, n: int) -> list[Path]:
    """n files of one demo each, each with its own instruction and actions."""
    return [write_demo_file(tmp_path / f"ep{i}.hdf5", n_demos=1, instruction=f"task number {i}", seed=i,
                            action_fn=lambda _i, length, rng: rng.uniform(-1, 1, (length, 7)).astype(np.float32))
            for i in range(n)]


def test_held_out_episodes_never_train_and_val_loss_is_the_emas_loss_on_them(tmp_path: Path, monkeypatch) -> None:
    files = _episode_files(tmp_path, 5)
    calls: list[tuple[int, list[str]]] = []
    batch = DemoDataset.batch

    def spy(self: DemoDataset, indices):
        out = batch(self, indices)
        calls.append((id(self), list(out["instruction"])))
        return out

    monkeypatch.setattr(DemoDataset, "batch", spy)
    out = tmp_path / "run"
    assert main(["train", "--data", *map(str, files), "--out", str(out), *TINY, "steps=6",
                 "policy.run.log_every=3", "policy.data.val_fraction=0.4"]) == 0
    log = json.loads((out / "log.json").read_text())
    held_sources = log["validation"]["episodes"]
    assert len(held_sources) == 2  # round(0.4 * 5) whole episodes
    held = {f"task number {files.index(Path(s.split(':')[0]))}" for s in held_sources}
    datasets = {}
    for key, instructions in calls:
        datasets.setdefault(key, []).append(instructions)
    train_calls = max(datasets.values(), key=len)  # one batch per step
    val_calls = [c for c in datasets.values() if c is not train_calls]
    assert len(train_calls) == 6 and len(val_calls) == 1 and len(val_calls[0]) == 1  # the val batch: drawn once
    seen = {i for c in train_calls for i in c}
    assert seen and not seen & held
    assert set(val_calls[0][0]) <= held

    # val_loss: the loss of the EMA weights (policy.safetensors, eval mode) on the held-out
    # samples, recomputed here from the files and the checkpoint
    assert all(math.isfinite(e["val_loss"]) and math.isfinite(e["val_sm"]) for e in log["entries"])
    model = load_policy(out / "policy.safetensors")
    episodes = [e for e in load_episodes(files, model.cfg) if e.source in held_sources]
    # the normalisation statistics are those of the training episodes alone
    kept = [e for e in load_episodes(files, model.cfg) if e.source not in held_sources]
    np.testing.assert_allclose(model.normalizers["actions"].low, np.concatenate([e.actions for e in kept]).min(0))
    batch_in, sigma, noise = validation_batch(DemoDataset(episodes, model.cfg, model.normalizers), model.cfg, seed=0)
    with torch.no_grad():
        losses = model(batch_in, sigma, noise)
    assert log["entries"][-1]["val_loss"] == pytest.approx(float(losses["loss"]), rel=1e-5)
    assert log["entries"][-1]["val_sm"] == pytest.approx(float(losses["sm"]), rel=1e-5)
    assert log["entries"][0]["val_loss"] != log["entries"][-1]["val_loss"]  # the weights moved in between


def test_a_resumed_run_holds_out_the_same_episodes_and_logs_the_same_val_loss(tmp_path: Path) -> None:
    files = [str(f) for f in _episode_files(tmp_path, 4)]
    a, b = tmp_path / "a", tmp_path / "b"
    split = ["policy.data.val_fraction=0.25", "policy.run.log_every=2", "policy.run.checkpoint_every=2"]
    assert main(["train", "--data", *files, "--out", str(a), *TINY, "steps=4", *split]) == 0
    assert main(["train", "--data", *files, "--out", str(b), *TINY, "steps=2", *split, "--tensorboard"]) == 0
    from torch.utils.tensorboard import SummaryWriter

    with SummaryWriter(str(b / "tensorboard")) as killed:  # a run killed after logging past its checkpoint
        killed.add_scalar("val_loss", 999.0, 3)
    assert main(["train", "--data", *files, "--out", str(b), *TINY, "steps=4", "--resume", "--tensorboard"]) == 0
    la, lb = (json.loads((run / "log.json").read_text()) for run in (a, b))
    assert la["validation"] == lb["validation"] and len(la["validation"]["episodes"]) == 1
    assert [e["val_loss"] for e in la["entries"]] == [e["val_loss"] for e in lb["entries"]]
    # the resumed run's events continue the checkpoint's: the events after it are purged
    assert _scalars(b / "tensorboard")["val_loss"] == [(2, pytest.approx(lb["entries"][0]["val_loss"])),
                                                       (4, pytest.approx(lb["entries"][1]["val_loss"]))]


def test_held_out_split_is_seeded_and_off_by_default() -> None:
    assert held_out_episodes(20, 0.0, 0) == [] and make_config("tiny").data.val_fraction == 0.0
    a = held_out_episodes(20, 0.1, seed=3)
    assert a == held_out_episodes(20, 0.1, seed=3) and len(a) == 2 and a != held_out_episodes(20, 0.1, seed=4)
    assert held_out_episodes(3, 0.9, 0).__len__() == 2  # always at least one episode left to train on
    with pytest.raises(ValueError, match="at least 2"):
        held_out_episodes(1, 0.5, 0)
    with pytest.raises(ValueError, match="val_fraction"):
        make_config("tiny", val_fraction=1.0)


def test_a_sized_down_run_trains_on_a_seeded_share_of_the_episodes_it_does_not_hold_out() -> None:
    held = held_out_episodes(40, 0.1, seed=3)
    everything = trained_episodes(40, held, 1.0, seed=3)
    half, quarter = (trained_episodes(40, held, f, seed=3) for f in (0.5, 0.25))
    assert everything == [i for i in range(40) if i not in held] and len(everything) == 36
    assert len(half) == 18 and len(quarter) == 9 and not set(half) & set(held)
    assert set(quarter) <= set(half)  # one permutation's prefixes: the quarter is inside the half
    assert half == trained_episodes(40, held, 0.5, seed=3) and half != trained_episodes(40, held, 0.5, seed=4)
    assert trained_episodes(3, [], 0.01, 0).__len__() == 1  # never an empty data set
    with pytest.raises(ValueError, match="train_fraction"):
        make_config("tiny", train_fraction=0.0)


def test_a_half_run_logs_the_episodes_it_kept(tmp_path: Path) -> None:
    files = [str(f) for f in _episode_files(tmp_path, 4)]
    out = tmp_path / "half"
    assert main(["train", "--data", *files, "--out", str(out), *TINY, "steps=1", "policy.data.train_fraction=0.5"]) == 0
    log = json.loads((out / "log.json").read_text())
    assert log["train_fraction"] == {"fraction": 0.5, "episodes": 2, "of": 4}


def _scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(folder))
    acc.Reload()
    return {tag: [(s.step, s.value) for s in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_tensorboard_events_hold_the_logs_numbers(demo_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["train", "--data", str(demo_file), "--out", str(out), *TINY, "steps=4", "policy.run.log_every=2",
                 "--tensorboard"]) == 0
    entries = json.loads((out / "log.json").read_text())["entries"]
    events = _scalars(out / "tensorboard")
    for key in ("loss", "sm", "orth", "lr", "samples_per_s"):
        assert [s for s, _ in events[key]] == [2, 4]
        assert [v for _, v in events[key]] == pytest.approx([e[key] for e in entries], rel=1e-6)
    for i, name in enumerate(SKILLS):
        shares = [e["skill_usage"][i] / sum(e["skill_usage"]) for e in entries]
        assert [v for _, v in events[f"skill_usage/{name}"]] == pytest.approx(shares, abs=1e-7)


def test_a_training_configs_tensorboard_entry_turns_it_on(demo_file: Path, tmp_path: Path) -> None:
    config = tmp_path / "train.yaml"
    config.write_text(yaml.safe_dump({"data": {"files": [str(demo_file)]}, "preset": "tiny", "steps": 2,
                                      "tensorboard": True, "policy": {"optim": {"batch_size": 4}, "run": {"log_every": 1}}}))
    assert main(["train", "--config", str(config), "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    assert [s for s, _ in _scalars(tmp_path / "run" / "tensorboard")["loss"]] == [1, 2]


def test_tensorboard_missing_is_a_one_line_error_and_writes_nothing(demo_file: Path, tmp_path: Path, capsys,
                                                                     monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "tensorboard", None)  # as if it were not installed
    out = tmp_path / "run"
    assert main(["train", "--data", str(demo_file), "--out", str(out), *TINY, "steps=1", "--tensorboard"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'sdp-drake[tensorboard]'" in err
    assert not out.exists()
