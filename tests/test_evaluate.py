"""The evaluator end to end, kept small: the scripted expert (cameras off where possible) and a
tiny randomly initialised policy for the paths that need a learned model."""

import base64
import json
import re

import numpy as np
import pytest
import torch

from sdp_drake.cli import main
from sdp_drake.skills import NUM_SKILLS, SKILLS
from sdp_drake.systems import evaluate as ev
from sdp_drake.systems.scenario import load_scenario
from sdp_drake.systems.tasks import load_task

torch.set_num_threads(1)


def _html_payload(path) -> bytes:
    """Meshcat's static HTML embeds the scene as base64 msgpack blobs."""
    text = path.read_text()
    assert text.lstrip().startswith("<")
    return b"".join(base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", text))


def test_cli_expert_tables_timeline_html(tmp_path, capsys):
    out = tmp_path / "eval"
    rc = main(["eval", "--checkpoint", "expert", "--tasks", "pick_block", "--episodes", "1", "--seeds", "0", "1",
               "--workers", "2", "--out", str(out), "--timeline", "--html", "--skill-analysis", "--no-progress"])
    assert rc == 0
    res = json.loads((out / "results.json").read_text())
    task = res["tasks"]["pick_block"]
    per_seed = task["success_rate"]["per_seed"]
    assert set(per_seed) == {"0", "1"} and len(task["episodes"]) == 2
    for e in task["episodes"]:
        assert per_seed[str(e["seed"])] == float(e["success"])
    assert task["success_rate"]["mean"] == pytest.approx(np.mean(list(per_seed.values())))
    assert res["average"]["mean"] == pytest.approx(task["success_rate"]["mean"])
    assert task["success_rate"]["mean"] == 1.0  # the expert solves pick_block
    # The expert's own labels are its ground truth: perfect agreement.
    sa = task["skill_analysis"]
    assert sa["agreement"] == 1.0 and sa["nmi"] == pytest.approx(1.0) and sa["ticks"] > 20
    md = (out / "results.md").read_text()
    assert "| pick_block | 100.0 ± 0.0 | 100.0 | 100.0 |" in md and "Agreement" in md
    assert md in capsys.readouterr().out
    # Artefacts for the first episode of the first seed only.
    arts = task["episodes"][0]["artefacts"]
    assert sorted(p.name for p in (out / "episodes").iterdir()) == ["pick_block_s0_e0.html",
                                                                    "pick_block_s0_e0_timeline.png"]
    assert arts["timeline"].endswith("_timeline.png") and task["episodes"][1]["artefacts"] == {}
    payload = _html_payload(out / "episodes" / "pick_block_s0_e0.html")
    for name in (b"red_block", b"drawer_cabinet", b"animation"):
        assert name in payload


def test_chain_mode_expert(tmp_path):
    res = ev.evaluate("expert", [], 0, [0], tmp_path / "chains", chains=1, progress=False)
    c = res["chains"]
    rates = [s["mean"] for s in c["in_a_row"]]
    assert len(rates) == 5 and all(a >= b for a, b in zip(rates, rates[1:]))
    (chain,) = c["rollouts"]
    planned = chain["planned"]
    assert len(planned) == 5 and all(a != b for a, b in zip(planned, planned[1:]))
    assert chain["completed"] >= 1, chain  # the expert does at least the first subtask without reset
    assert c["average_length"]["mean"] == chain["completed"] == sum(rates)
    assert "Avg. Len." in (tmp_path / "chains" / "results.md").read_text()


def test_chain_sampling_respects_the_scene():
    rng = np.random.default_rng(1)
    for _ in range(50):
        steps = ev.sample_chain(rng, ["red_block", "green_block", "blue_block", "yellow_block"])
        drawer, gone = False, set()
        for a, b in zip(steps, steps[1:]):
            assert a.task != b.task
        for s in steps:
            assert not set(s.roles.values()) & gone
            if s.task in ("block_in_bin", "stack_blocks"):
                gone |= set(s.roles.values())
            assert s.task != ("close_drawer" if not drawer else "open_drawer")
            drawer = {"open_drawer": True, "close_drawer": False}.get(s.task, drawer)
    assert ev.chain_summary([0, 2, 5, 5]) == {"in_a_row": [0.75, 0.75, 0.5, 0.5, 0.5], "average_length": 3.0}
    with pytest.raises(ValueError, match="chain"):
        ev.sample_chain(rng, [], ["close_drawer"])


def test_generalization_instances():
    unseen = ev.scene_of(load_scenario(ev.GENERALIZATIONS["unseen"]))
    assert unseen.unseen == ("purple_block",) and "red_block" not in unseen.blocks
    for seed in range(10):
        inst = ev.make_instance(load_task("stack_blocks"), seed, unseen)
        assert inst.roles["block"] == "purple_block" and "purple" in inst.instruction
        assert len(set(inst.roles.values())) == 2
    distract = ev.scene_of(load_scenario(ev.GENERALIZATIONS["distractors"]))
    assert distract.distractors == ("purple_block", "orange_cylinder") and not distract.unseen
    for seed in range(10):
        inst = ev.make_instance(load_task("push_block"), seed, distract)
        assert set(distract.distractors) <= set(inst.block_poses) and set(inst.roles.values()) <= set(distract.blocks)
        for d in distract.distractors:
            p = inst.block_poses[d].translation()[:2]
            assert min(np.linalg.norm(p - inst.block_poses[b].translation()[:2]) for b in distract.blocks) >= 0.09


def test_expert_picks_the_unseen_object():
    spec = ev.PolicySpec("expert", ev.GENERALIZATIONS["unseen"])
    rec = ev.run_eval_episode(spec, "pick_block", 0, 0)
    assert rec["roles"]["block"] == "purple_block" and rec["success"], rec


def test_learned_policy_forced_skill_video_and_gt(tiny_checkpoint, tmp_path):
    res = ev.evaluate(tiny_checkpoint, ["pick_block"], 1, [3], tmp_path / "tiny", time_limit=1.5,
                      timeline=True, video="avi", skill_analysis=True, force_skill_at=0.5, progress=False)
    assert res["config"]["policy"] == "sdp" and not res["errors"]
    assert res["config"]["execute_steps"] == 10  # the default scenario executes whole chunks
    assert res["config"]["denoise_steps"] is None  # the checkpoint's own
    # --denoise-steps reaches the policy of the workers' loops (and keys them: the default one is another)
    assert ev.closed_loop(ev.PolicySpec(str(tiny_checkpoint), denoise_steps=2)).policy.denoise_steps == 2
    assert ev.closed_loop(ev.PolicySpec(str(tiny_checkpoint))).policy.denoise_steps is None
    assert ev.closed_loop(ev.PolicySpec(str(tiny_checkpoint), sigma_range=(0.1, 1.0))).policy.sigma_range == (0.1, 1.0)
    assert res["config"]["sigma_range"] is None
    (episode,) = res["tasks"]["pick_block"]["episodes"]
    assert episode["ticks"] == 15 and not episode["success"]
    import cv2

    cap = cv2.VideoCapture(episode["artefacts"]["video"])
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 15
    cap.release()
    assert 0.0 <= res["tasks"]["pick_block"]["skill_analysis"]["agreement"] <= 1.0
    (forced,) = res["forced_skill"]
    branches = forced["branches"]
    assert [b["forced"] for b in branches] == list(range(NUM_SKILLS))
    # The override reaches the router: the policy reports the forced skill...
    assert [b["reported"] for b in branches] == list(range(NUM_SKILLS))
    assert [b["forced_name"] for b in branches] == list(SKILLS)
    # ...from the same state and sampler seed, and the skill changes the commanded motion.
    assert len({b["emitted_at_s"] for b in branches}) == 1
    commanded = np.array([b["commanded_dp"] for b in branches])
    assert np.ptp(commanded, axis=0).max() > 5e-5  # a random model: small, but not identical
    assert "Forced skills" in (tmp_path / "tiny" / "results.md").read_text()


def test_bad_input_is_one_line(tmp_path, capsys):
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("")
    cases = [
        (["--checkpoint", "expert", "--tasks", "juggle"], "unknown task 'juggle'"),
        (["--checkpoint", str(tmp_path / "nope.safetensors"), "--tasks", "pick_block"], "does not exist"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--out", str(full)], "not an empty directory"),
        (["--checkpoint", "expert", "--chains", "1", "--chain-tasks", "pick_block"], "cannot be chained"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--force-skill-at", "1"], "learned policy"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--execute-steps", "11"], "execute_steps must be in"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--denoise-steps", "0"], "denoise_steps must be >= 1"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--sigma-range", "2.5", "0.05"], "0 < sigma_min < sigma_max"),
    ]
    for extra, message in cases:
        argv = ["eval", "--episodes", "1", "--no-progress"] + extra
        if "--out" not in extra:
            argv += ["--out", str(tmp_path / "o")]
        assert main(argv) == 2, extra
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists()
