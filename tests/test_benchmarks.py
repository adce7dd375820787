"""The benchmark scripts still run against today's code (nothing here is timed): each answers
``--help``, and the cheap ones run at their smallest size and print one JSON object last."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCHMARKS / script), *args], capture_output=True, text=True,
                          timeout=300)


def _last_json(proc: subprocess.CompletedProcess) -> dict:
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("script", sorted(p.name for p in BENCHMARKS.glob("*.py")))
def test_every_benchmark_answers_help(script):
    proc = _run(script, "--help")
    assert proc.returncode == 0 and "usage:" in proc.stdout, proc.stderr[-2000:]


def test_policy_latency_at_the_tiny_preset():
    result = _last_json(_run("policy_latency.py", "--preset", "tiny", "--repeats", "1"))
    params = result["params_m"]
    assert params["sdp"] > params["lcdp"] > params["dp"]  # the router and skill FFN; the language branch
    assert all(result["min_ms"][v] > 0 for v in ("dp", "lcdp", "sdp"))


def test_closed_loop_speed_for_half_a_second():
    result = _last_json(_run("closed_loop_speed.py", "--seconds", "0.5"))
    assert result["rtf_sdp"] > 0 and result["rtf_expert"] > 0
    assert result["chunks"] >= 1  # the policy computed at least its first chunk


def test_data_loading_on_two_small_files(tmp_path):
    from policy.conftest import write_demo_file

    for name in ("a", "b"):
        write_demo_file(tmp_path / f"{name}.hdf5", n_demos=2, length=12, size=48)
    result = _last_json(_run("data_loading.py", "--data", str(tmp_path / "*.hdf5"), "--preset", "tiny",
                             "--batches", "2", "--train-steps", "1"))
    assert result["episodes"] == 4 and result["ticks"] == 48
    # 48 ticks x two 32 x 32 x 3 frames, held or mapped alike
    assert result["held"]["frames_gb"] == result["mapped"]["frames_gb"] == 48 * 2 * 32 * 32 * 3 / 2**30
    assert result["cache_disk_gb"] >= result["held"]["frames_gb"]
    assert set(result["train_step_ms"]) == {"held", "mapped"} and min(result["train_step_ms"].values()) > 0


def test_policy_latency_of_training_configs():
    rows = ["configs/train/ablation/dp.yaml", "configs/train/ablation/sdp_film.yaml", "configs/train/ablation/sdp.yaml"]
    result = _last_json(_run("policy_latency.py", "--configs", *rows, "--repeats", "1"))
    params = result["params_m"]
    assert set(params) == {"dp", "sdp_film", "sdp"} and result["configs"]["sdp_film"] == rows[1]
    # FiLM's per-skill scale and shift are smaller than the skill FFN's generated weights; dp has no router
    assert params["sdp"] > params["sdp_film"] > params["dp"]


def test_training_step_on_a_tiny_config(tmp_path):
    from policy.conftest import write_demo_file

    data = [str(write_demo_file(tmp_path / f"{n}.hdf5", n_demos=2, length=12, size=48)) for n in ("a", "b")]
    config = tmp_path / "tiny.yaml"
    config.write_text(f"data: {{files: [{data[0]}]}}\npreset: tiny\nsteps: 2\npolicy: {{optim: {{batch_size: 4}}}}\n")
    result = _last_json(_run("training_step.py", "--config", str(config), "--data", *data, "--steps", "1",
                             "--rounds", "1", "--ddp-steps", "2"))
    assert result["batch"] == 4 and set(result["samples_per_s"]) == {"eager", "channels_last", "bf16"}
    assert abs(sum(result["shares"].values()) - 1.0) < 0.01
    assert result["shares"]["conv"] > 0 and result["shares"]["matmul"] > 0  # the image encoder, the transformers
    assert result["ddp"]["one_process"] > 0 and result["ddp"]["ddp_2x1_thread"] > 0


def test_render_scene_cost_of_two_randomised_episodes():
    from sdp_drake.state_files import state_file_lengths

    path = Path(__file__).resolve().parents[1] / "data" / "random" / "starts" / "push_block.hdf5"
    if not path.exists():
        pytest.skip("no committed data")
    result = _last_json(_run("render_scene_cost.py", str(path), "--episodes", "2"))
    assert result["episodes"] == 2 and result["ticks_per_episode"] == sum(state_file_lengths(path)[:2]) / 2
    assert 0.0 < result["tick_s"] < result["build_s"] and 0.0 < result["build_and_first_share"] < 1.0
