"""Deferred frames (systems/frame_hold.py): before a mid-task scene's first recorded tick the
cameras render nothing, and that tick's frames, rendered afterwards from the plant state held,
are the frames of the same episode recorded whole (the whole episode renders every tick)."""

import numpy as np
import pytest

from sdp_drake.skills import SKILL_INDEX
from sdp_drake.systems.rollout import build_closed_loop, run_episode
from sdp_drake.systems.tasks import load_task, sample_instance


@pytest.fixture(scope="module")
def loop():
    return build_closed_loop()


def _held_image(loop, name: str) -> np.ndarray:
    context = loop.simulator.get_context()
    return np.asarray(loop.station.diagram.GetOutputPort(name).Eval(
        loop.station.diagram.GetMyContextFromRoot(context)).data)


def test_no_frame_is_rendered_before_the_first_recorded_tick(loop):
    instance = sample_instance(load_task("pick_block"), 7)
    never = (SKILL_INDEX["rotate"], 1)  # pick_block never rotates: nothing is recorded
    result = run_episode(loop, instance, time_limit=1.0, stop_on_success=False, from_skill=never, max_rows=5)
    assert result.rows == []
    for name in ("static_rgb", "wrist_rgb"):
        assert not _held_image(loop, name).any(), name  # still the hold's blank initial image
    loop.defer_frames = False
    try:
        run_episode(loop, instance, time_limit=1.0, stop_on_success=False, from_skill=never, max_rows=5)
    finally:
        loop.defer_frames = True
    for name in ("static_rgb", "wrist_rgb"):
        assert _held_image(loop, name).any(), name  # rendering every tick: the scene's pixels


def test_deferred_frames_are_the_frames_of_the_whole_episode(loop):
    instance = sample_instance(load_task("pick_block"), 8)
    whole = run_episode(loop, instance, time_limit=6.0, stop_on_success=False)
    down = SKILL_INDEX["move down"]
    first = int(np.flatnonzero(whole.skills == down)[0])
    assert first > 5  # a prefix the deferred scene does not render
    scene = run_episode(loop, instance, time_limit=6.0, stop_on_success=False, from_skill=(down, 1), max_rows=4)
    assert len(scene.rows) == 4
    for name in ("static_rgb", "wrist_rgb", "plant_state"):
        np.testing.assert_array_equal(scene.series(name), whole.series(name)[first:first + 4], err_msg=name)


def test_deferred_frames_of_a_randomised_scene():
    """Painted blocks, distractors, a moved camera and other light are the diagram's, so the
    second context renders them too (configs/data/random.yaml's mid-task groups)."""
    from sdp_drake.skills import SKILLS
    from sdp_drake.systems.rollout import run_expert_episode

    options = {"colours": True, "distractors": 2, "camera_jitter_m": 0.03, "camera_jitter_deg": 3, "lighting": True}
    whole = run_expert_episode("pick_block", 31, randomize=options)
    scene = run_expert_episode("pick_block", 31, randomize=options, from_skill="yaw", max_seconds=0.4)
    assert whole is not None and scene is not None
    first = int(np.flatnonzero(whole.skills == SKILLS.index("yaw"))[0])
    assert first > 5  # a prefix the deferred scene does not render
    for name in ("agentview_rgb", "eye_in_hand_rgb", "states"):
        np.testing.assert_array_equal(getattr(scene, name), getattr(whole, name)[first:first + 4], err_msg=name)
