"""scripts/start_frame_probe.py: its targets are the recorded scene's blocks."""

import dataclasses

import numpy as np
import torch

from sdp_drake.demos import load_episode
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.skills import SKILLS
from sdp_drake.systems.collect import collect_demos
from sdp_drake.systems.tasks import match_instruction


def test_targets_are_the_blocks_of_the_recorded_scene(tiny_checkpoint, tmp_path, load_script):
    script = load_script("start_frame_probe")
    data = tmp_path / "pick_block.hdf5"
    assert collect_demos("pick_block", 1, data, seed=12, progress=False).successes == 1
    cfg = load_policy(tiny_checkpoint).cfg
    static, wrist, target = script.start_samples([str(data)], cfg, ticks=2)
    assert static.shape == wrist.shape == (2, 3, cfg.image_size, cfg.image_size) and target.shape == (2, 8)
    # Independent of the task rebuilt from the seed: where the expert closed the gripper in the
    # recording is above the instruction's block (to within 1 cm), and only that block.
    ep = load_episode(data, 0)
    grasp = ep.ee_pos[int(np.argmax(ep.skills == SKILLS.index("close the gripper"))), :2]
    names = sorted(["blue_block", "green_block", "red_block", "yellow_block"])
    distances = (target[0].view(4, 2) - torch.from_numpy(grasp).float()).norm(dim=1)
    block = names.index(match_instruction(ep.instruction)[1]["block"])
    assert distances[block] < 0.01 and all(d > 0.05 for i, d in enumerate(distances) if i != block)
    probe = script.Probe(load_policy(tiny_checkpoint).vlm.image_encoder, cfg.num_image_tokens, cfg.width, 8)
    mean, std = script.fit(probe, (static, wrist, target), steps=2, seed=0)
    assert probe(static, wrist).shape == (2, 8) and torch.allclose(mean, target.mean(0))
    # own_head_mm: a state head that outputs zeros predicts the targets' normalisation offset
    # (the middle of their range), whose error is known in closed form
    from sdp_drake.policy.data import DemoDataset
    from sdp_drake.policy.model import SdpModel
    from sdp_drake.systems.station import block_xy_columns

    aux_cfg = dataclasses.replace(cfg, aux_state_columns=tuple(block_xy_columns()))
    ds = DemoDataset.from_files([str(data)], aux_cfg)
    model = SdpModel(aux_cfg, ds.proprio_dim, ds.normalizers).eval()
    torch.nn.init.zeros_(model.state_head.mlp[2].weight)
    torch.nn.init.zeros_(model.state_head.mlp[2].bias)
    offset = ds.normalizers["aux"].offset.reshape(4, 2)
    start = ep.states[0, list(aux_cfg.aux_state_columns)].reshape(4, 2)
    expected = np.median(np.linalg.norm(start - offset, axis=1))
    assert abs(script.own_head_mm(model, [str(data)]) - 1000 * expected) < 0.1
