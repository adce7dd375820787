"""The station: arm, gripper, table and scene in a MultibodyPlant, two RGB-D cameras, the
trajectory controller, and optionally Meshcat, in one Diagram built from a :class:`Scenario`.

Exported ports (stable names; a policy-shaped system connects to these and nothing else):

========================  ======  ================================================================
port                      kind    meaning
========================  ======  ================================================================
``action_chunk``          input   7k vector, the chunk of TCP targets (``sdp_drake.actions``)
``chunk_id``              input   1-vector, incremented by the producer for every new chunk
``static_rgb``            output  ImageRgba8U of the static camera, sampled at the policy rate
``static_depth``          output  ImageDepth32F of the static camera (if ``depth``; see below)
``wrist_rgb``             output  ImageRgba8U of the wrist camera
``wrist_depth``           output  ImageDepth32F of the wrist camera (if ``depth``; see below)
``proprioception``        output  8-vector: 6 arm joint angles (rad), left and right finger (m)
``arm_state``             output  16-vector: the 8 positions above, then their velocities
``gripper_state``         output  2-vector: opening (m, left + right finger) and its rate (m/s)
``ee_pose``               output  6-vector: TCP position (m) and orientation as in the action
``controller_status``     output  3-vector: [ready, executing chunk id, code] (see controller)
``plant_state``           output  the full plant state (privileged: experts, success checks)
``body_poses``            output  the plant's body poses (privileged)
========================  ======  ================================================================

Cameras sample (and so render) only at the policy rate, never at the plant rate; they sample at
``t = n * policy_period`` and policy-shaped systems update just after, at
``n * policy_period + POLICY_OFFSET``, so that they see the frame of the current tick. Depth
images are rendered only when read, from the state of that moment, unless a camera's
``sample_depth`` holds them at the policy rate like the RGB (rendered every tick, read or not).
"""

from __future__ import annotations

import re
import weakref
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    LightParameter,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    RenderCameraCore,
    Rgba,
    Role,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain, ZeroOrderHold
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, RgbdSensor

from sdp_drake.actions import ACTION_DIM, pose_to_action
from sdp_drake.models import MODELS_DIR, PACKAGE_NAME
from sdp_drake.systems.arm import ArmModel, add_arm, instance_state_indices
from sdp_drake.systems.controller import TrajectoryController
from sdp_drake.systems.frame_hold import FrameHold
from sdp_drake.systems.renderer import make_render_engine
from sdp_drake.systems.scenario import (
    CameraConfig,
    Scenario,
    executed_steps,
    load_scenario,
    model_url,
    resolve_model_url,
    scenario_with,
)
from sdp_drake.systems.tasks import colour_of, load_task_file

RENDERER = "vtk"
# Meshcat's camera (position, target; world frame, m) on a station's Meshcat: in front of the
# table on the bin's side, looking at the middle of the workspace, so that the live view and
# saved recordings open framed on the table and the arm (Meshcat's own default view shows them
# as a small patch in the middle of its ground grid: about a quarter as many arm pixels).
MESHCAT_CAMERA: tuple[tuple[float, float, float], tuple[float, float, float]] = ((1.3, -1.0, 0.9), (0.3, 0.0, 0.25))
# Policy-shaped systems update this long after each camera sample (see module docstring).
POLICY_OFFSET = 1e-4


@dataclass
class Station:
    """A built station: the diagram and the handles that tasks, experts and rollouts need."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    arm: ArmModel
    scenario: Scenario
    objects: dict[str, ModelInstanceIndex]
    controller: TrajectoryController
    visualizer: MeshcatVisualizer | None
    meshcat: Meshcat | None
    frame_holds: dict[str, FrameHold] = field(default_factory=dict)  # RGB port -> its hold
    render_context: Context | None = None  # where the holds render what is read (frame_hold.render_state)


class _EePose(LeafSystem):
    """TCP pose in the action convention, from the plant's body poses."""

    def __init__(self, plant: MultibodyPlant, arm: ArmModel):
        super().__init__()
        self._tcp_body = arm.tcp_frame.body().index()
        self._X_BT = arm.tcp_frame.GetFixedPoseInBodyFrame()
        self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclareVectorOutputPort("ee_pose", 6, self._calc)

    def _calc(self, context, output) -> None:
        X_WT = self.get_input_port(0).Eval(context)[int(self._tcp_body)] @ self._X_BT
        output.SetFromVector(pose_to_action(X_WT.translation(), X_WT.rotation().matrix(), 0.0)[:6])


