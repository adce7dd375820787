"""Randomised training scenes (systems/scene.py) through the expert's episodes: what the
camera sees changes, the task instance does not, and the labels follow the drawn words."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import yaml

from sdp_drake.data_recipe import CollectJob
from sdp_drake.data_recipe import SceneRandomization
from sdp_drake.systems.expert_episode import run_expert_episode
from sdp_drake.systems.scenario import load_scenario, scenario_with
from sdp_drake.systems.scene import (
    DISTRACTOR_SHAPES,
    HELD_OUT_COLOURS,
    HELD_OUT_PHRASINGS_FILE,
    PHRASINGS_FILE,
    TRAINING_PALETTE,
    phrasing_bank,
    randomize_scene,
)
from sdp_drake.systems.station import block_state_layout, build_station, free_body_position_columns
from sdp_drake.systems.tasks import TASKS_FILE, load_task, load_task_file

BLOCKS = list(load_task_file().blocks)


def _start(task: str, seed: int, **randomize):
    ep = run_expert_episode(task, seed, max_seconds=0.3, randomize=randomize or None)
    assert ep is not None
    return ep


def test_randomised_scene_keeps_the_seeds_task_instance() -> None:
    """Roles and layout come from the task's stream: the blocks start where the plain scene has them."""
    plain = _start("stack_blocks", 5)
    painted = _start("stack_blocks", 5, colours=True, distractors=2, lighting=True)
    layout = block_state_layout()
    cols = [c for b in layout for c in (*b["quaternion"], *b["xy"])]
    assert np.array_equal(plain.states[0, cols], painted.states[0, cols])
    assert plain.named_blocks == painted.named_blocks  # the same bodies bound to the roles
    assert plain.states.shape[1] + 2 * 13 == painted.states.shape[1]  # two free bodies more: 7 q + 6 v each


def test_colours_rename_the_blocks_in_the_instruction_and_on_camera() -> None:
    plain = _start("stack_blocks", 7)
    painted = _start("stack_blocks", 7, colours=True)
    words = re.findall(r"[a-z]+", painted.instruction)
    named = [w for w in words if w in TRAINING_PALETTE]
    assert len(named) == 2 and not any(c in painted.instruction for c in HELD_OUT_COLOURS)
    # the camera sees the drawn colours: for each named word, some changed pixel has that hue
    a, b = plain.agentview_rgb[0].astype(float), painted.agentview_rgb[0].astype(float)
    changed = b[np.abs(a - b).sum(-1) > 60]
    assert len(changed)
    unit = changed / np.linalg.norm(changed, axis=1, keepdims=True)
    for word in named:
        rgb = np.asarray(TRAINING_PALETTE[word])
        if rgb.std() < 0.05:  # white or black: hue says nothing, brightness does
            continue
        assert (unit @ (rgb / np.linalg.norm(rgb))).max() > 0.98, word


def test_named_blocks_follow_the_roles_not_the_words() -> None:
    """Recorded named blocks are the role bodies in the order the instruction names them: for the
    plain scene the colour words' order, for a painted one the drawn words' order."""
    for seed in range(4):
        plain = _start("two_blocks_in_bin", seed)
        said = [w for w in re.findall(r"[a-z]+", plain.instruction) if w in ("red", "green", "blue", "yellow")]
        assert [b.split("_")[0] for b in plain.named_blocks] == said
        painted = _start("two_blocks_in_bin", seed, colours=True)
        assert sorted(painted.named_blocks) == sorted(plain.named_blocks)


def test_distractors_are_placed_clear_of_the_blocks() -> None:
    base = load_scenario()
    spec = load_task("push_block")
    opts = SceneRandomization(distractors=4)
    for seed in range(3):
        scene = randomize_scene(base, BLOCKS, "push_block", spec.instructions, opts, seed)
        assert sorted(scene.distractors) == sorted(DISTRACTOR_SHAPES)
        ep = _start("push_block", seed, distractors=4)
        plant = build_station(scenario_with(scene.scenario, render_cameras=False)).plant
        xyz = ep.states[0, free_body_position_columns(plant, list(scene.distractors), (4, 5, 6))].reshape(-1, 3)
        blocks = [ep.states[0, b["xy"]] for b in block_state_layout()]
        assert min(np.linalg.norm(p[:2] - q) for p in xyz for q in blocks) >= 0.09 - 1e-9
        rest = [DISTRACTOR_SHAPES[n] + 1e-4 for n in scene.distractors]
        assert np.allclose(xyz[:, 2], rest, atol=2e-3)  # on the table (after 0.3 s of settling)


