"""Every results file says what made it: the checkpoint's sha256 and step, the command, the versions."""

from __future__ import annotations

import hashlib
import json
import re
import sys
from importlib import metadata
from pathlib import Path

import pytest
import torch

from sdp_drake.cli import main
from sdp_drake.provenance import provenance

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def stepped_checkpoint(tmp_path_factory) -> Path:
    """A tiny `sdp` policy saved as if after 7 training steps."""
    from sdp_drake.policy.checkpoint import save_policy
    from sdp_drake.policy.config import make_config
    from sdp_drake.policy.model import SdpModel

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "tiny.safetensors"
    return save_policy(SdpModel(make_config("tiny", "sdp"), 8), path, step=7)


def _check(entry: dict, checkpoint: Path | None) -> None:
    if checkpoint is None:
        assert entry["checkpoint_sha256"] is None and entry["checkpoint_step"] is None
    else:
        assert entry["checkpoint_sha256"] == hashlib.sha256(checkpoint.read_bytes()).hexdigest()
        assert entry["checkpoint_step"] == 7
    assert entry["versions"] == {name: metadata.version(name) for name in ("sdp-drake", "drake", "torch")}
    assert entry["versions"]["torch"].split("+")[0] == torch.__version__.split("+")[0]


def test_provenance_of_a_checkpoint_and_of_the_expert(stepped_checkpoint: Path, monkeypatch) -> None:
    monkeypatch.setattr(sys, "argv", ["/usr/local/bin/sdp-drake", "eval", "--checkpoint", "x"])
    entry = provenance(stepped_checkpoint)
    _check(entry, stepped_checkpoint)
    assert entry["command"] == ["sdp-drake", "eval", "--checkpoint", "x"]
    _check(provenance("expert"), None)
    _check(provenance("my_module:my_policy"), None)


def test_eval_results_record_provenance(stepped_checkpoint: Path, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    assert main(["eval", "--checkpoint", str(stepped_checkpoint), "--tasks", "open_drawer", "--episodes", "1",
                 "--time-limit", "0.3", "--no-progress", "--out", str(out)]) == 0
    _check(json.loads((out / "results.json").read_text())["provenance"], stepped_checkpoint)


def test_sim_summary_records_provenance(stepped_checkpoint: Path, tmp_path: Path) -> None:
    out = tmp_path / "sim"
    assert main(["sim", "--instruction", "juggle the blocks", "--checkpoint", str(stepped_checkpoint),
                 "--time-limit", "0.3", "--out", str(out)]) == 0
    _check(json.loads((out / "summary.json").read_text())["provenance"], stepped_checkpoint)


def test_project_relative_names_no_absolute_path_below_the_project(tmp_path, monkeypatch) -> None:
    from sdp_drake.provenance import project_relative

    monkeypatch.chdir(tmp_path)
    assert project_relative(tmp_path / "models" / "x.yaml") == "models/x.yaml"
    assert project_relative("runs/a/policy.safetensors") == "runs/a/policy.safetensors"
    assert project_relative("/elsewhere/x") == "/elsewhere/x" and project_relative(None) is None


def test_no_committed_result_names_an_absolute_path() -> None:
    # a results file read on another machine must not point into this one's folders
    results = Path(__file__).resolve().parents[1] / "results"
    absolute = re.compile(r'"(/[A-Za-z][^"]*)"')
    found = [(str(f.relative_to(results)), m.group(1)) for f in sorted(results.rglob("*.json"))
             for m in absolute.finditer(f.read_text())]
    assert not found, found[:5]
