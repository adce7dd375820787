"""``sdp-drake diagnose trace`` on expert episodes: the trace agrees with the physics of a grasp."""

import json

import numpy as np
import pytest

from sdp_drake.cli import main
from sdp_drake.systems.diagnose import trace
from sdp_drake.systems.tasks import BLOCK_SIZE


def test_expert_pick_trace_shows_the_grasp_and_the_lift():
    found = trace("expert", "pick_block", seed=100, index=0, threads=1)
    assert found["success"] and found["roles"].keys() == {"block"}
    ticks = found["ticks"]
    assert np.allclose(np.diff([t["t"] for t in ticks]), 0.1)
    start = np.array(ticks[0]["blocks"]["block"])
    assert start[2] == pytest.approx(BLOCK_SIZE / 2, abs=2e-3)  # resting on the table
    # When the expert starts closing the gripper, the TCP is over the block's centre, near its height.
    close = next(t for t in ticks if t["skill"] == "close the gripper")
    tcp, block = np.array(close["tcp"]), np.array(close["blocks"]["block"])
    assert np.linalg.norm(tcp[:2] - block[:2]) < 0.005 and abs(tcp[2] - block[2]) < 0.01
    # At the end the fingers hold the block (opening about its width) and it rode up with the TCP.
    end = ticks[-1]
    assert end["gripper"] == pytest.approx(BLOCK_SIZE, abs=0.006)
    lifted = np.array(end["blocks"]["block"])
    assert lifted[2] > start[2] + 0.05
    assert np.linalg.norm(np.array(end["tcp"]) - lifted) < 0.03


def test_trace_in_the_unseen_object_scene_follows_the_purple_block():
    found = trace("expert", "pick_block", seed=100, index=0, threads=1, generalization="unseen")
    assert found["roles"] == {"block": "purple_block"} and "purple block" in found["instruction"]
    assert found["success"]
    # The named block is the purple one that the expert lifted, not a block left on the table.
    assert found["ticks"][-1]["blocks"]["block"][2] > found["ticks"][0]["blocks"]["block"][2] + 0.05
    # The other blocks are traced under their names, and stayed on the table.
    others = set(found["ticks"][0]["blocks"]) - {"block"}
    assert others == {"green_block", "blue_block", "yellow_block"}
    assert all(abs(found["ticks"][-1]["blocks"][n][2] - BLOCK_SIZE / 2) < 2e-3 for n in others)


