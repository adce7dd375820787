"""Instructions outside the tasks' phrasings find their task by meaning (the bundled MiniLM
sentence encoder) and their roles by the colour words; unrelated sentences find none.

The expected task and roles of each sentence are what a reader of models/tasks/tasks.yaml
would say it asks for, not anything the matcher computes."""

import json

import pytest

from sdp_drake.cli import main
from sdp_drake.systems.scene import instruction_task, main_job_instance
from sdp_drake.systems.tasks import MEANING_THRESHOLD, match_instruction, match_instruction_by_meaning


@pytest.mark.parametrize("text, task, roles, choices", [
    ("put the red cube in the bin", "block_in_bin", {"block": "red_block"}, {}),
    ("open the drawer please", "open_drawer", {}, {}),
    ("shut the drawer", "close_drawer", {}, {}),
    ("set the red block on the green block", "stack_blocks", {"block": "red_block", "base": "green_block"}, {}),
    ("nudge the yellow cube right", "push_block", {"block": "yellow_block"}, {"side": "right"}),
    ("put the green and the yellow cubes into the bin", "two_blocks_in_bin",
     {"block": "green_block", "block2": "yellow_block"}, {}),
])
def test_a_paraphrase_finds_its_task_and_roles(text, task, roles, choices):
    assert match_instruction(text) is None  # outside the phrasings: the exact matcher gives up
    found = match_instruction_by_meaning(text)
    assert found is not None and found.close, found
    assert (found.spec.name, found.roles, found.choices) == (task, roles, choices)
    assert found.phrasing in [t.format(**{r: b.split("_")[0] for r, b in roles.items()}, **choices)
                              for t in found.spec.instructions]


@pytest.mark.parametrize("text", ["what is the weather", "juggle the blocks", "paint the wall blue", "order a pizza"])
def test_an_unrelated_sentence_finds_no_task(text):
    found = match_instruction_by_meaning(text)
    assert found is None or found.similarity < MEANING_THRESHOLD


def test_instruction_task_tries_the_phrasings_first():
    exact, closest = instruction_task("Put the red block in the bin.")
    assert closest is None and exact[0].name == "block_in_bin" and exact[1] == {"block": "red_block"}
    (spec, roles, _), closest = instruction_task("put the red cube in the bin")
    assert spec.name == "block_in_bin" and roles == {"block": "red_block"} and closest.close
    matched, closest = instruction_task("what is the weather")
    assert matched is None and closest is not None and not closest.close


def test_the_main_job_checks_success_for_a_paraphrase():
    instance, matched = main_job_instance("put the red cube in the bin", seed=0)
    assert matched is not None and instance.spec.name == "block_in_bin"
    assert instance.roles == {"block": "red_block"} and instance.instruction == "put the red cube in the bin"
    assert instance.spec.success.predicate == "in_bin"
    free, none = main_job_instance("what is the weather", seed=0)
    assert none is None and free.spec.success.predicate == "never"


def test_sim_prints_the_match_and_its_similarity(tmp_path, capsys):
    out = tmp_path / "sim"
    code = main(["sim", "--instruction", "put the red cube in the bin", "--checkpoint", "expert",
                 "--time-limit", "0.3", "--out", str(out)])
    printed = capsys.readouterr().out
    assert "task: block_in_bin (block=red_block, by meaning: similarity 0." in printed, printed
    assert "outcome: failure" in printed and code == 1  # checked (not "no success check"); 0.3 s is too short
    summary = json.loads((out / "summary.json").read_text())
    assert summary["matched"] == "meaning" and MEANING_THRESHOLD <= summary["similarity"] <= 1.0
