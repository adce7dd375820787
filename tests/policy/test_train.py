"""`sdp-drake train` end to end, resume semantics and checkpoint errors."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from sdp_drake.cli import main
from sdp_drake.policy.checkpoint import CheckpointError, load_policy, load_weights_into, read_metadata
from sdp_drake.policy.config import make_config
from sdp_drake.policy.model import SdpModel
from sdp_drake.policy.train import learning_rate

TINY = ["preset=tiny", "--no-progress", "policy.optim.batch_size=4"]


def _train(data: Path, out: Path, *extra: str) -> int:
    return main(["train", "--data", str(data), "--out", str(out), *TINY, *extra])


def test_train_cli_writes_loadable_policy(demo_file: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert _train(demo_file, out, "steps=6", "policy.run.checkpoint_every=3", "policy.run.log_every=2") == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["steps"] == 6
    log = json.loads((out / "log.json").read_text())
    assert [e["step"] for e in log["entries"]] == [2, 4, 6]
    assert all(np.isfinite(e["loss"]) for e in log["entries"])
    # the optimiser ran at the scheduled rate: warm-up of 2 steps, then a cosine to 0 at step 6
    cfg = make_config("tiny", "sdp", steps=6)
    assert [e["lr"] for e in log["entries"]] == pytest.approx([learning_rate(cfg, s - 1) for s in (2, 4, 6)])
    assert sum(log["entries"][0]["skill_usage"]) == 2 * 4  # router choices of 2 steps x batch 4
    meta = read_metadata(out / "policy.safetensors")
    assert meta["variant"] == "sdp" and meta["step"] == "6" and meta["format_version"] == "1"

    policy = load_policy(out / "policy.safetensors", variant="sdp")
    assert (policy.image_size, policy.proprio_dim, policy.chunk_size, policy.action_dim) == (32, 8, 10, 7)
    assert policy.cameras == ("static", "wrist")
    img = np.random.default_rng(0).integers(0, 255, (128, 128, 3), dtype=np.uint8)
    actions, skill, scores = policy.predict_chunk(img, img, np.zeros(8), "put the red cube in the bowl",
                                                  generator=torch.Generator().manual_seed(0))
    assert actions.shape == (10, 7) and 0 <= skill < 8 and scores.shape == (8,)
    assert abs(scores.sum() - 1) < 1e-5 and skill == int(np.argmax(scores))
    # predictions stay inside the data's action range (min/max normalisation, clamped)
    lo, hi = policy.normalizers["actions"].low, policy.normalizers["actions"].high
    assert np.all(actions >= lo - 1e-4) and np.all(actions <= hi + 1e-4)
    forced, forced_skill, _ = policy.predict_chunk(img, img, np.zeros(8), "x", skill_override=(skill + 1) % 8)
    assert forced_skill == (skill + 1) % 8

    # an existing run is not overwritten
    with pytest.raises(FileExistsError):
        from sdp_drake.policy.train import TrainJob, train

        train(TrainJob.from_data([demo_file], overrides=["preset=tiny", "steps=1"]), out)
    assert _train(demo_file, out, "steps=1") == 2  # CLI reports it as a one-line error


def test_threads_flag_sets_torchs_thread_count(demo_file: Path, tmp_path: Path) -> None:
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert _train(demo_file, tmp_path / "t", "steps=1", "threads=1") == 0
        assert torch.get_num_threads() == 1
        assert _train(demo_file, tmp_path / "u", "steps=1", "threads=0") == 2
    finally:
        torch.set_num_threads(before)


def test_resume_equals_uninterrupted(demo_file: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    assert _train(demo_file, a, "steps=4", "--variant", "skill", "seed=3") == 0
    assert _train(demo_file, b, "steps=2", "--variant", "skill", "seed=3") == 0
    assert _train(demo_file, b, "steps=4", "--variant", "skill", "--resume") == 0  # keeps seed 3
    sa = torch.load(a / "train_state.pt", weights_only=False)
    sb = torch.load(b / "train_state.pt", weights_only=False)
    assert sa["step"] == sb["step"] == 4
    for k in sa["model"]:
        assert torch.equal(sa["model"][k], sb["model"][k]), k
        assert torch.equal(sa["ema"][k], sb["ema"][k]), k
    assert _train(demo_file, b, "steps=5", "--variant", "skill", "--resume", "seed=4") == 2
    # resuming under a different variant is refused with a clear error
    with pytest.raises(CheckpointError, match="wrong variant"):
        from sdp_drake.policy.train import TrainJob, train

        train(TrainJob.from_data([demo_file], "dp", ["steps=5"]), b, resume=True)


def _warm_restart(data: Path, tmp_path: Path, variant: str, steps: int, change: str) -> tuple[dict, dict]:
    """Runs a (3 steps), then b (``steps``) from a's weights with ``policy.change``; their states."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert _train(data, a, "steps=3", "--variant", variant) == 0
    assert _train(data, b, f"steps={steps}", "--variant", variant, f"init={a}", f"policy.{change}") == 0
    return (torch.load(a / "train_state.pt", weights_only=False), torch.load(b / "train_state.pt", weights_only=False))


