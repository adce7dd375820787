"""scripts/block_sensitivity.py on one fresh demonstration: the reference and the re-rendering."""

import numpy as np
import pytest

from sdp_drake.demos import load_episode
from sdp_drake.systems.collect import collect_demos
from sdp_drake.systems.tasks import match_instruction


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("block_sensitivity")


def test_expert_follows_the_block_and_the_renderer_reproduces_the_demo(script, tiny_checkpoint, tmp_path):
    data = tmp_path / "pick_block.hdf5"
    summary = collect_demos("pick_block", 1, data, seed=11, progress=False)
    assert summary.successes == 1
    # The expert's first chunk ends 15 cm along a straight approach to the block: moving the
    # block turns the approach, by about half the displacement at that distance (never 0, never
    # more than the hover's 1).
    (gain, *others) = script.expert_start_gains(str(data), 1, 0.02)
    assert len(others) == 3 and all(0.2 < g < 1.0 for g in [gain, *others]), [gain, *others]
    # Restoring a recorded state re-renders the recorded frames (both cameras), and moving the
    # block changes them: the gains measure the images' block, nothing else.
    renderer = script.Renderer()
    ep = load_episode(data, 0)
    for t in (0, 15):
        static, wrist = renderer.images(ep.states[t])
        for new, old in ((static, ep.agentview_rgb[t]), (wrist, ep.eye_in_hand_rgb[t])):
            assert np.abs(new.astype(int) - old).mean() < 0.5
        moved, _ = renderer.images(ep.states[t], match_instruction(ep.instruction)[1]["block"], np.array([0.02, 0, 0]))
        assert np.abs(moved.astype(int) - static).sum() > 0
    found = script.gains(str(tiny_checkpoint), str(data), 1, 0.02, renderer)
    assert set(found) == {f"{t}_{m}" for t in ("start", "at_1.5s", "hover", "before_grasp") for m in ("rerender_mm", "gain")}