def _add_camera(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph: SceneGraph,
                arm: ArmModel, cam: CameraConfig, period: float) -> dict[str, object]:
    if cam.parent == "world":
        frame = plant.world_frame()
    else:
        frame = plant.GetFrameByName(cam.parent, arm.instance)
    parent_id = plant.GetBodyFrameIdOrThrow(frame.body().index())
    X_PC = frame.GetFixedPoseInBodyFrame() @ cam.pose.transform()
    core = RenderCameraCore(
        RENDERER,
        CameraInfo(cam.width, cam.height, np.radians(cam.fov_y_deg)),
        ClippingRange(cam.near, cam.far),
        RigidTransform(),
    )
    sensor = builder.AddNamedSystem(
        f"{cam.name}_camera",
        RgbdSensor(parent_id, X_PC, ColorRenderCamera(core, False),
                   DepthRenderCamera(core, DepthRange(cam.near * 1.01, cam.far * 0.99))),
    )
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())

    def held(kind: str, port, model) -> object:
        hold = builder.AddNamedSystem(f"{cam.name}_{kind}_hold", ZeroOrderHold(period, AbstractValue.Make(model)))
        builder.Connect(port, hold.get_input_port())
        return hold.get_output_port()

    rgb = builder.AddNamedSystem(f"{cam.name}_rgb_hold", FrameHold(
        sensor, period, cam.width, cam.height, plant.get_state_output_port().size()))
    builder.Connect(sensor.color_image_output_port(), rgb.GetInputPort("image"))
    builder.Connect(plant.get_state_output_port(), rgb.GetInputPort("plant_state"))
    ports = {f"{cam.name}_rgb": rgb}
    if cam.depth:  # a hold renders at every tick, read or not; the bare port only when read
        depth = sensor.depth_image_32F_output_port()
        ports[f"{cam.name}_depth"] = (held("depth", depth, ImageDepth32F(cam.width, cam.height))
                                      if cam.sample_depth else depth)
    return ports


def _add_model(parser: Parser, url: str, rgba: list[float] | None) -> ModelInstanceIndex:
    """One model from ``url`` (a package:// or file:// URL or a path: scenario.resolve_model_url);
    with ``rgba``, every visual's diffuse colour replaced by it."""
    if rgba is None:
        (instance,) = parser.AddModels(url=model_url(url))
        return instance
    path = resolve_model_url(url)
    colour = " ".join(f"{c:g}" for c in (*rgba, 1.0)[:4])
    text = re.sub(r"<diffuse>[^<]*</diffuse>", f"<diffuse>{colour}</diffuse>", path.read_text())
    (instance,) = parser.AddModelsFromString(text, path.suffix.lstrip("."))
    return instance


def _lights(scenario: Scenario) -> list[LightParameter]:
    """Drake's default lighting (none given: one white headlight per camera) unless the scenario varies it."""
    if scenario.light_intensity == 1.0 and list(scenario.light_rgb) == [1.0, 1.0, 1.0]:
        return []
    return [LightParameter(type="directional", frame="camera", intensity=scenario.light_intensity,
                           color=Rgba(*scenario.light_rgb, 1.0), direction=[0.0, 0.0, 1.0])]


