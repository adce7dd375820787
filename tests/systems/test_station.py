"""The station diagram: ports, cameras at the policy rate, proprioception and the TCP pose
against pinocchio, and one clear error per bad scenario."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from sdp_drake.actions import action_to_pose
from sdp_drake.systems.kinematics import ArmKinematics
from sdp_drake.systems.scenario import DEFAULT_SCENARIO, ScenarioError, load_scenario
from sdp_drake.systems.station import build_station
from sdp_drake.systems.tasks import load_task, sample_instance, set_initial_state

EXPORTED = {
    "inputs": {"action_chunk": 70, "chunk_id": 1},
    "vectors": {"proprioception": 8, "arm_state": 16, "gripper_state": 2, "ee_pose": 6, "controller_status": 3},
    "images": ["static_rgb", "static_depth", "wrist_rgb", "wrist_depth"],
}


@pytest.fixture(scope="module")
def station():
    return build_station(load_scenario())


def test_exported_ports(station):
    d = station.diagram
    for name, size in EXPORTED["inputs"].items():
        assert d.GetInputPort(name).size() == size
    for name, size in EXPORTED["vectors"].items():
        assert d.GetOutputPort(name).size() == size
    for name in EXPORTED["images"] + ["plant_state", "body_poses"]:
        assert d.HasOutputPort(name)


def _image(station, context, name):
    return np.array(station.diagram.GetOutputPort(name).Eval(context).data)


def test_cameras_render_at_the_policy_rate(station):
    """Between two policy ticks the images are held, although the arm moves in between."""
    d = station.diagram
    sim = Simulator(d)
    ctx = sim.get_mutable_context()
    chunk = np.tile([0.45, 0.0, 0.25, 0.0, 0.0, 0.0, 0.02], 10)
    d.GetInputPort("action_chunk").FixValue(ctx, chunk)
    d.GetInputPort("chunk_id").FixValue(ctx, [1.0])
    sim.AdvanceTo(0.11)
    static_a, wrist_a = _image(station, ctx, "static_rgb"), _image(station, ctx, "wrist_rgb")
    q_a = d.GetOutputPort("proprioception").Eval(ctx).copy()
    sim.AdvanceTo(0.19)
    assert np.abs(d.GetOutputPort("proprioception").Eval(ctx) - q_a).max() > 1e-3  # the arm moved
    assert np.array_equal(_image(station, ctx, "static_rgb"), static_a)
    assert np.array_equal(_image(station, ctx, "wrist_rgb"), wrist_a)
    sim.AdvanceTo(0.21)
    assert not np.array_equal(_image(station, ctx, "wrist_rgb"), wrist_a)  # a new frame at t = 0.2


def test_static_camera_sees_the_scene(station):
    ctx = station.diagram.CreateDefaultContext()
    instance = sample_instance(load_task("pick_block"), seed=0)
    set_initial_state(station.plant, station.plant.GetMyMutableContextFromRoot(ctx), instance,
                      np.asarray(station.scenario.home_q))
    sim = Simulator(station.diagram, ctx)
    station.diagram.GetInputPort("action_chunk").FixValue(ctx, np.zeros(70))
    station.diagram.GetInputPort("chunk_id").FixValue(ctx, [0.0])
    sim.AdvanceTo(0.01)
    rgb = _image(station, ctx, "static_rgb")[:, :, :3].astype(int)
    assert rgb.shape == (128, 128, 3)
    red = (rgb[:, :, 0] > 150) & (rgb[:, :, 1] < 60) & (rgb[:, :, 2] < 60)
    blue_arm = (rgb[:, :, 2] > 120) & (rgb[:, :, 0] < 90)
    assert red.sum() >= 4, "the red block is visible"
    assert blue_arm.sum() >= 20, "the arm's blue links are visible"
    depth = _image(station, ctx, "static_depth")
    finite = depth[np.isfinite(depth)]
    assert 0.3 < np.median(finite) < 1.5  # metres from a camera ~0.8 m from the table


def _with_sampled_depth(sample: bool):
    scenario = load_scenario()
    for cam in scenario.cameras:
        cam.sample_depth = sample
    return scenario


def test_depth_rendered_on_read_leaves_what_policies_see_unchanged():
    """A depth image held every tick (``sample_depth``) or rendered only when read: the expert's
    episode, its RGB frames and plant states, is bit for bit the same; read at a tick, the
    unheld depth is the held one (the world at rest at t = 0)."""
    from sdp_drake.systems.rollout import build_closed_loop, expert_factory, run_episode

    instance = sample_instance(load_task("pick_block"), seed=0)
    runs = {}
    for sample in (True, False):
        loop = build_closed_loop(_with_sampled_depth(sample), expert_factory)
        assert loop.station.diagram.HasSubsystemNamed("static_depth_hold") == sample
        runs[sample] = run_episode(loop, instance, time_limit=1.0).rows
        ctx = loop.diagram.CreateDefaultContext()
        set_initial_state(loop.station.plant, loop.station.plant.GetMyMutableContextFromRoot(ctx), instance,
                          np.asarray(loop.station.scenario.home_q))
        if sample:  # the hold's state is its sample: take it at t = 0, as the first tick does
            hold = loop.station.diagram.GetSubsystemByName("static_depth_hold")
            camera = loop.station.diagram.GetSubsystemByName("static_camera")
            value = camera.depth_image_32F_output_port().Eval(camera.GetMyContextFromRoot(ctx))
            hold.GetMyMutableContextFromRoot(ctx).SetAbstractState(0, value)
        runs[f"depth_{sample}"] = _image(loop.station, loop.station.diagram.GetMyContextFromRoot(ctx), "static_depth")
    held, lazy = runs[True], runs[False]
    assert len(held) == len(lazy) == 10
    for a, b in zip(held, lazy):
        for key in ("static_rgb", "wrist_rgb", "plant_state", "action"):
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    np.testing.assert_array_equal(runs["depth_True"], runs["depth_False"])
    assert np.isfinite(runs["depth_False"]).mean() > 0.5  # the table, 0.68 of the view: a real depth image


def test_proprioception_and_ee_pose_agree_with_pinocchio(station):
    d, plant = station.diagram, station.plant
    ctx = d.CreateDefaultContext()
    rng = np.random.default_rng(0)
    kin = ArmKinematics(station.arm.X_WB)
    plant_ctx = plant.GetMyMutableContextFromRoot(ctx)
    for _ in range(5):
        q = rng.uniform(-2, 2, 6)
        fingers = rng.uniform(0, 0.045, 2)
        for name, value in zip(station.arm.arm_joint_names, q):
            plant.GetJointByName(name).set_angle(plant_ctx, value)
        for name, value in zip(station.arm.finger_joint_names, fingers):
            plant.GetJointByName(name).set_translation(plant_ctx, value)
        proprio = d.GetOutputPort("proprioception").Eval(ctx)
        np.testing.assert_allclose(proprio, np.concatenate([q, fingers]), atol=1e-12)
        np.testing.assert_allclose(d.GetOutputPort("gripper_state").Eval(ctx), [fingers.sum(), 0.0], atol=1e-12)
        p, R = kin.fk(q)
        p_port, R_port, _ = action_to_pose(np.concatenate([d.GetOutputPort("ee_pose").Eval(ctx), [0.0]]))
        np.testing.assert_allclose(p_port, p, atol=1e-9)
        np.testing.assert_allclose(R_port, R, atol=1e-9)


def _write(tmp_path, text):
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return path


def test_mistyped_scenario_key_is_named(tmp_path):
    text = DEFAULT_SCENARIO.read_text().replace("policy_period:", "policy_perod:")
    with pytest.raises(ScenarioError, match="policy_perod"):
        load_scenario(_write(tmp_path, text))


def test_missing_model_file_is_named(tmp_path):
    text = DEFAULT_SCENARIO.read_text().replace("objects/red_block.sdf", "objects/no_such_block.sdf")
    with pytest.raises(FileNotFoundError, match="no_such_block.sdf"):
        load_scenario(_write(tmp_path, text))


def test_scenario_without_wrist_camera_is_rejected(tmp_path):
    text = DEFAULT_SCENARIO.read_text().replace("name: wrist", "name: hand")
    with pytest.raises(ScenarioError, match="wrist"):
        load_scenario(_write(tmp_path, text))


@pytest.mark.parametrize("broken, named", [("policy_period:", "policy_perod"), ("objects/red_block.sdf", "no_such.sdf")])
def test_collect_with_a_bad_scenario_prints_one_line_and_writes_nothing(tmp_path, capsys, broken, named):
    from sdp_drake.cli import main

    bad = DEFAULT_SCENARIO.read_text().replace(broken, "policy_perod:" if broken.endswith(":") else "objects/no_such.sdf")
    path = _write(tmp_path, bad)
    out = tmp_path / "demos.hdf5"
    assert main(["collect", "--task", "pick_block", "--episodes", "1", "--out", str(out), "--scenario", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and named in err[0]
    assert not out.exists() and not (tmp_path / "demos.hdf5.parts").exists()
