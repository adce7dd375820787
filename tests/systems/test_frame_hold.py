"""Lazy frames (systems/frame_hold.py): a camera's hold renders a tick's frame only when it is
read, and those frames are, bit for bit, the frames of eager holds that render every tick in the
main context (as a ZeroOrderHold of the camera did)."""

import numpy as np
import pytest

from sdp_drake.skills import SKILL_INDEX, SKILLS
from sdp_drake.systems import frame_hold
from sdp_drake.systems.expert_episode import run_expert_episode
from sdp_drake.systems.frame_hold import set_eager
from sdp_drake.systems.rollout import build_closed_loop, run_episode
from sdp_drake.systems.tasks import load_task, sample_instance


@pytest.fixture(scope="module")
def loop():
    return build_closed_loop()


@pytest.fixture
def renders(monkeypatch) -> list[int]:
    """How many frames the holds render (one entry a frame)."""
    count: list[int] = []
    render = frame_hold.render_state

    def counted(*args):
        count.append(1)
        return render(*args)

    monkeypatch.setattr(frame_hold, "render_state", counted)
    return count


def test_lazy_frames_are_the_eager_frames_of_a_whole_episode(loop):
    instance = sample_instance(load_task("pick_block"), 8)
    lazy = run_episode(loop, instance, time_limit=4.0, stop_on_success=False)
    set_eager(loop.station, True)
    try:
        eager = run_episode(loop, instance, time_limit=4.0, stop_on_success=False)
    finally:
        set_eager(loop.station, False)
    assert len(lazy.rows) == len(eager.rows) == 40
    for name in ("static_rgb", "wrist_rgb", "plant_state", "action"):
        np.testing.assert_array_equal(lazy.series(name), eager.series(name), err_msg=name)
    assert lazy.series("static_rgb")[-1].any()  # the scene's pixels, not a blank image


def test_nothing_is_rendered_before_the_first_recorded_tick(loop, renders):
    instance = sample_instance(load_task("pick_block"), 8)
    down = SKILL_INDEX["move down"]
    scene = run_episode(loop, instance, time_limit=6.0, stop_on_success=False, from_skill=(down, 1), max_rows=4)
    assert len(scene.rows) == 4 and scene.rows[0]["plant_state"][0] != 0.0
    assert len(renders) == 2 * 4  # two cameras, the four recorded ticks


def test_a_rollout_that_keeps_no_frames_renders_what_its_policy_reads(loop, renders):
    instance = sample_instance(load_task("pick_block"), 9)
    loop.record_frames = False
    try:
        result = run_episode(loop, instance, time_limit=2.0, stop_on_success=False)
    finally:
        loop.record_frames = True
    assert len(result.rows) == 20 and "static_rgb" not in result.rows[0]
    assert renders == []  # the scripted expert reads no image


def test_lazy_frames_of_a_randomised_scene():
    """Painted blocks, distractors, a moved camera and other light are the diagram's, so the
    second context renders them too (configs/data/random.yaml's mid-task groups)."""
    options = {"colours": True, "distractors": 2, "camera_jitter_m": 0.03, "camera_jitter_deg": 3, "lighting": True}
    whole = run_expert_episode("pick_block", 31, randomize=options)
    scene = run_expert_episode("pick_block", 31, randomize=options, from_skill="yaw", max_seconds=0.4)
    assert whole is not None and scene is not None
    first = int(np.flatnonzero(whole.skills == SKILLS.index("yaw"))[0])
    assert first > 5  # a prefix the scene does not render
    for name in ("agentview_rgb", "eye_in_hand_rgb", "states"):
        np.testing.assert_array_equal(getattr(scene, name), getattr(whole, name)[first:first + 4], err_msg=name)
