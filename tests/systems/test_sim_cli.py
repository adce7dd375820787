"""The main job, `sdp-drake sim`, end to end (with the expert: quick and deterministic)."""

import json

import pytest

from sdp_drake.cli import main
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.systems.sdp_policy import SHIPPED_CHECKPOINT, _check_layout


def test_sim_with_the_expert_writes_timeline_and_recording(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["sim", "--instruction", "Open the drawer.", "--checkpoint", "expert", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "task: open_drawer" in printed and "outcome: success" in printed
    assert "skills: translate" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] and summary["skills"][0]["skill"] == "translate"
    assert (out / "skill_timeline.png").stat().st_size > 5000
    html = (out / "recording.html").read_text()
    assert "<html" in html.lower() and len(html) > 100_000  # the scene's meshes and the animation


def test_sim_with_an_unknown_instruction_says_so(tmp_path, capsys):
    from sdp_drake.policy.checkpoint import save_policy
    from sdp_drake.policy.config import make_config
    from sdp_drake.policy.model import SdpModel

    ckpt = save_policy(SdpModel(make_config("tiny", "sdp"), 8), tmp_path / "tiny.safetensors")
    code = main(["sim", "--instruction", "juggle the blocks", "--checkpoint", str(ckpt),
                 "--time-limit", "0.5", "--denoise-steps", "2", "--sigma-range", "0.1", "1", "--out", str(tmp_path / "sim")])
    assert code == 0
    assert "outside the trained instructions" in capsys.readouterr().out
    assert (tmp_path / "sim" / "skill_timeline.png").is_file()
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    assert summary["denoise_steps"] == 2 and summary["sigma_range"] == [0.1, 1.0]
    assert main(["sim", "--instruction", "open the drawer", "--checkpoint", str(ckpt), "--denoise-steps", "0",
                 "--out", str(tmp_path / "zero")]) == 2
    assert "--denoise-steps must be >= 1" in capsys.readouterr().err


def test_the_expert_refuses_an_unknown_instruction(tmp_path, capsys):
    assert main(["sim", "--instruction", "juggle", "--checkpoint", "expert", "--out", str(tmp_path / "s")]) == 2
    assert "only follows the tasks' instructions" in capsys.readouterr().err


def test_sim_refuses_a_non_empty_out_dir(tmp_path, capsys):
    (tmp_path / "x").write_text("")
    assert main(["sim", "--instruction", "open the drawer", "--checkpoint", "expert", "--out", str(tmp_path)]) == 2
    assert "not empty" in capsys.readouterr().err


@pytest.mark.skipif(not SHIPPED_CHECKPOINT.is_file(), reason="no shipped checkpoint in this checkout")
@pytest.mark.parametrize("name, variant", [("sdp_default", "sdp"), ("dp_default", "dp"), ("lcdp_scratch", "lcdp")])
def test_shipped_checkpoints_fit_the_station_as_their_variant(name, variant):
    path = SHIPPED_CHECKPOINT.with_name(f"{name}.safetensors")
    model = load_policy(path, variant=variant)
    _check_layout(model, chunk_size=10, origin=path)
    with pytest.raises(ValueError, match=variant):
        load_policy(path, variant="skill")