def test_init_starts_a_new_run_from_earlier_weights(demo_file: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    # steps=0: the new run saves the state it starts from, which must be a's weights
    sa, sb = _warm_restart(demo_file, tmp_path, "skill", 0, "optim.skill_label_weight=0.5")
    assert sb["step"] == 0 and sb["config"]["optim"]["skill_label_weight"] == 0.5 != sa["config"]["optim"]["skill_label_weight"]
    assert sb["normalizers"] == sa["normalizers"]
    for k in sa["model"]:
        assert torch.equal(sa["model"][k], sb["model"][k]), k
        assert torch.equal(sa["ema"][k], sb["ema"][k]), k
    assert json.loads((b / "log.json").read_text())["init"] == {"from": str(a), "step": 3, "new_parameters": []}
    # a field that adds parameters may change: the shared ones load, the new ones are listed
    assert _train(demo_file, tmp_path / "k", "steps=0", "--variant", "skill", f"init={a}",
                  "policy.model.keypoints=3") == 0
    sk = torch.load(tmp_path / "k" / "train_state.pt", weights_only=False)
    new = json.loads((tmp_path / "k" / "log.json").read_text())["init"]["new_parameters"]
    assert set(new) == set(sk["model"]) - set(sa["model"]) and any("keypoint_maps" in k for k in new)
    for k in sa["model"]:
        assert torch.equal(sa["model"][k], sk["model"][k]), k
    for k in new:
        assert torch.equal(sk["ema"][k], sk["model"][k]), k
    from sdp_drake.policy.train import TrainJob, train

    with pytest.raises(CheckpointError, match="not in this model"):  # nor can one drop parameters
        train(TrainJob.from_data([demo_file], "skill", ["steps=1", f"init={tmp_path / 'k'}",
                                                        "policy.model.keypoints=0"]), tmp_path / "e")

    with pytest.raises(CheckpointError, match="do not fit"):  # an architecture change cannot warm-start
        train(TrainJob.from_data([demo_file], "skill", ["steps=1", f"init={a}", "policy.model.width=48"]), tmp_path / "c")
    with pytest.raises(CheckpointError, match="wrong variant"):
        train(TrainJob.from_data([demo_file], "dp", ["steps=1", f"init={a}"]), tmp_path / "d")
    with pytest.raises(ValueError, match="one of them"):
        train(TrainJob.from_data([demo_file], "skill", ["steps=4", f"init={a}"]), a, resume=True)


def test_init_from_a_policy_checkpoint(demo_file: Path, tmp_path: Path) -> None:
    """``init=FILE.safetensors`` (e.g. the shipped fp16 checkpoint): its EMA weights start
    both the raw and the EMA weights, upcast to float32, with its config and statistics."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert _train(demo_file, a, "steps=3", "--variant", "skill", "fp16_export=true") == 0
    policy = a / "policy.safetensors"
    assert _train(demo_file, b, "steps=0", "--variant", "skill", f"init={policy}") == 0
    sa = torch.load(a / "train_state.pt", weights_only=False)
    sb = torch.load(b / "train_state.pt", weights_only=False)
    for k, v in sa["ema"].items():
        want = v.half().to(v.dtype) if v.is_floating_point() else v
        assert torch.equal(sb["model"][k], want) and torch.equal(sb["ema"][k], want), k
    assert sb["normalizers"] == sa["normalizers"]
    assert {**sb["config"], "run": {**sb["config"]["run"], "steps": 3}} == sa["config"]
    assert json.loads((b / "log.json").read_text())["init"] == {"from": str(policy), "step": 3, "new_parameters": []}
    from sdp_drake.policy.train import TrainJob, train

    with pytest.raises(CheckpointError, match="wrong variant"):
        train(TrainJob.from_data([demo_file], "dp", ["steps=1", f"init={policy}"]), tmp_path / "d")


def test_init_adds_the_auxiliary_state_head(demo_file: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    sa, sb = _warm_restart(demo_file, tmp_path, "lcdp", 5, "model.aux_state_columns=[0, 2]")
    log = json.loads((b / "log.json").read_text())
    assert set(log["init"]["new_parameters"]) == set(sb["model"]) - set(sa["model"])
    assert all(k.startswith("state_head.") for k in log["init"]["new_parameters"])
    # the earlier run's statistics are kept; those of the new targets are fitted on the data
    assert {k: v for k, v in sb["normalizers"].items() if k != "aux"} == sa["normalizers"]
    assert len(sb["normalizers"]["aux"]["offset"]) == 2
    assert all(math.isfinite(e["aux"]) for e in log["entries"]) and "aux" not in json.loads(
        (a / "log.json").read_text())["entries"][-1]
    assert load_policy(b / "policy.safetensors").state_head is not None
    assert _train(demo_file, b, "--resume", "data.aux_blocks=true") == 2  # refused on a resumed run


def test_init_adds_the_instructed_target_head(demo_file: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    assert _train(demo_file, a, "steps=3", "--variant", "lcdp", "policy.model.aux_state_columns=[0, 1]") == 0
    assert _train(demo_file, b, "steps=4", "--variant", "lcdp", f"init={a}",
                  'policy.model.target_blocks=["red"]') == 0
    new = json.loads((b / "log.json").read_text())["init"]["new_parameters"]
    assert new and all(k.startswith(("target_head.", "target_cond.")) for k in new)
    sb = torch.load(b / "train_state.pt", weights_only=False)
    assert len(sb["normalizers"]["target"]["offset"]) == 4  # (x, y) for each of the two slots
    assert all(math.isfinite(e["target"]) for e in json.loads((b / "log.json").read_text())["entries"])
    assert load_policy(b / "policy.safetensors").target_head is not None
    assert _train(demo_file, tmp_path / "c", "steps=1", "data.instructed_target=true") == 2  # needs aux_blocks


def test_target_yaw_widens_the_instructed_target(demo_file: Path, tmp_path: Path) -> None:
    """With target_yaw_columns each of the two target slots is 4 numbers, (x, y, cos 4 yaw,
    sin 4 yaw): head, condition, statistics and the exported policy all carry 8."""
    out = tmp_path / "yaw"
    assert _train(demo_file, out, "steps=3", "--variant", "lcdp", "policy.model.aux_state_columns=[0, 1]",
                  'policy.model.target_blocks=["red"]', "policy.model.target_yaw_columns=[0, 1, 2, 0]") == 0
    state = torch.load(out / "train_state.pt", weights_only=False)
    assert len(state["normalizers"]["target"]["offset"]) == 8
    assert all(math.isfinite(e["target"]) for e in json.loads((out / "log.json").read_text())["entries"])
    policy = load_policy(out / "policy.safetensors")
    assert policy.cfg.model.target_slot_dims == 4 and policy.target_cond[0].in_features == 8
    assert _train(demo_file, tmp_path / "c", "steps=1", "data.target_yaw=true") == 2  # needs instructed_target


def test_killed_run_resumes_from_last_checkpoint(demo_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "sdp_drake.cli", "train", "--data", str(demo_file), "--out", str(out), *TINY,
           "--variant", "dp", "steps=1000000", "policy.run.checkpoint_every=3"]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        deadline = time.time() + 120
        while not (out / "train_state.pt").exists():
            assert proc.poll() is None and time.time() < deadline, "training did not start"
            time.sleep(0.05)
        time.sleep(0.3)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    saved = torch.load(out / "train_state.pt", weights_only=False)["step"]
    assert saved > 0 and saved % 3 == 0
    # never a partial file; one interval behind only if the kill fell between the two renames
    # (staged_replace: train_state.pt is replaced first, so the resume loses nothing)
    assert read_metadata(out / "policy.safetensors")["step"] in (str(saved), str(saved - 3))
    assert _train(demo_file, out, "--variant", "dp", "--resume", f"steps={saved + 2}") == 0
    log = json.loads((out / "log.json").read_text())
    assert torch.load(out / "train_state.pt", weights_only=False)["step"] == saved + 2
    assert read_metadata(out / "policy.safetensors")["step"] == str(saved + 2)
    assert log["entries"] == sorted(log["entries"], key=lambda e: e["step"])


def test_staged_replace_writes_all_files_or_none(tmp_path: Path) -> None:
    from sdp_drake.policy.checkpoint import staged_replace

    a, b = tmp_path / "a.pt", tmp_path / "b.safetensors"
    a.write_text("old a")
    b.write_text("old b")
    with pytest.raises(RuntimeError):
        with staged_replace(a, b) as (ta, tb):
            ta.write_text("new a")
            raise RuntimeError("killed while writing the second file")
    assert (a.read_text(), b.read_text()) == ("old a", "old b")
    with staged_replace(a, b) as (ta, tb):
        ta.write_text("new a")
        tb.write_text("new b")
        assert (a.read_text(), b.read_text()) == ("old a", "old b")  # nothing visible before the end
    assert (a.read_text(), b.read_text()) == ("new a", "new b")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["a.pt", "b.safetensors"]  # no temporaries left


def test_checkpoint_errors(demo_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _train(demo_file, out, "steps=1", "--variant", "lcdp") == 0
    ckpt = out / "policy.safetensors"
    wrong = SdpModel(make_config("tiny", "dp"), proprio_dim=8)
    with pytest.raises(CheckpointError, match="holds a 'lcdp' policy, not 'dp'"):
        load_weights_into(wrong, ckpt)
    with pytest.raises(CheckpointError, match="wrong variant"):
        load_policy(ckpt, variant="sdp")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"this is not a checkpoint at all" * 10)
    with pytest.raises(CheckpointError, match="not an sdp-drake policy checkpoint"):
        load_policy(junk)
    from safetensors.torch import save_file

    other = tmp_path / "other.safetensors"
    save_file({"w": torch.zeros(2)}, str(other))
    with pytest.raises(CheckpointError, match="not an sdp-drake policy checkpoint"):
        load_policy(other)
    with pytest.raises(FileNotFoundError):
        load_policy(tmp_path / "missing.safetensors")
    # fp16 export loads back into fp32 weights close to the original
    half = tmp_path / "half"
    assert _train(demo_file, half, "steps=1", "--variant", "lcdp", "fp16_export=true") == 0
    assert read_metadata(half / "policy.safetensors")["dtype"] == "float16"
    p16, p32 = load_policy(half / "policy.safetensors"), load_policy(ckpt)
    sd16, sd32 = p16.state_dict(), p32.state_dict()  # same seed, same single step
    for k in sd32:
        assert sd16[k].dtype == sd32[k].dtype
        assert torch.allclose(sd16[k].float(), sd32[k].float(), rtol=2e-3, atol=1e-4), k
    assert main(["train", "--data", str(tmp_path / "nope.hdf5"), "--out", str(tmp_path / "x"), *TINY]) == 2


def test_start_weight_oversamples_the_first_chunk_of_each_episode() -> None:
    from sdp_drake.policy.train import sample_indices

    # 10 episodes of 50 ticks, chunk 10: a fifth of the samples are early ones
    early = torch.tensor(([True] * 10 + [False] * 40) * 10)
    weights = torch.where(early, 4.0, 1.0)
    g = torch.Generator().manual_seed(0)
    drawn = torch.cat([sample_indices(500, 32, g, weights) for _ in range(300)])
    # closed form: 4 * 100 / (4 * 100 + 400) = 0.5 of the draws (without replacement, slightly less)
    assert 0.46 < early[drawn].float().mean().item() < 0.52
    uniform = torch.cat([sample_indices(500, 32, g) for _ in range(300)])
    assert 0.17 < early[uniform].float().mean().item() < 0.23
    assert len(set(sample_indices(500, 32, g, weights).tolist())) == 32  # no repeats within a batch


def test_learning_rate_schedule_closed_form() -> None:
    cfg = make_config("tiny", "sdp", lr=2e-3, lr_warmup_steps=10, steps=110)
    assert learning_rate(cfg, 0) == pytest.approx(2e-4)  # linear warm-up from lr / warmup
    assert learning_rate(cfg, 9) == pytest.approx(2e-3)
    assert learning_rate(cfg, 10) == pytest.approx(2e-3)  # cosine starts at the peak
    assert learning_rate(cfg, 60) == pytest.approx(1e-3)  # half way down: cos(pi / 2) = 0
    assert learning_rate(cfg, 110) == pytest.approx(0.0, abs=1e-12)
    rates = [learning_rate(cfg, s) for s in range(10, 111)]
    assert all(a >= b for a, b in zip(rates, rates[1:]))
    flat = make_config("tiny", "sdp", lr=2e-3, lr_warmup_steps=10, steps=110, lr_schedule="constant")
    assert learning_rate(flat, 100) == 2e-3
    with pytest.raises(ValueError, match="lr_schedule"):
        make_config("tiny", "sdp", lr_schedule="linear")


def test_bf16_autocast_runs_the_products_in_bfloat16_and_keeps_the_loss(demo_file: Path) -> None:
    from sdp_drake.policy.data import DemoDataset, load_episodes
    from sdp_drake.policy.train import Ema, initial_model, make_optimizer, train_step

    losses, dtypes = {}, {}
    for autocast in ("none", "bf16"):
        cfg = make_config("tiny", "sdp", batch_size=4, autocast=autocast)
        dataset = DemoDataset(load_episodes([demo_file], cfg), cfg)
        model = initial_model(cfg, dataset.proprio_dim, 0, dataset.normalizers)
        seen: set[torch.dtype] = set()
        hooks = [m.register_forward_hook(lambda _m, _i, out, seen=seen: seen.add(out.dtype))
                 for m in model.modules() if isinstance(m, torch.nn.Linear)]
        opt, ema = make_optimizer(model, cfg), Ema(model, cfg.optim.ema_decay, cfg.optim.ema_warmup)
        losses[autocast] = float(train_step(model, model, opt, ema, dataset, 0)["loss"])
        dtypes[autocast] = seen
        for hook in hooks:
            hook.remove()
        assert all(p.dtype == torch.float32 for p in model.parameters())  # autocast leaves the weights float32
    assert dtypes == {"none": {torch.float32}, "bf16": {torch.bfloat16}}
    # the same model, batch and noise: bfloat16's 8-bit mantissa moves the loss by well under 5%
    assert losses["bf16"] == pytest.approx(losses["none"], rel=0.05)
