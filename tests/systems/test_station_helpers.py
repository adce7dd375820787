"""Tests of the station helpers: execute_chunk, camera_images, action_error (notebook 01) and
the state columns of the blocks (the auxiliary training targets)."""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from sdp_drake.actions import action_error
from sdp_drake.policy.data import block_yaw_features
from sdp_drake.systems.scenario import load_scenario
from sdp_drake.systems.station import (
    block_quaternion_columns,
    block_xy_columns,
    build_station,
    camera_images,
    execute_chunk,
    free_body_xy_columns,
)
from sdp_drake.systems.tasks import load_task, load_task_file, sample_instance, set_initial_state


@pytest.fixture(scope="module")
def station():
    return build_station(load_scenario())


def _start(station):
    sim = Simulator(station.diagram)
    ctx = sim.get_mutable_context()
    set_initial_state(station.plant, station.plant.GetMyMutableContextFromRoot(ctx),
                      sample_instance(load_task("pick_block"), seed=0), np.asarray(station.scenario.home_q))
    d = station.diagram
    here = np.r_[d.GetOutputPort("ee_pose").Eval(ctx), d.GetOutputPort("gripper_state").Eval(ctx)[0]]
    return sim, ctx, here


def test_execute_chunk_reaches_the_target(station):
    sim, ctx, here = _start(station)
    target = here + np.r_[0.0, 0.0, 0.05, 0.0, 0.0, 0.0, -0.03]
    status = execute_chunk(station, sim, np.tile(target, 10), chunk_id=1)
    assert list(status) == [1.0, 1.0, 0.0]
    reached = np.r_[station.diagram.GetOutputPort("ee_pose").Eval(ctx), station.diagram.GetOutputPort("gripper_state").Eval(ctx)[0]]
    position, rotation, opening = action_error(reached, target)
    assert position < 5e-3 and rotation < np.radians(2) and opening < 2e-3
    with pytest.raises(ValueError, match="consumed last"):
        execute_chunk(station, sim, np.tile(target, 10), chunk_id=1)
    with pytest.raises(ValueError, match="70 entries"):
        execute_chunk(station, sim, target, chunk_id=2)
    unreachable = np.tile(here + np.r_[5.0, 0, 0, 0, 0, 0, 0], 10)
    assert execute_chunk(station, sim, unreachable, chunk_id=2)[2] == 1.0  # PlanStatus.UNREACHABLE


def test_camera_images_are_arrays(station):
    sim, ctx, _ = _start(station)
    images = camera_images(station, ctx)
    assert list(images) == ["static_rgb", "static_depth", "wrist_rgb", "wrist_depth"]
    assert images["static_rgb"].shape == (128, 128, 3) and images["static_rgb"].dtype == np.uint8
    assert images["wrist_depth"].shape == (128, 128) and images["wrist_depth"].dtype == np.float32


def test_action_error():
    a = np.array([0.4, 0.0, 0.2, 0.0, 0.0, 0.0, 0.05])
    b = a + np.r_[0.0, 0.0, 0.1, 0.0, 0.0, 0.3, -0.03]
    np.testing.assert_allclose(action_error(a, b), [0.1, 0.3, 0.03])


def test_block_xy_columns_hold_the_blocks_positions(station):
    """The columns of plant_state that --aux-blocks regresses hold each block's x, y as the
    plant's pose API gives them, for a layout that places the blocks apart."""
    sim, ctx, _ = _start(station)
    state = station.diagram.GetOutputPort("plant_state").Eval(ctx)
    plant_ctx = station.plant.GetMyContextFromRoot(ctx)
    blocks = list(load_task_file().blocks)
    columns = block_xy_columns()  # built from its own (camera-free) station
    assert columns == free_body_xy_columns(station.plant, blocks) and len(set(columns)) == 2 * len(blocks)
    for i, name in enumerate(blocks):
        xy = station.plant.EvalBodyPoseInWorld(plant_ctx, station.plant.GetBodyByName(name)).translation()[:2]
        np.testing.assert_allclose(state[columns[2 * i : 2 * i + 2]], xy, atol=1e-12)
    with pytest.raises(ValueError, match="not a free body"):
        free_body_xy_columns(station.plant, ["table_top"])


def test_block_quaternion_columns_give_the_blocks_yaws(station):
    """The columns --target-yaw reads hold each block's orientation as Drake's pose API gives
    it (a quaternion, up to sign), and the training target made of them, (cos 4 yaw, sin 4
    yaw), is that of the yaw Drake's RollPitchYaw reads, for a layout of randomly yawed blocks."""
    from pydrake.math import RollPitchYaw

    sim, ctx, _ = _start(station)
    state = station.diagram.GetOutputPort("plant_state").Eval(ctx)
    plant_ctx = station.plant.GetMyContextFromRoot(ctx)
    blocks = list(load_task_file().blocks)
    columns = block_quaternion_columns()
    assert len(columns) == 4 * len(blocks) and not set(columns) & set(block_xy_columns())
    features = block_yaw_features(state[columns][None])[0]
    yaws = []
    for i, name in enumerate(blocks):
        pose = station.plant.EvalBodyPoseInWorld(plant_ctx, station.plant.GetBodyByName(name))
        q = pose.rotation().ToQuaternion()
        wxyz = np.array([q.w(), q.x(), q.y(), q.z()])
        got = state[columns[4 * i : 4 * i + 4]]
        assert min(np.abs(got - wxyz).max(), np.abs(got + wxyz).max()) < 1e-9
        yaw = RollPitchYaw(pose.rotation()).yaw_angle()
        yaws.append(yaw)
        np.testing.assert_allclose(features[2 * i : 2 * i + 2], [np.cos(4 * yaw), np.sin(4 * yaw)], atol=1e-6)
    assert np.ptp(np.mod(yaws, np.pi / 2)) > 0.1  # the layout does yaw the blocks differently