def build_station(scenario: Scenario, meshcat: Meshcat | None = None) -> Station:
    """Build the station diagram for ``scenario``; add Meshcat visualisation when given, its
    camera set to :data:`MESHCAT_CAMERA`."""
    builder = DiagramBuilder()
    plant, scene_graph, arm, objects = _add_world(builder, scenario)
    controller = _add_controller(builder, plant, arm, scenario)
    _add_state_outputs(builder, plant, arm)
    frame_holds: dict[str, FrameHold] = {}
    if scenario.render_cameras:
        scene_graph.AddRenderer(RENDERER, make_render_engine(_lights(scenario)))  # this process's kind
        for cam in scenario.cameras:
            for name, port in _add_camera(builder, plant, scene_graph, arm, cam, scenario.policy_period).items():
                if isinstance(port, FrameHold):
                    frame_holds[name], port = port, port.get_output_port()
                builder.ExportOutput(port, name)

    visualizer = None
    if meshcat is not None:
        meshcat.SetCameraPose(*(np.array(p, float) for p in MESHCAT_CAMERA))
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration, publish_period=1 / 30))
    diagram = builder.Build()
    diagram.set_name("station")
    station = Station(diagram, plant, scene_graph, arm, scenario, objects, controller, visualizer, meshcat, frame_holds)
    for hold in frame_holds.values():
        hold.station_ref = weakref.ref(station)  # renders its held ticks in the station's second context
    return station




def _add_world(builder: DiagramBuilder, scenario: Scenario) -> tuple[MultibodyPlant, SceneGraph, ArmModel,
                                                                      dict[str, ModelInstanceIndex]]:
    """The plant and scene graph of ``scenario``: the arm, the table and the objects, finalised."""
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=scenario.time_step,
            discrete_contact_approximation="sap",
            contact_model="hydroelastic_with_fallback",
        ),
        builder,
    )
    parser = Parser(plant)
    parser.package_map().Add(PACKAGE_NAME, str(MODELS_DIR))
    arm = add_arm(plant, parser, scenario.arm_base.transform())

    table = _add_model(parser, scenario.table, scenario.table_rgba)
    plant.WeldFrames(plant.world_frame(), plant.GetBodyByName("table_top", table).body_frame())
    objects: dict[str, ModelInstanceIndex] = {}
    for obj in scenario.objects:
        instance = _add_model(parser, obj.file, obj.rgba)
        if plant.GetModelInstanceName(instance) != obj.name:
            raise ValueError(f"object {obj.name!r}: its model file names the model "
                             f"{plant.GetModelInstanceName(instance)!r}; use that name")
        objects[obj.name] = instance
        base = plant.get_body(plant.GetBodyIndices(instance)[0])
        if obj.fixed:
            plant.WeldFrames(plant.world_frame(), base.body_frame(), obj.pose.transform())
        else:
            plant.SetDefaultFloatingBaseBodyPose(base, obj.pose.transform())
    # Bodies joined by a joint (the drawer and its cabinet) do not collide: Finalize filters them.
    plant.Finalize()
    return plant, scene_graph, arm, objects


def _add_controller(builder: DiagramBuilder, plant: MultibodyPlant, arm: ArmModel,
                    scenario: Scenario) -> TrajectoryController:
    """The trajectory controller between the action-chunk inputs and the arm's desired state."""
    controller = builder.AddNamedSystem(
        "controller",
        TrajectoryController(
            plant=plant,
            arm=arm,
            chunk_size=scenario.chunk_size,
            update_period=scenario.controller_period,
            # A chunk of n executed targets lasts n policy ticks: it ends two controller periods
            # early, so that the controller is ready at the policy tick that follows.
            min_duration=executed_steps(scenario) * scenario.policy_period - 2 * scenario.controller_period,
            execute_steps=executed_steps(scenario),
        ),
    )
    state_port = plant.get_state_output_port(arm.instance)
    builder.Connect(state_port, controller.GetInputPort("arm_state"))
    builder.Connect(controller.GetOutputPort("desired_state"), plant.get_desired_state_input_port(arm.instance))
    builder.ExportInput(controller.GetInputPort("action_chunk"), "action_chunk")
    builder.ExportInput(controller.GetInputPort("chunk_id"), "chunk_id")
    builder.ExportOutput(controller.GetOutputPort("status"), "controller_status")

    return controller


