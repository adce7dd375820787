"""The action convention shared by the expert, the policy and the trajectory controller.

An action is a 7-vector, one end-effector target, all in the **world frame**:

- ``[0:3]`` position of the tool centre point (``tcp`` frame of the arm URDF), metres;
- ``[3:6]`` orientation as a rotation vector ``r`` with ``R_WT = Exp(r) @ R_DOWN``: the
  rotation that takes the nominal "gripper pointing down" orientation to the target, expressed
  in the world frame. ``r = 0`` points the fingers straight down with the jaws closing along
  world y; ``r = (0, 0, a)`` is a yaw by ``a``; ``r = (a, 0, 0)`` rolls (tilts) the gripper
  about world x. Measuring from ``R_DOWN`` keeps ``r`` near zero for table-top work, far from
  the rotation vector's discontinuity at ``|r| = pi``;
- ``[6]`` gripper opening (distance between the finger pads), metres, 0 (closed) to
  :data:`GRIPPER_MAX_OPENING`.

An action chunk is ``k`` such targets, ``(k, 7)``; in Drake ports it travels flattened
row-major as a ``7 k`` vector.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

ACTION_DIM = 7
GRIPPER_MAX_OPENING = 0.09
# TCP frame pointing down: x stays world x, y and z flip.
R_DOWN = np.diag([1.0, -1.0, -1.0])


def pose_to_action(p_WT: np.ndarray, R_WT: np.ndarray, opening: float) -> np.ndarray:
    """Encode a TCP pose in the world frame and a gripper opening as one action."""
    r = Rotation.from_matrix(R_WT @ R_DOWN.T).as_rotvec()
    return np.concatenate([np.asarray(p_WT, float), r, [float(opening)]])


def action_to_pose(action: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Decode one action into (position, rotation matrix, opening), all in the world frame."""
    a = np.asarray(action, float)
    if a.shape != (ACTION_DIM,):
        raise ValueError(f"an action has shape ({ACTION_DIM},), got {a.shape}")
    R = Rotation.from_rotvec(a[3:6]).as_matrix() @ R_DOWN
    return a[:3].copy(), R, float(a[6])


def chunk_from_vector(vector: np.ndarray) -> np.ndarray:
    """Reshape a flattened chunk (as carried by a Drake port) to ``(k, 7)``."""
    v = np.asarray(vector, float).ravel()
    if v.size == 0 or v.size % ACTION_DIM:
        raise ValueError(f"an action chunk has a multiple of {ACTION_DIM} entries, got {v.size}")
    return v.reshape(-1, ACTION_DIM)


def action_error(action: np.ndarray, target: np.ndarray) -> tuple[float, float, float]:
    """How far ``action`` is from ``target`` (both single actions): the position error (m), the
    orientation error (rad, the angle of the rotation between the two TCP orientations) and the
    gripper opening error (m), all non-negative."""
    p, R, opening = action_to_pose(action)
    p_target, R_target, opening_target = action_to_pose(target)
    angle = Rotation.from_matrix(R.T @ R_target).magnitude()
    return float(np.linalg.norm(p - p_target)), float(angle), abs(opening - opening_target)
