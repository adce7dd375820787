"""Tasks and the scripted expert in closed loop (cameras off, for speed)."""

import numpy as np
import pytest

from sdp_drake.skills import SKILLS
from sdp_drake.systems.expert import ExpertOptions
from sdp_drake.systems.expert_plans import PLANS, plan_skills
from sdp_drake.systems.rollout import build_closed_loop, run_episode
from sdp_drake.systems.scenario import load_scenario, scenario_with
from sdp_drake.systems.tasks import (
    WorldView,
    check_success,
    load_task,
    load_task_file,
    sample_instance,
    set_initial_state,
    task_names,
)


@pytest.fixture(scope="module")
def loop():
    return build_closed_loop(scenario_with(load_scenario(), render_cameras=False))


def test_tasks_use_all_eight_skills():
    used = {s for spec in load_task_file().tasks for s in plan_skills(spec.expert)}
    assert used == set(SKILLS)
    assert {spec.expert for spec in load_task_file().tasks} <= set(PLANS)


def test_unknown_task_lists_the_known_ones():
    with pytest.raises(KeyError, match="pick_block"):
        load_task("juggle")


def test_same_seed_same_instance():
    spec = load_task("stack_blocks")
    a, b, c = sample_instance(spec, 7), sample_instance(spec, 7), sample_instance(spec, 8)
    assert a.instruction == b.instruction and a.roles == b.roles
    for name in a.block_poses:
        np.testing.assert_array_equal(a.block_poses[name].GetAsMatrix4(), b.block_poses[name].GetAsMatrix4())
    assert any(not np.allclose(a.block_poses[n].translation(), c.block_poses[n].translation()) for n in a.block_poses)


def test_a_given_block_region_replaces_the_task_files():
    """Collecting over a wider region than evaluation (``collect --block-region``)."""
    x0, x1, y0, y1 = load_task_file().block_region
    wide = [x0 - 0.02, x1, y0 - 0.03, y1 + 0.03]
    outside = 0
    for seed in range(30):
        for X in sample_instance(load_task("stack_blocks"), seed, block_region=wide).block_poses.values():
            x, y, _ = X.translation()
            assert wide[0] <= x <= wide[1] and wide[2] <= y <= wide[3], (seed, x, y)
            outside += not (x0 <= x <= x1 and y0 <= y <= y1)
    # The widened strips are a quarter of the wide region; 120 blocks put some of them there.
    assert outside >= 5
    with pytest.raises(RuntimeError, match="could not place 4 blocks"):
        sample_instance(load_task("pick_block"), 0, block_region=[0.4, 0.45, 0.0, 0.05])


@pytest.mark.parametrize("task", task_names())
def test_no_task_starts_solved(loop, task):
    plant = loop.station.plant
    for seed in range(5):
        inst = sample_instance(load_task(task), seed)
        ctx = plant.CreateDefaultContext()
        set_initial_state(plant, ctx, inst, np.asarray(loop.station.scenario.home_q))
        assert not check_success(WorldView(plant, ctx), inst), f"{task} seed {seed}"


@pytest.mark.parametrize("task", task_names())
def test_expert_solves_and_labels_its_skills(loop, task):
    """Every task of the suite, long-horizon ones included (cameras off)."""
    inst = sample_instance(load_task(task), seed=3)
    result = run_episode(loop, inst)
    assert result.success, f"expert failed {task}: {inst.instruction}"
    # The recorded ground-truth skills follow the plan's segments in order.
    labels = [int(r["skill"][0]) for r in result.rows]
    runs = [s for i, s in enumerate(labels) if i == 0 or s != labels[i - 1]]
    plan = [SKILLS.index(seg.skill) for seg in PLANS[inst.spec.expert](inst)]
    plan_runs = [s for i, s in enumerate(plan) if i == 0 or s != plan[i - 1]]
    # The episode stops once the task holds, which may be before the last "move up".
    assert runs == plan_runs[: len(runs)] and len(runs) >= len(plan_runs) - 1, (runs, plan_runs)
    # The actions are executed: the TCP at the next tick is near the action of this tick.
    gaps = _tcp_gaps(loop, result.rows)
    assert np.median(gaps) < 0.01 and max(gaps) < 0.05, (np.median(gaps), max(gaps))
    # no step skipped or duplicated: one row per policy tick
    assert len(result.rows) == pytest.approx(result.duration / loop.station.scenario.policy_period, abs=1)