def _add_state_outputs(builder: DiagramBuilder, plant: MultibodyPlant, arm: ArmModel) -> None:
    """The exported outputs a policy and the recorder read: arm state, proprioception, gripper,
    the TCP pose, the plant's state and body poses."""
    state_port = plant.get_state_output_port(arm.instance)
    # Proprioception: [6 arm joints, left finger, right finger] out of the instance state.
    q_idx, v_idx = instance_state_indices(plant, arm.instance, arm.joint_names)
    nq = plant.num_positions(arm.instance)
    select = np.zeros((16, nq + plant.num_velocities(arm.instance)))
    for row, (qi, vi) in enumerate(zip(q_idx, v_idx)):
        select[row, qi] = 1.0
        select[8 + row, nq + vi] = 1.0
    arm_state = builder.AddNamedSystem("arm_state_select", MatrixGain(select))
    builder.Connect(state_port, arm_state.get_input_port())
    builder.ExportOutput(arm_state.get_output_port(), "arm_state")
    proprio = builder.AddNamedSystem("proprioception_select", MatrixGain(select[:8]))
    builder.Connect(state_port, proprio.get_input_port())
    builder.ExportOutput(proprio.get_output_port(), "proprioception")
    gripper = np.zeros_like(select[:2])
    gripper[0, q_idx[6:]] = 1.0
    gripper[1, nq + v_idx[6:]] = 1.0
    gripper_state = builder.AddNamedSystem("gripper_state_select", MatrixGain(gripper))
    builder.Connect(state_port, gripper_state.get_input_port())
    builder.ExportOutput(gripper_state.get_output_port(), "gripper_state")

    ee = builder.AddNamedSystem("ee_pose", _EePose(plant, arm))
    builder.Connect(plant.get_body_poses_output_port(), ee.get_input_port())
    builder.ExportOutput(ee.get_output_port(), "ee_pose")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")



def execute_chunk(station: Station, simulator: Simulator, chunk: np.ndarray, chunk_id: float,
                  *, timeout: float = 5.0) -> np.ndarray:
    """Send one action chunk to a station simulated on its own and run it to the end.

    For a ``simulator`` of ``station.diagram`` itself (no policy connected, e.g. in a notebook):
    fixes the ``action_chunk`` input to ``chunk`` (``(k, 7)`` or flattened, sdp_drake.actions)
    and ``chunk_id`` to ``chunk_id``, which must differ from the id the controller consumed last,
    then advances in steps of the controller period until ``controller_status`` reports this
    chunk consumed and its trajectory finished (or stopped, for a chunk that failed). Returns
    that status, ``[ready, chunk id, code]``; raises ``TimeoutError`` when the chunk has not
    finished ``timeout`` simulated seconds later.
    """
    diagram = station.diagram
    if simulator.get_system() is not diagram:
        raise ValueError("execute_chunk needs a Simulator of station.diagram itself")
    context = simulator.get_mutable_context()
    chunk_port, id_port = diagram.GetInputPort("action_chunk"), diagram.GetInputPort("chunk_id")
    vector = np.asarray(chunk, float).ravel()
    if vector.size != chunk_port.size():
        raise ValueError(f"a chunk for this station has {chunk_port.size()} entries "
                         f"({chunk_port.size() // ACTION_DIM} targets), got {vector.size}")
    status_port = diagram.GetOutputPort("controller_status")
    chunk_id = float(chunk_id)
    if status_port.Eval(context)[1] == chunk_id:  # (the status depends on no input)
        raise ValueError(f"chunk_id {chunk_id:g} is the id of the chunk consumed last; use a new one")
    chunk_port.FixValue(context, vector)
    id_port.FixValue(context, [chunk_id])
    step = station.scenario.controller_period
    t_end = context.get_time() + timeout
    while context.get_time() < t_end - 1e-9:
        simulator.AdvanceTo(min(t_end, context.get_time() + step))
        status = status_port.Eval(context).copy()
        if status[1] == chunk_id and status[0] == 1.0:
            return status
    raise TimeoutError(f"chunk {chunk_id:g} did not finish within {timeout:g} s of simulated time")


