"""scripts/trace_episode.py on an expert episode: the trace agrees with the physics of a grasp."""

import numpy as np
import pytest

from sdp_drake.systems.tasks import BLOCK_SIZE


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("trace_episode")


def test_expert_pick_trace_shows_the_grasp_and_the_lift(script):
    found = script.trace("expert", "pick_block", seed=100, index=0, threads=1)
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


def test_trace_in_the_unseen_object_scene_follows_the_purple_block(script):
    found = script.trace("expert", "pick_block", seed=100, index=0, threads=1, generalization="unseen")
    assert found["roles"] == {"block": "purple_block"} and "purple block" in found["instruction"]
    assert found["success"]
    # The named block is the purple one that the expert lifted, not a block left on the table.
    assert found["ticks"][-1]["blocks"]["block"][2] > found["ticks"][0]["blocks"]["block"][2] + 0.05
    # The other blocks are traced under their names, and stayed on the table.
    others = set(found["ticks"][0]["blocks"]) - {"block"}
    assert others == {"green_block", "blue_block", "yellow_block"}
    assert all(abs(found["ticks"][-1]["blocks"][n][2] - BLOCK_SIZE / 2) < 2e-3 for n in others)


def test_trace_of_an_instruction_is_the_main_jobs_episode(script, tmp_path):
    """With an instruction the trace runs the episode `sdp-drake sim --seed S` runs: the same
    outcome, duration and skill sequence as sim's summary for that seed (not the evaluation
    episode derived from it), with the instruction's block traced."""
    import json

    from sdp_drake.cli import main
    from sdp_drake.skills import SKILLS
    from sdp_drake.systems.sim_cli import skill_segments

    said = "put the red block in the bin"
    assert main(["sim", "--instruction", said, "--checkpoint", "expert", "--seed", "2", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    found = script.trace("expert", None, seed=2, threads=1, instruction=said)
    assert found["roles"] == {"block": "red_block"} and found["success"] and found["task"] == "block_in_bin"
    assert found["duration_s"] == pytest.approx(summary["duration_s"], abs=0.01)
    t = np.array([tick["t"] for tick in found["ticks"]])
    skills = np.array([SKILLS.index(tick["skill"]) for tick in found["ticks"]])
    assert [SKILLS[s] for *_, s in skill_segments(t, skills)] == [s["skill"] for s in summary["skills"]]
    other = script.trace("expert", "block_in_bin", seed=2, threads=1)  # the evaluation episode of seed 2
    assert other["ticks"][0]["blocks"]["block"] != found["ticks"][0]["blocks"]["block"]
