"""Load the 6-DoF arm with its parallel gripper into a MultibodyPlant.

:func:`add_arm` parses ``models/arm/ur5e_gripper.urdf``, welds it to the world, gives every
actuator implicit PD gains and switches gravity off for the arm's model instance, and returns
an :class:`ArmModel` describing what was added.

Two modelling choices to keep in mind:

- **Implicit PD control.** Each of the 8 actuators gets ``PdControllerGains``; the plant then
  computes ``u = clamp(-Kp (q - q_d) - Kd (v - v_d), -effort_limit, effort_limit)`` from the
  plant's *desired state* input port (``plant.get_desired_state_input_port(instance)``, 16
  entries: q_d then v_d in actuator order) inside its own discrete step. Drake only supports
  this with the SAP discrete contact approximation, and SAP treats the PD terms implicitly, so
  the stiff gains below are stable at 1-2 ms time steps. :func:`add_arm` sets SAP on the plant
  (it must be called before ``Finalize``).
- **No gravity on the arm.** ``plant.set_gravity_enabled(instance, False)`` stands in for the
  gravity compensation of a real arm's controller: the PD loop then only has to track, so a held
  configuration has no steady-state sag. Gravity still acts on everything else (objects in the
  gripper pull on the fingers and the arm through contact).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import DiscreteContactApproximation, MultibodyPlant
from pydrake.multibody.tree import Frame, JointActuatorIndex, ModelInstanceIndex, PdControllerGains

from sdp_drake.models import MODELS_DIR, PACKAGE_NAME

ARM_URL = f"package://{PACKAGE_NAME}/arm/ur5e_gripper.urdf"

ARM_JOINTS: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
FINGER_JOINTS: tuple[str, ...] = ("left_finger_joint", "right_finger_joint")
TCP_FRAME = "tcp"
BASE_LINK = "base_link"

# PD gains, per joint name: (Kp [N m/rad or N/m], Kd [N m s/rad or N s/m]).
#
# The shoulder and elbow see 0.5-4 kg m^2 of reflected inertia, the wrists 0.01-0.1 kg m^2.
# Without feed-forward the tracking lag while accelerating is about M qdd / Kp: at the 8 rad/s^2
# acceleration limit and M = 4 kg m^2 that is 3 mrad for Kp = 1e4 (about 2 mm at the TCP).
# Kd is chosen at or above critical damping for the largest inertia each joint sees (measured
# diagonal of M over random configurations: pan 0.23-4.4, lift 0.7-4.6, elbow 0.56-0.97,
# wrist 1 0.03-0.04, wrist 2 0.018, wrist 3 0.0014 kg m^2); since the desired velocity is tracked
# too, extra damping costs no tracking accuracy and kills overshoot.
# Torques stay clamped by the URDF effort limits (150 / 28 N m).
#
# Fingers: Kp = 1000 N/m, so commanding "closed" on a 4-5 cm block (about 2 cm of penetration
# demand per finger) squeezes with about 20 N per finger, well inside the 40 N effort limit and
# ~10x what friction (mu ~ 0.5-1) needs to hold 0.1 kg; Kd = 20 N s/m over-damps the 0.05 kg
# finger so it closes without bouncing off the block.
ARM_PD_GAINS: dict[str, tuple[float, float]] = {
    "shoulder_pan_joint": (10000.0, 400.0),
    "shoulder_lift_joint": (10000.0, 400.0),
    "elbow_joint": (10000.0, 250.0),
    "wrist_1_joint": (1500.0, 20.0),
    "wrist_2_joint": (1500.0, 20.0),
    "wrist_3_joint": (1500.0, 5.0),
    "left_finger_joint": (1000.0, 20.0),
    "right_finger_joint": (1000.0, 20.0),
}


@dataclass(frozen=True)
class JointLimits:
    """Limits of the 6 arm joints (rad, rad/s, rad/s^2), in :data:`ARM_JOINTS` order."""

    position_lower: np.ndarray
    position_upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


@dataclass(frozen=True)
class GripperLimits:
    """Limits of the gripper *opening* (left + right finger), m, m/s, m/s^2.

    Each finger moves half the opening, so the opening limits are twice the per-finger ones.
    """

    opening_max: float
    velocity: float
    acceleration: float


@dataclass(frozen=True)
class ArmModel:
    """What :func:`add_arm` put into the plant."""

    instance: ModelInstanceIndex
    arm_joint_names: tuple[str, ...]
    finger_joint_names: tuple[str, ...]
    arm_limits: JointLimits
    gripper_limits: GripperLimits
    tcp_frame: Frame
    X_WB: RigidTransform

    @property
    def joint_names(self) -> tuple[str, ...]:
        """All 8 actuated joints: the 6 arm joints, then left and right finger."""
        return self.arm_joint_names + self.finger_joint_names


def _read_limits(plant: MultibodyPlant, instance: ModelInstanceIndex) -> tuple[JointLimits, GripperLimits]:
    def scalar(values: np.ndarray) -> float:
        return float(np.asarray(values).ravel()[0])

    lo, hi, vel, acc = [], [], [], []
    for name in ARM_JOINTS:
        j = plant.GetJointByName(name, instance)
        lo.append(scalar(j.position_lower_limits()))
        hi.append(scalar(j.position_upper_limits()))
        vel.append(scalar(j.velocity_upper_limits()))
        acc.append(scalar(j.acceleration_upper_limits()))
    arm = JointLimits(np.array(lo), np.array(hi), np.array(vel), np.array(acc))

    fingers = [plant.GetJointByName(name, instance) for name in FINGER_JOINTS]
    gripper = GripperLimits(
        opening_max=sum(scalar(f.position_upper_limits()) for f in fingers),
        velocity=2.0 * min(scalar(f.velocity_upper_limits()) for f in fingers),
        acceleration=2.0 * min(scalar(f.acceleration_upper_limits()) for f in fingers),
    )
    for name, value in [("velocity", arm.velocity), ("acceleration", arm.acceleration)]:
        if not np.all(np.isfinite(value)) or np.any(value <= 0):
            raise ValueError(f"the arm URDF must give finite positive {name} limits, got {value}")
    return arm, gripper


def add_arm(plant: MultibodyPlant, parser: Parser, X_WB: RigidTransform) -> ArmModel:
    """Add the arm + gripper to ``plant`` (not yet finalized), base welded to the world at X_WB.

    Sets the plant's discrete contact approximation to SAP (required by the implicit PD gains),
    PD gains :data:`ARM_PD_GAINS` on all 8 actuators and disables gravity on the arm's model
    instance (see the module docstring).
    """
    if plant.is_finalized():
        raise RuntimeError("add_arm needs a MultibodyPlant that is not finalized yet")
    if plant.time_step() <= 0:
        raise ValueError("add_arm needs a discrete MultibodyPlant (time step 1-2 ms)")
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(MODELS_DIR))
    (instance,) = parser.AddModelsFromUrl(ARM_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(BASE_LINK, instance), X_WB)

    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    # GetJointActuatorIndices(instance) is empty before Finalize: scan all actuators.
    for i in range(plant.num_actuators()):
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() != instance:
            continue
        kp, kd = ARM_PD_GAINS[actuator.joint().name()]
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
    plant.set_gravity_enabled(instance, False)
    gained = [plant.get_joint_actuator(JointActuatorIndex(i)).joint().name() for i in range(plant.num_actuators()) if plant.get_joint_actuator(JointActuatorIndex(i)).model_instance() == instance]
    if sorted(gained) != sorted(ARM_PD_GAINS):
        raise ValueError(f"expected actuators on {sorted(ARM_PD_GAINS)}, the URDF has {sorted(gained)}")

    arm_limits, gripper_limits = _read_limits(plant, instance)
    return ArmModel(
        instance=instance,
        arm_joint_names=ARM_JOINTS,
        finger_joint_names=FINGER_JOINTS,
        arm_limits=arm_limits,
        gripper_limits=gripper_limits,
        tcp_frame=plant.GetFrameByName(TCP_FRAME, instance),
        X_WB=X_WB,
    )


def actuator_joint_names(plant: MultibodyPlant, instance: ModelInstanceIndex) -> list[str]:
    """The joint each actuator of ``instance`` drives, in the plant's actuator order.

    This is the order of ``plant.get_desired_state_input_port(instance)``; the URDF lists the
    finger transmissions first, so it is not the joint order.
    """
    return [plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices(instance)]


def instance_state_indices(
    plant: MultibodyPlant, instance: ModelInstanceIndex, joint_names: tuple[str, ...] | list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """Where each named 1-dof joint sits in the instance's state (finalized plant).

    Returns ``(q_index, v_index)``: ``state[q_index]`` are the joints' positions and
    ``state[n_q + v_index]`` their velocities, for the instance state
    ``[q_instance, v_instance]`` that ``plant.get_state_output_port(instance)`` gives.
    """
    if not plant.is_finalized():
        raise RuntimeError("instance_state_indices needs a finalized plant")

    def local(global_index: int, selector, n: int) -> int:
        ids = selector(instance, np.arange(n, dtype=float)).astype(int)
        return int(np.flatnonzero(ids == global_index)[0])

    q_index, v_index = [], []
    for name in joint_names:
        joint = plant.GetJointByName(name, instance)
        q_index.append(local(joint.position_start(), plant.GetPositionsFromArray, plant.num_positions()))
        v_index.append(local(joint.velocity_start(), plant.GetVelocitiesFromArray, plant.num_velocities()))
    return np.array(q_index, dtype=int), np.array(v_index, dtype=int)