def rgb_pixels(image) -> np.ndarray:
    """A copy of the RGB channels (H, W, 3) uint8 of a Drake ``ImageRgba8U``."""
    return np.asarray(image.data)[:, :, :3].copy()  # one copy: np.array would copy twice


def camera_images(station: Station, context: Context) -> dict[str, np.ndarray]:
    """The camera outputs of ``station.diagram`` in its root ``context``, as arrays.

    Keys are the exported port names in scenario order (``static_rgb``, ``static_depth``, ...):
    ``*_rgb`` are ``(H, W, 3)`` uint8, ``*_depth`` ``(H, W)`` float32 in metres (``inf`` beyond
    the camera's far plane). Empty when the scenario does not render its cameras.
    """
    images = {}
    for cam in station.scenario.cameras:
        for kind in ("rgb", "depth"):
            name = f"{cam.name}_{kind}"
            if station.diagram.HasOutputPort(name):
                image = station.diagram.GetOutputPort(name).Eval(context)
                images[name] = rgb_pixels(image) if kind == "rgb" else np.asarray(image.data)[:, :, 0].copy()
    return images


def free_body_xy_columns(plant: MultibodyPlant, bodies: list[str]) -> list[int]:
    """The columns of the plant's state holding each named free body's world x and y, in the
    order given (see :func:`free_body_position_columns`)."""
    return free_body_position_columns(plant, bodies, (4, 5))


def free_body_position_columns(plant: MultibodyPlant, bodies: list[str], offsets: tuple[int, ...]) -> list[int]:
    """The columns of the plant's state (``plant_state``, and so of a recording's ``states``)
    at ``offsets`` into each named free body's positions, body by body in the order given.

    A quaternion floating joint orders its positions (qw, qx, qy, qz, x, y, z)."""
    columns = []
    for name in bodies:
        body = plant.GetBodyByName(name)
        joints = [plant.get_joint(j) for j in plant.GetJointIndices(body.model_instance())]
        floating = [j for j in joints if j.child_body().index() == body.index() and j.type_name() == "quaternion_floating"]
        if not floating:
            raise ValueError(f"body {name!r} is not a free body (no quaternion floating joint)")
        columns += [floating[0].position_start() + k for k in offsets]
    return columns


def block_state_layout(scenario: Scenario | None = None) -> list[dict[str, Any]]:
    """Each task block of the station built from ``scenario`` (default: the packaged one), in
    tasks.yaml's block order: its body, colour word, and the columns of the plant's state holding
    its world (x, y) and its quaternion (qw, qx, qy, qz). Collection writes this into each data
    file (``block_columns``), so that training finds the columns without building a plant."""
    scene = scenario_with(scenario if scenario is not None else load_scenario(), render_cameras=False)
    plant = build_station(scene).plant
    return [{"body": b, "colour": colour_of(b), "xy": free_body_position_columns(plant, [b], (4, 5)),
             "quaternion": free_body_position_columns(plant, [b], (0, 1, 2, 3))}
            for b in load_task_file().blocks]


def block_xy_columns() -> list[int]:
    """Every task block's (x, y) columns of the default station's state, in tasks.yaml's block order."""
    return [c for block in block_state_layout() for c in block["xy"]]


def block_quaternion_columns() -> list[int]:
    """Every task block's (qw, qx, qy, qz) columns of the default station's state, in tasks.yaml's block order."""
    return [c for block in block_state_layout() for c in block["quaternion"]]


def block_colours() -> list[str]:
    """The colour word of each block of :func:`block_xy_columns`, in the same order."""
    return [colour_of(b) for b in load_task_file().blocks]
