"""What `sdp-drake train` takes in: policy.SECTION.FIELD=VALUE checked against the config (one line,
nothing written), data that is not HDF5, init= by a shipped name, and train_state.pt loaded with weights_only."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from conftest import pinned_v1_config

from sdp_drake.cli import main
from sdp_drake.policy.checkpoint import CheckpointError, load_train_state, read_metadata

TINY = ["preset=tiny", "--no-progress", "policy.optim.batch_size=4"]


def _train(data: Path, out: Path, *extra: str) -> int:
    return main(["train", "--data", str(data), "--out", str(out), *TINY, *extra])


@pytest.mark.parametrize("item, words", [
    ("policy.optim.no_such_key=1", ["no_such_key", "unknown key"]),
    ("policy.optim.lr=fast", ["optim.lr=fast", "expected float"]),
    ("policy.optim.betas=[0.9]", ["betas", "expected 2 values"]),
    ("policy.model.keypoints=1.5", ["keypoints", "expected int"]),
    ("policy.lr=0.002", ["lr=0.002", "lr is now policy.optim.lr"]),  # the layout before the config split
    ("policy.optimiser.lr=1", ["unknown key 'optimiser'", "optim"]),
    ("variant=dp", ["use --variant"]),
])  # a word without "=" (the old `--set lr`) is refused by argparse: test_overrides_may_sit_on_both_sides_of_options
def test_bad_overrides_are_one_line_and_write_nothing(demo_file: Path, tmp_path: Path, capsys, item: str,
                                                       words: list[str]) -> None:
    out = tmp_path / "run"
    assert _train(demo_file, out, "steps=1", item) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err
    assert not out.exists()


def test_good_overrides_reach_the_config(demo_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _train(demo_file, out, "steps=1", "policy.optim.lr=0.002", "policy.optim.betas=[0.8, 0.9]",
                  "policy.optim.ema_warmup=false") == 0
    config = json.loads((out / "log.json").read_text())["config"]
    assert config["optim"]["lr"] == 0.002 and config["optim"]["betas"] == [0.8, 0.9]
    assert config["optim"]["ema_warmup"] is False


def test_data_that_is_not_hdf5_is_one_line_and_writes_nothing(tmp_path: Path, capsys) -> None:
    notes = tmp_path / "demos.hdf5"
    notes.write_text("not an HDF5 file, just text\n")
    out = tmp_path / "run"
    assert _train(notes, out, "steps=1") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{notes} is not an HDF5 file" in err, err
    assert not out.exists()


def test_init_takes_a_shipped_name(demo_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["train", "--data", str(demo_file), "--out", str(out), "init=dp_default", "--variant", "dp",
                 "steps=1", "policy.optim.batch_size=2", "--no-progress"]) == 0
    log = json.loads((out / "log.json").read_text())
    assert log["init"]["from"] == "dp_default"
    assert log["init"]["step"] == int(read_metadata("dp_default")["step"])


def _write_marker(path: str) -> None:
    Path(path).write_text("unpickling ran code")


class _RunsCode:
    """An object whose unpickling calls a function: what weights_only must refuse."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return _write_marker, (self.marker,)


def test_resume_refuses_a_state_that_would_run_code(demo_file: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    out.mkdir()
    marker = tmp_path / "marker"
    torch.save({"format": "sdp-drake-policy-train", "variant": "sdp", "model": {}, "payload": _RunsCode(marker)},
               out / "train_state.pt")
    with pytest.raises(CheckpointError, match="refused unread"):
        load_train_state(out / "train_state.pt")
    assert main(["train", "--data", str(demo_file), "--out", str(out), "--resume", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "refused unread" in err, err
    assert not marker.exists()


def test_a_state_written_the_old_way_still_resumes_with_its_old_ema(demo_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _train(demo_file, out, "steps=2") == 0
    state = torch.load(out / "train_state.pt", weights_only=False)
    # as the trainer wrote it before the seed, ema_warmup and val_fraction existed (a flat version 1
    # config: the pinned one is this run's tiny sdp but for its keypoints and batch), in torch's
    # legacy (pre-zip) serialisation
    state["config"] = {**pinned_v1_config(), "keypoints": 0, "batch_size": 4}
    del state["seed"], state["config"]["ema_warmup"], state["config"]["val_fraction"]
    torch.save(state, out / "train_state.pt", _use_new_zipfile_serialization=False)
    assert _train(demo_file, out, "steps=4", "--resume") == 0
    resumed = torch.load(out / "train_state.pt", weights_only=True)
    assert resumed["step"] == 4 and resumed["config"]["optim"]["ema_warmup"] is False