def test_trace_of_an_instruction_is_the_main_jobs_episode(tmp_path, capsys):
    """With an instruction the trace (run through the CLI) is the episode `sdp-drake sim --seed S`
    runs: the same outcome, duration and skill sequence as sim's summary for that seed (not the
    evaluation episode derived from it), with the instruction's block traced."""
    from sdp_drake.skills import SKILLS
    from sdp_drake.systems.sim_cli import skill_segments

    said = "put the red block in the bin"
    assert main(["sim", "--instruction", said, "--checkpoint", "expert", "--seed", "2", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    capsys.readouterr()
    assert main(["diagnose", "trace", "--checkpoint", "expert", "--instruction", said, "--seed", "2",
                 "--threads", "1", "--every", "10"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    found = json.loads(lines[-1])
    assert found["roles"] == {"block": "red_block"} and found["success"] and found["task"] == "block_in_bin"
    assert found["duration_s"] == pytest.approx(summary["duration_s"], abs=0.01)
    # a header, one line per 10 ticks, the JSON
    assert lines[0].startswith("block_in_bin seed 2 episode None") and len(lines) == 2 + -(-len(found["ticks"]) // 10)
    t = np.array([tick["t"] for tick in found["ticks"]])
    skills = np.array([SKILLS.index(tick["skill"]) for tick in found["ticks"]])
    assert [SKILLS[s] for *_, s in skill_segments(t, skills)] == [s["skill"] for s in summary["skills"]]
    other = trace("expert", "block_in_bin", seed=2, threads=1)  # the evaluation episode of seed 2
    assert other["ticks"][0]["blocks"]["block"] != found["ticks"][0]["blocks"]["block"]


@pytest.mark.parametrize("extra, message", [
    (["--instruction", "juggle the blocks"], "none of the tasks' instructions"),
    (["--instruction", "put the red block in the bin", "--generalization", "unseen"], "default scene"),
])
def test_trace_refuses_what_it_cannot_run_in_one_line(capsys, extra, message):
    assert main(["diagnose", "trace", "--checkpoint", "expert", "--seed", "0", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and err.startswith("sdp-drake diagnose: error:"), err


def test_skill_gain_and_guidance_write_the_checkpoints_they_name(tiny_checkpoint, tmp_path, capsys):
    """The two verbs write a checkpoint that differs from the input only where they say: the
    skill FFN's output head scaled, or the guidance weight in the config."""
    from sdp_drake.policy.checkpoint import load_policy

    gained, guided = tmp_path / "gain.safetensors", tmp_path / "guided.safetensors"
    assert main(["diagnose", "skill-gain", "--checkpoint", str(tiny_checkpoint), "--gain", "3",
                 "--out", str(gained)]) == 0
    assert main(["diagnose", "skill-guidance", "--checkpoint", str(tiny_checkpoint), "--weight", "2.5",
                 "--out", str(guided)]) == 0
    before, after_gain, after_guidance = (load_policy(p) for p in (tiny_checkpoint, gained, guided))
    head = before.dit.hyper.head2.weight
    assert np.allclose(after_gain.dit.hyper.head2.weight.detach(), 3 * head.detach())
    assert after_guidance.cfg.model.skill_guidance == 2.5 and after_gain.cfg == before.cfg
    assert all(np.array_equal(a.detach(), b.detach())
               for a, b in zip(before.state_dict().values(), after_guidance.state_dict().values()))
    capsys.readouterr()
    assert main(["diagnose", "skill-guidance", "--checkpoint", str(tiny_checkpoint), "--weight", "2",
                 "--out", str(guided)]) == 2
    err = capsys.readouterr().err.strip()
    assert "already exists" in err and len(err.splitlines()) == 1, err


def test_chunk_skills_counts_the_labelled_chunks_that_move_as_their_skill(tmp_path, capsys):
    """A 5 cm rise over 10 ticks labelled "move up", then 10 still ticks labelled "translate": a
    chunk from k ticks into the rise ends at its top, rising 5 - k/2 cm (>= 2 cm: k <= 6)."""
    import h5py

    from sdp_drake.skills import SKILLS
    from sdp_drake.state_files import PER_TICK, StateDemo, write_packed

    n = 20
    actions = np.zeros((n, 7))
    actions[:, 0], actions[:, 2], actions[:, 6] = 0.4, 0.2 + 0.005 * np.minimum(np.arange(1, n + 1), 10), 0.07
    arrays = {name: np.zeros((n, 2), np.float32) for name in PER_TICK if name.startswith("obs/")}
    arrays |= {"actions": actions, "render_positions": np.zeros((n, 3)), "rewards": np.zeros(n),
               "dones": np.zeros(n, np.uint8),
               "skills": np.r_[np.full(10, SKILLS.index("move up")), np.full(10, SKILLS.index("translate"))]}
    with h5py.File(tmp_path / "states.hdf5", "w") as f:
        write_packed(f, {}, [StateDemo(0, arrays, np.zeros(6), {"task": "pick_block"})])
    assert main(["diagnose", "chunk-skills", "--data", str(tmp_path), "--out", str(tmp_path / "c.json")]) == 0
    found = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert found == json.loads((tmp_path / "c.json").read_text())
    rows = found["skills"]["per_skill"]
    assert (rows["move up"]["steered"], rows["move up"]["branches"]) == (7, 10)
    assert (rows["translate"]["steered"], rows["translate"]["branches"]) == (0, 10)  # it stands still
    assert found["forced_skills"]["overall"]["branches"] == 0  # no excursion in the file