def _tcp_positions(loop, rows) -> np.ndarray:
    """The TCP position (m, world) of each recorded row, from its plant state."""
    plant = loop.station.plant
    ctx = plant.CreateDefaultContext()
    positions = []
    for row in rows:
        plant.SetPositionsAndVelocities(ctx, row["plant_state"])
        positions.append(WorldView(plant, ctx).tcp_pose().translation())
    return np.array(positions)


def _tcp_gaps(loop, rows) -> np.ndarray:
    """Distance from the TCP at the next tick to the action of this tick, per tick (m)."""
    actions = np.array([row["action"][:3] for row in rows[:-1]])
    return np.linalg.norm(_tcp_positions(loop, rows[1:]) - actions, axis=1)


def test_action_noise_moves_the_arm_off_the_recorded_plan(loop):
    """DART-style demonstrations: the arm is pushed off the plan, the labels are the plan's.

    The pick plan depends on the block's pose and the previously commanded waypoint, not on
    where the arm is, so until the grasp the noisy episode records the very actions of the clean
    one, while its TCP lags them by more than the controller's tracking alone explains."""
    inst = sample_instance(load_task("pick_block"), seed=5)
    clean = run_episode(loop, inst, time_limit=3.0)
    noisy = run_episode(loop, inst, time_limit=3.0, expert=ExpertOptions(action_noise=0.025))
    a_clean, a_noisy = clean.series("action"), noisy.series("action")
    assert a_clean.shape == a_noisy.shape
    np.testing.assert_allclose(a_noisy, a_clean, atol=1e-9)
    g_clean, g_noisy = _tcp_gaps(loop, clean.rows), _tcp_gaps(loop, noisy.rows)
    assert g_noisy.max() > g_clean.max() + 0.01, (g_noisy.max(), g_clean.max())
    # bounded: the offset is clipped at 2.5 sigma (62 mm), plus the tracking lag
    assert g_noisy.max() < 2.5 * 0.025 + g_clean.max() + 0.01
    again = run_episode(loop, inst, time_limit=3.0, expert=ExpertOptions(action_noise=0.025))  # seeded by the instance
    np.testing.assert_allclose(_tcp_gaps(loop, again.rows), g_noisy, atol=1e-6)
    with pytest.raises(ValueError, match="action_noise"):
        run_episode(loop, inst, time_limit=0.5, expert=ExpertOptions(action_noise=-1.0))


def test_grasp_offset_grasps_off_the_plan_and_keeps_its_labels(loop):
    """collect --grasp-offset: the descent and the grasp are executed off the plan by one
    horizontal offset (at most the radius), the labels are the plan's, and the expert still
    lifts the block it holds off-centre."""
    radius = 0.012
    inst = sample_instance(load_task("pick_block"), seed=0)
    clean = run_episode(loop, inst)
    shifted = run_episode(loop, inst, expert=ExpertOptions(grasp_offset=radius))
    assert clean.success and shifted.success
    close = SKILLS.index("close the gripper")
    grasp = [i for i, r in enumerate(shifted.rows) if int(r["skill"][0]) == close]
    # the plan depends on the block and the commanded waypoints, not on the arm: the same labels
    np.testing.assert_allclose(shifted.series("action")[: grasp[-1]], clean.series("action")[: grasp[-1]], atol=1e-9)

    def horizontal_gaps(rows) -> np.ndarray:
        actions = np.array([row["action"][:2] for row in rows])
        return np.linalg.norm(_tcp_positions(loop, rows)[:, :2] - actions, axis=1)

    off, on_plan = horizontal_gaps([shifted.rows[i] for i in grasp]), horizontal_gaps([clean.rows[i] for i in grasp])
    assert on_plan.max() < 0.002, on_plan
    # one offset for the whole grasp (this seed draws 11 mm), never more than the radius
    assert 0.005 < off.min() and off.max() < radius + 0.002 and np.ptp(off) < 0.002, off
    with pytest.raises(ValueError, match="grasp_offset"):
        run_episode(loop, inst, time_limit=0.5, expert=ExpertOptions(grasp_offset=-1.0))


