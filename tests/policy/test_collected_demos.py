"""Real demonstrations, as ``sdp-drake collect`` writes them, through the training data path:
:class:`DemoDataset` and ``sdp-drake train data.aux_blocks=true data.instructed_target=true data.target_yaw=true``.

The file is read back with h5py (not the package's reader), and the block targets are checked
against the bodies Drake's pose API names, so a change of the recorded layout, of the state
columns the targets read or of the instruction's slot order fails here. The other policy tests
use synthetic files; this is the one place where the scripted expert's recordings feed the
dataset."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from sdp_drake.data_recipe import CollectJob
from sdp_drake.cli import main
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.config import make_config
from sdp_drake.policy.data import DemoDataset
from sdp_drake.skills import SKILLS
from sdp_drake.systems.collect import collect_demos
from sdp_drake.systems.scenario import load_scenario, scenario_with
from sdp_drake.systems.station import block_colours, block_quaternion_columns, block_xy_columns, build_station
from sdp_drake.systems.tasks import match_instruction

BLOCK_COLUMNS = {"aux_state_columns": tuple(block_xy_columns()), "target_blocks": tuple(block_colours()),
                 "target_yaw_columns": tuple(block_quaternion_columns())}


@pytest.fixture(scope="module")
def collected(tmp_path_factory) -> Path:
    """One stack_blocks demonstration: two named blocks, "put the yellow block on top of the blue block"."""
    path = tmp_path_factory.mktemp("collected") / "stack_blocks.hdf5"
    assert collect_demos(CollectJob("", "stack_blocks", 1, seed=5), path, progress=False).successes == 1
    return path


def _recorded(path: Path) -> dict[str, object]:
    with h5py.File(path, "r") as f:
        demo = f["data/demo_0"]
        out: dict[str, object] = {k: np.asarray(demo[k]) for k in ("actions", "skills", "states")}
        out |= {k: np.asarray(demo["obs"][k]) for k in ("agentview_rgb", "eye_in_hand_rgb", "joint_states",
                                                        "gripper_states", "ee_pos")}
        out["instruction"] = json.loads(f["data"].attrs["problem_info"])["language_instruction"]
    return out


def test_a_batch_holds_the_recorded_demo_and_the_named_blocks_poses(collected) -> None:
    rec = _recorded(collected)
    cfg = make_config("tiny", "sdp", **BLOCK_COLUMNS)
    ds = DemoDataset.from_files([collected], cfg)
    steps, k = len(rec["actions"]), cfg.model.chunk_size
    assert len(ds) == steps and ds.instructions == [rec["instruction"]]  # a finished demo: every tick a sample
    grasp = int(np.argmax(rec["skills"] == SKILLS.index("close the gripper")))
    assert grasp > 0
    b = ds.batch([grasp, steps - 1])
    # the recorded numbers, unnormalised, at the tick and (actions) the chunk after it, padded at the end
    np.testing.assert_allclose(ds.normalizers["actions"].unnormalize(b["actions"][0].numpy()),
                               rec["actions"][grasp:grasp + k], atol=1e-5)
    np.testing.assert_allclose(ds.normalizers["actions"].unnormalize(b["actions"][1].numpy()),
                               np.repeat(rec["actions"][-1:], k, axis=0), atol=1e-5)
    np.testing.assert_allclose(ds.normalizers["proprio"].unnormalize(b["proprio"][0].numpy()),
                               np.concatenate([rec["joint_states"][grasp], rec["gripper_states"][grasp]]), atol=1e-5)
    assert b["skills"].tolist() == [SKILLS.index("close the gripper"), int(rec["skills"][-1])]
    # the images: both cameras, resized; shrinking keeps each channel's mean (within a level)
    for key, camera in (("static", "agentview_rgb"), ("wrist", "eye_in_hand_rgb")):
        image = b[key][0].numpy()
        assert image.shape == (3, cfg.model.image_size, cfg.model.image_size)
        np.testing.assert_allclose(image.mean((1, 2)), rec[camera][grasp].mean((0, 1)), atol=1.0)
    # The targets: per slot, in the instruction's order, the block's (x, y) and (cos 4 yaw, sin 4 yaw)
    # as Drake's pose API gives them for the body the task instance named.
    _, roles, _ = match_instruction(rec["instruction"])
    plant = build_station(scenario_with(load_scenario(), render_cameras=False)).plant
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, rec["states"][grasp])
    target = ds.normalizers["target"].unnormalize(b["target"][0].numpy())
    assert b["target_mask"][0].tolist() == [1.0] * 8
    for slot, role in enumerate(("block", "base")):
        pose = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(roles[role]))
        yaw = RollPitchYaw(pose.rotation()).yaw_angle()
        np.testing.assert_allclose(target[4 * slot:4 * slot + 2], pose.translation()[:2], atol=1e-5)
        np.testing.assert_allclose(target[4 * slot + 2:4 * slot + 4], [np.cos(4 * yaw), np.sin(4 * yaw)], atol=1e-4)
    # and physics agrees: where the expert closes the gripper, its TCP is over the first named block
    assert np.linalg.norm(rec["ee_pos"][grasp, :2] - target[:2]) < 0.01


def test_train_on_collected_demos_fits_its_normalisers_to_the_recording(collected, tmp_path) -> None:
    out = tmp_path / "run"
    assert main(["train", "--data", str(collected), "--out", str(out), "preset=tiny", "steps=2",
                 "policy.optim.batch_size=4", "threads=1", "--no-progress",
                 "data.aux_blocks=true", "data.instructed_target=true", "data.target_yaw=true"]) == 0
    log = json.loads((out / "log.json").read_text())
    assert log["entries"] and all(np.isfinite(e["loss"]) for e in log["entries"])
    model = load_policy(out / "policy.safetensors")
    assert {k: getattr(model.cfg.model, k) for k in BLOCK_COLUMNS} == BLOCK_COLUMNS
    rec = _recorded(collected)
    # minmax normalisers span what the demonstration recorded
    for key, data in (("actions", rec["actions"]), ("aux", rec["states"][:, list(BLOCK_COLUMNS["aux_state_columns"])])):
        np.testing.assert_allclose(model.normalizers[key].low, data.min(0), atol=1e-6)
        np.testing.assert_allclose(model.normalizers[key].high, data.max(0), atol=1e-6)
    chunk, _, _ = model.predict_chunk(rec["agentview_rgb"][0], rec["eye_in_hand_rgb"][0],
                                      np.concatenate([rec["joint_states"][0], rec["gripper_states"][0]]),
                                      rec["instruction"])
    assert chunk.shape == (model.chunk_size, 7) and np.isfinite(chunk).all()


def test_training_on_the_block_columns_needs_no_drake(collected, tmp_path) -> None:
    """data.aux_blocks (with --data as with --config) reads the columns from the file's own
    block_columns: training imports no Drake."""
    import subprocess
    import sys

    args = ["train", "--data", str(collected), "--out", str(tmp_path / "run"), "preset=tiny", "steps=1",
            "policy.optim.batch_size=4", "threads=1", "--no-progress", "data.aux_blocks=true",
            "data.instructed_target=true", "data.target_yaw=true"]
    code = (f"import sys; from sdp_drake.cli import main; rc = main({args!r}); "
            "assert rc == 0, rc; assert 'pydrake' not in sys.modules, 'pydrake imported'")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
