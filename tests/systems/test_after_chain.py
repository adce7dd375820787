"""Episodes that start where a chain of tasks left the scene (``collect --after-tasks N``):
the arm is not at home, the episode is the last task of a chain drawn as `eval --chains` draws
them, and its frames are those of the same chain rendered at every tick."""

import numpy as np
import pytest

from sdp_drake.chain_tasks import CHAIN_TASKS
from sdp_drake.systems.chains import run_after_chain, sample_chain_ending
from sdp_drake.data_recipe import CollectJob
from sdp_drake.systems.frame_hold import set_eager
from sdp_drake.systems.rollout import build_closed_loop, episode_from_result

BLOCKS = ["red_block", "green_block", "blue_block", "yellow_block"]


def test_a_chain_is_drawn_to_end_in_the_task():
    for task in CHAIN_TASKS:
        for seed in range(5):
            steps = sample_chain_ending(np.random.default_rng(seed), BLOCKS, task, 2)
            assert len(steps) == 3 and steps[-1].task == task
            drawer_open = False
            for step in steps[:-1]:
                drawer_open = {"open_drawer": True, "close_drawer": False}.get(step.task, drawer_open)
            if task in ("open_drawer", "close_drawer"):  # the drawer as the task needs it
                assert drawer_open == (task == "close_drawer")
    with pytest.raises(ValueError, match="cannot end a chain"):
        sample_chain_ending(np.random.default_rng(0), BLOCKS, "pick_block", 1)


@pytest.mark.parametrize("task, others, message", [
    ("pick_block", {}, "cannot follow a chain"),
    ("push_block", {"action_noise": 0.02}, "cannot be combined with action_noise"),
    ("push_block", {"from_skill": "move up", "max_seconds": 2.0}, "from_skill, max_seconds"),
])
def test_after_tasks_is_checked(task, others, message):
    with pytest.raises(ValueError, match=message):
        CollectJob("", task, 1, after_tasks=1, **others)
    assert CollectJob("", task, 1, after_tasks=0, **others).after_tasks == 0


def test_the_episode_starts_where_the_chain_left_the_scene():
    loop = build_closed_loop()
    home = np.asarray(loop.station.scenario.home_q)
    result = run_after_chain(loop, "close_drawer", 5, 1)  # the chain must open the drawer first
    assert result is not None and result.success and result.instance.spec.name == "close_drawer"
    episode = episode_from_result(result)
    assert episode.dones[-1] == 1 and "drawer" in episode.instruction
    assert result.instance.drawer_opening > 0.05  # the chain's open_drawer left it open
    arm = episode.joint_states[0]
    assert np.abs(arm - home[:6]).max() > 0.1  # the arm where open_drawer ended, not at home
    set_eager(loop.station, True)  # the same chain, rendered at every tick in the main context
    try:
        again = run_after_chain(loop, "close_drawer", 5, 1)
    finally:
        set_eager(loop.station, False)
    for key in ("static_rgb", "wrist_rgb", "plant_state", "action"):
        np.testing.assert_array_equal(result.series(key), again.series(key), err_msg=key)
