"""scripts/offline_chunk_error.py: the target head's error is measured against the named block."""

import dataclasses

import numpy as np
import torch
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RollPitchYaw

from sdp_drake.demos import load_episode
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.data import DemoDataset
from sdp_drake.policy.model import SdpModel
from sdp_drake.systems.collect import collect_demos
from sdp_drake.systems.station import (block_colours, block_quaternion_columns, block_xy_columns, build_station,
                                       free_body_xy_columns)
from sdp_drake.systems.scenario import load_scenario, scenario_with
from sdp_drake.systems.tasks import match_instruction


def test_target_error_is_the_distance_to_the_block_the_instruction_names(tiny_checkpoint, tmp_path, load_script):
    script = load_script("offline_chunk_error")
    data = tmp_path / "stack_blocks.hdf5"
    assert collect_demos("stack_blocks", 1, data, seed=5, progress=False).successes == 1
    cfg = dataclasses.replace(load_policy(tiny_checkpoint).cfg, aux_state_columns=tuple(block_xy_columns()),
                              target_blocks=tuple(block_colours()))
    ds = DemoDataset.from_files([str(data)], cfg)
    model = SdpModel(cfg, ds.proprio_dim, ds.normalizers).eval()
    # a head that outputs zeros places both blocks at the normaliser's offset
    torch.nn.init.zeros_(model.target_head.mlp[2].weight)
    torch.nn.init.zeros_(model.target_head.mlp[2].bias)
    offset = ds.normalizers["target"].offset[:2]
    # the blocks the task instance bound, read from the plant by body name (not via target_blocks)
    ep = load_episode(data, 0)
    _, roles, _ = match_instruction(ep.instruction)
    plant = build_station(scenario_with(load_scenario(), render_cameras=False)).plant
    t = 20
    expected = [np.linalg.norm(ep.states[t, free_body_xy_columns(plant, [roles[r]])] - offset) for r in ("block", "base")]
    got, yaws = script.target_errors(model, ds.episodes[0], t)
    np.testing.assert_allclose(got, expected, atol=1e-5)
    assert yaws == []  # no yaw in this target
    # With the yaw in the target, a zero head's yaw is the normaliser's (cos 4 yaw, sin 4 yaw) offset;
    # its error is measured against each named block's yaw as Drake's pose API reads it from the state.
    cfg = dataclasses.replace(cfg, target_yaw_columns=tuple(block_quaternion_columns()))
    ds = DemoDataset.from_files([str(data)], cfg)
    model = SdpModel(cfg, ds.proprio_dim, ds.normalizers).eval()
    torch.nn.init.zeros_(model.target_head.mlp[2].weight)
    torch.nn.init.zeros_(model.target_head.mlp[2].bias)
    offset = ds.normalizers["target"].offset
    got, yaws = script.target_errors(model, ds.episodes[0], t)
    np.testing.assert_allclose(got, expected, atol=1e-5)
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, ep.states[t])
    head_yaw4 = np.arctan2(offset[3], offset[2])
    want = []
    for r in ("block", "base"):
        yaw = RollPitchYaw(plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(roles[r])).rotation()).yaw_angle()
        want.append(np.degrees(abs(np.angle(np.exp(1j * (head_yaw4 - 4 * yaw))))) / 4)
    np.testing.assert_allclose(yaws, want, atol=1e-3)
    assert all(0 <= y <= 45 for y in yaws)


def test_rotation_error_at_the_yaw_onset_is_the_angle_between_the_orientations(tiny_checkpoint, tmp_path, load_script):
    """The yaw-onset frame is the expert's first "yaw" tick, and ``_rot_deg`` is the angle that
    Drake's RotationMatrix / AngleAxis give between the predicted and the expert's chunk end."""
    from pydrake.math import RotationMatrix

    from sdp_drake.actions import R_DOWN
    from sdp_drake.policy.data import load_episodes
    from sdp_drake.skills import SKILLS

    script = load_script("offline_chunk_error")
    data = tmp_path / "pick_block.hdf5"
    assert collect_demos("pick_block", 1, data, seed=5, progress=False).successes == 1
    model = load_policy(tiny_checkpoint).eval()
    ep = load_episodes([str(data)], model.cfg)[0]
    ticks = dict(script.frames(ep))
    yaw = SKILLS.index("yaw")
    assert ep.skills[ticks["yaw_onset"]] == yaw and (ep.skills[: ticks["yaw_onset"]] != yaw).all()
    t, samples = ticks["yaw_onset"], 3
    expert = ep.actions[t + model.chunk_size - 1]

    def orientation(action):  # R_WT = Exp(r) R_DOWN, built with Drake's own rotation types
        r = np.asarray(action[3:6], float)
        angle = np.linalg.norm(r)
        return RotationMatrix(AngleAxis(angle, r / angle if angle else np.array([0.0, 0.0, 1.0]))).matrix() @ R_DOWN

    want = []
    for seed in range(samples):
        chunk, _, _ = model.predict_chunk(ep.static[t], ep.wrist[t], ep.proprio[t], ep.instruction,
                                          generator=torch.Generator().manual_seed(seed), steps=2)
        relative = RotationMatrix(orientation(chunk[-1]).T @ orientation(expert))
        want.append(np.degrees(relative.ToAngleAxis().angle()))
    got = script.chunk_end_errors(tiny_checkpoint, str(data), 1, shift=0, samples=samples, denoise_steps=2)
    assert got["yaw_onset_rot_deg"] == round(float(np.median(want)), 1)
    assert got["yaw_onset_rot_over20_pct"] == round(100 * float(np.mean(np.array(want) > 20)), 1)
    assert 0 <= got["yaw_onset_rot_deg"] <= 180