def test_executing_half_of_each_chunk_replans_twice_as_often(loop):
    """execute_steps 5 of 10: the expert (which offers the unexecuted tail again) still solves
    the task at the same pace, one target per policy tick, with twice the chunks."""
    half = build_closed_loop(scenario_with(load_scenario(), render_cameras=False, execute_steps=5))
    inst = sample_instance(load_task("pick_block"), seed=4)
    runs = {}
    for name, lp in (("full", loop), ("half", half)):
        result = run_episode(lp, inst)
        chunks = lp.policy.GetOutputPort("chunk_id").Eval(lp.policy.GetMyContextFromRoot(lp.simulator.get_context()))
        runs[name] = (result, float(chunks[0]))
        assert result.success, name
        gaps = _tcp_gaps(lp, result.rows)
        assert np.median(gaps) < 0.01 and max(gaps) < 0.05, (name, np.median(gaps), max(gaps))
    (full, n_full), (half_result, n_half) = runs["full"], runs["half"]
    assert abs(half_result.duration - full.duration) <= 1.0, (half_result.duration, full.duration)
    assert n_half == pytest.approx(2 * n_full, abs=2), (n_half, n_full)
    with pytest.raises(ValueError, match="execute_steps must be in"):
        scenario_with(load_scenario(), execute_steps=0)


def test_episode_ends_failed_at_the_time_limit(loop):
    inst = sample_instance(load_task("block_in_bin"), seed=1)
    result = run_episode(loop, inst, time_limit=2.0)
    assert not result.success and result.duration == pytest.approx(2.0)


def test_blocks_start_fully_on_the_table():
    """The table's collision box (from its SDF) bounds every sampled block layout."""
    import re

    from sdp_drake.models import MODELS_DIR
    from sdp_drake.systems.tasks import BLOCK_SIZE

    sdf = (MODELS_DIR / "scene" / "table.sdf").read_text()
    pose = [float(v) for v in re.search(r'<collision name="top"><pose>([^<]+)</pose>', sdf).group(1).split()]
    size = [float(v) for v in re.search(r"<size>([^<]+)</size>", sdf).group(1).split()]
    x_max, y_max = pose[0] + size[0] / 2, pose[1] + size[1] / 2
    x_min, y_min = pose[0] - size[0] / 2, pose[1] - size[1] / 2
    margin = BLOCK_SIZE / np.sqrt(2)  # a block turned by 45 degrees reaches this far
    for task in task_names():
        for seed in range(50):
            for X in sample_instance(load_task(task), seed).block_poses.values():
                x, y, _ = X.translation()
                assert x_min + margin < x < x_max - margin and y_min + margin < y < y_max - margin, (task, seed, x, y)


def test_start_and_mid_task_scenes_are_slices_of_the_demonstration():
    """``collect --max-seconds`` (the first seconds) and ``--from-skill`` (the seconds from a
    skill's n-th start): the same episode, cut, and marked unfinished."""
    from sdp_drake.systems.expert_episode import run_expert_episode

    full = run_expert_episode("pick_block", 123)
    start = run_expert_episode("pick_block", 123, max_seconds=1.2)
    lift = run_expert_episode("pick_block", 123, max_seconds=0.8, from_skill="move up")
    assert full is not None and start is not None and lift is not None
    up = SKILLS.index("move up")
    onsets = [i for i, s in enumerate(full.skills) if s == up and (i == 0 or full.skills[i - 1] != up)]
    first = onsets[0]
    assert full.skills[first - 1] == SKILLS.index("close the gripper")
    assert len(start.actions) == 12 < len(full.actions) and len(lift.actions) == 8
    assert full.dones[-1] == 1 and not start.dones.any() and not lift.dones.any()
    for name in ("actions", "skills", "states", "joint_states", "agentview_rgb", "eye_in_hand_rgb"):
        np.testing.assert_array_equal(getattr(start, name), getattr(full, name)[:12], err_msg=name)
        np.testing.assert_array_equal(getattr(lift, name), getattr(full, name)[first:first + 8], err_msg=name)
    np.testing.assert_array_equal(lift.init_state, full.states[first])
    # an onset that never comes (pick_block lifts once) gives no scene by the task's time limit
    assert run_expert_episode("pick_block", 123, max_seconds=0.5, from_skill="move up", skill_onset=2) is None