def test_camera_jitter_stays_within_its_bounds() -> None:
    base = load_scenario()
    cam0 = next(c for c in base.cameras if c.name == "static")
    axis0 = np.subtract(cam0.pose.look_at, cam0.pose.xyz)
    opts = SceneRandomization(camera_jitter_m=0.03, camera_jitter_deg=4.0)
    moved = []
    for seed in range(20):
        cam = next(c for c in randomize_scene(base, BLOCKS, "pick_block", [], opts, seed).scenario.cameras
                   if c.name == "static")
        shift = np.subtract(cam.pose.xyz, cam0.pose.xyz)
        assert np.abs(shift).max() <= 0.03 + 1e-12
        axis = np.subtract(cam.pose.look_at, cam.pose.xyz)
        # the optical axis turns by the target's move (<= 4 deg) and the eye's (<= 0.03 m * sqrt 3 at 0.75 m)
        turn = math.degrees(math.acos(axis @ axis0 / np.linalg.norm(axis) / np.linalg.norm(axis0)))
        assert turn <= 4.0 + math.degrees(math.atan(0.03 * math.sqrt(3) / 0.7))
        moved.append(np.linalg.norm(shift))
    assert np.mean(moved) > 0.01  # it does move
    wrist = [c for c in base.cameras if c.name == "wrist"]
    assert [c for c in randomize_scene(base, BLOCKS, "pick_block", [], opts, 0).scenario.cameras if c.name == "wrist"] == wrist


def test_phrasings_draw_from_the_bank_and_never_the_held_out_ones() -> None:
    bank = phrasing_bank()
    held_out = yaml.safe_load(HELD_OUT_PHRASINGS_FILE.read_text())
    templates = {t.name: t.instructions for t in load_task_file(str(TASKS_FILE)).tasks}
    assert set(bank) == set(templates) == set(held_out)
    seen = set()
    for seed in range(12):
        ep = _start("pick_block", seed, phrasings=True)
        pattern = [t.replace("{block}", r"(\w+)") for t in (*templates["pick_block"], *bank["pick_block"])]
        assert any(re.fullmatch(p, ep.instruction) for p in pattern), ep.instruction
        seen.add(re.sub(r"\b(red|green|blue|yellow)\b", "{block}", ep.instruction))
    assert seen & set(bank["pick_block"])  # the bank is drawn from


def test_held_out_phrasings_use_words_of_neither_the_templates_nor_the_bank() -> None:
    def words(text: str) -> set[str]:
        return set(re.findall(r"[a-z]+", re.sub(r"\{\w+\}", "", text.lower())))

    held_out = yaml.safe_load(HELD_OUT_PHRASINGS_FILE.read_text())
    known = set().union(*(words(t) for spec in load_task_file().tasks for t in spec.instructions),
                        *(words(t) for ts in yaml.safe_load(PHRASINGS_FILE.read_text()).values() for t in ts))
    for task, phrasings in held_out.items():
        for phrasing in phrasings:
            assert words(phrasing) - known, f"{task}: {phrasing!r} has no word outside the training phrasings"


def test_unknown_randomisation_is_refused() -> None:
    with pytest.raises(ValueError, match="distractors"):
        SceneRandomization(distractors=5)
    with pytest.raises(TypeError):
        SceneRandomization(colour=True)  # type: ignore[call-arg]


def test_training_targets_of_a_painted_scene_are_the_bound_blocks(tmp_path) -> None:
    """Through the HDF5 file: the instructed target of a painted scene is the (x, y) of the blocks
    bound to the roles, which parsing its colour words would miss."""
    from sdp_drake.policy.config import make_config
    from sdp_drake.policy.data import instructed_targets, load_episodes
    from sdp_drake.systems.collect import collect_demos

    out = tmp_path / "painted.hdf5"
    collect_demos(CollectJob("", "stack_blocks", 1, seed=3, max_seconds=0.3, randomize={"colours": True}), out, progress=False)
    from sdp_drake.demos import data_attrs

    layout = data_attrs(out)["block_columns"]
    cfg = make_config("tiny", "sdp", aux_state_columns=tuple(c for b in layout for c in b["xy"]),
                      target_blocks=tuple(b["colour"] for b in layout))
    (ep,) = load_episodes([out], cfg)
    assert ep.named_blocks is not None and len(ep.named_blocks) == 2
    target, mask = instructed_targets(ep.aux, ep.instruction, cfg.model.target_blocks, bodies=ep.named_blocks)
    columns = {b["body"]: b["xy"] for b in layout}
    from sdp_drake.demos import read_episode

    states = read_episode(out, 0, images=False)["states"]
    want = np.concatenate([states[:, columns[b]] for b in ep.named_blocks], axis=1)
    assert mask.tolist() == [1, 1, 1, 1] and np.allclose(target, want)
    parsed, parsed_mask = instructed_targets(ep.aux, ep.instruction, cfg.model.target_blocks)
    assert not (parsed_mask.all() and np.allclose(parsed, want))
