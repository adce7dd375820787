"""Bad input to `sdp-drake sim` is one line naming the flag, and the package leaves the process's
Hugging Face hub settings alone."""

from __future__ import annotations

import os
import socket

from sdp_drake.cli import main


def test_sim_negative_seed_names_the_flag_and_writes_nothing(tmp_path, capsys) -> None:
    out = tmp_path / "sim"
    assert main(["sim", "--instruction", "open the drawer", "--checkpoint", "expert", "--seed", "-1",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--seed must be >= 0, got -1" in err, err
    assert not out.exists()


def test_loading_the_text_encoder_stays_offline_without_switching_the_process_offline(monkeypatch) -> None:
    for name in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE"):
        monkeypatch.delenv(name, raising=False)

    def no_network(*args, **kwargs):
        raise AssertionError(f"the text encoder reached for the network: {args}")

    monkeypatch.setattr(socket.socket, "connect", no_network)
    monkeypatch.setattr(socket, "getaddrinfo", no_network)
    import sdp_drake.policy.model  # noqa: F401  (the package and the policy, imported)
    from sdp_drake.policy.text import FrozenTextEncoder

    encoder = FrozenTextEncoder("minilm")  # not the cached instance: this loads it now
    assert encoder.sentence_embeddings(["pick up the red block"]).shape == (1, encoder.dim)
    assert "HF_HUB_OFFLINE" not in os.environ and "TRANSFORMERS_OFFLINE" not in os.environ


def test_a_closed_pipe_stops_a_command_quietly(tmp_path) -> None:
    """`sdp-drake ... | head -1`: the reader leaves before the output is written; the command
    stops with no traceback (exit status 141, a shell's for SIGPIPE)."""
    import subprocess
    import sys
    from pathlib import Path

    recipe = Path(__file__).resolve().parent.parent / "configs" / "data" / "sdp.yaml"
    proc = subprocess.Popen([sys.executable, "-m", "sdp_drake.cli", "collect", "--recipe", str(recipe),
                             "--out", str(tmp_path / "none"), "--status"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None
    proc.stdout.close()  # before the child has printed anything
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 141 and b"Traceback" not in err, err.decode()[-2000:]


def test_train_on_a_truncated_data_file_names_the_file_in_one_line(tmp_path, capsys) -> None:
    import numpy as np

    from sdp_drake.demos import DemoWriter
    from tests.test_demos import make_episode

    whole = tmp_path / "whole.hdf5"
    with DemoWriter(whole, "stack_blocks", {"problem_name": "stack_blocks"}, {"type": 2}) as writer:
        for seed in range(3):
            writer.add(make_episode(seed, T=6, hw=(32, 32)))
    cut = tmp_path / "cut.hdf5"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size * 2 // 3])  # a copy that stopped short
    assert np.isclose(cut.stat().st_size, whole.stat().st_size * 2 / 3, atol=1)
    code = main(["train", "--data", str(cut), "preset=tiny", "steps=1", "--out", str(tmp_path / "run"),
                 "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cut.hdf5" in err[0] and "truncated" in err[0], err
    assert not (tmp_path / "run").exists()
