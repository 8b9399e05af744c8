"""The EMMA rig geometry (hand-eye extrinsics): arm mounts and ego camera in the base frame, grippers by FK.

:class:`RigGeometry` places both arm ``base_link`` frames and the ego (Aria) camera in the robot ``base``
frame (x forward, y left, z up, on the ground under the turning centre). The ego camera looks forward,
pitched down by ``ego_tilt_deg``, with OpenCV axes (x right, y down, z optical). The simulator
(``envs/mjcf.py``), the robots and the robot dataset converter all place the arms and the camera with it
(the schema's robot observations built from it are in :mod:`lerobot_emma.robot_observation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_emma.embodiment import viperx
from lerobot_emma.geometry import invert_pose, pose_to_position_quat, se2_to_matrix, transform_points

#: The rig's cameras: the Aria glasses on the head and a D405 on each wrist (the schema's image keys).
CAMERA_NAMES = ("ego", "wrist_left", "wrist_right")


@dataclass(frozen=True)
class ArmMount:
    """Pose of an arm's ``base_link`` in the robot ``base`` frame: position (m), URDF rpy (rad)."""

    pos: tuple[float, float, float]
    rpy: tuple[float, float, float] = (math.pi, 0.0, 0.0)  # inverted: z down, x forward


@dataclass(frozen=True)
class RigGeometry:
    """Arm mounts and ego camera of the EMMA rig in the base frame (defaults: the simulated robot)."""

    left_mount: ArmMount = field(default_factory=lambda: ArmMount((0.2, 0.3, 1.15)))
    right_mount: ArmMount = field(default_factory=lambda: ArmMount((0.2, -0.3, 1.15)))
    ego_pos: tuple[float, float, float] = (0.1, 0.0, 1.6)  # adult eye height
    # Mounted to emulate an adult's hand-eye configuration (paper Sec. III): the simulated person's median head
    # pitch while manipulating is 35.5 deg (20 deg while walking); 45 deg framed the scene unlike the human data.
    ego_tilt_deg: float = 35.0
    ego_fovy_deg: float = 90.0


def rot_rpy(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF rpy rotation: R = Rz(yaw) Ry(pitch) Rx(roll), i.e. extrinsic x-y-z Euler angles."""
    return Rotation.from_euler("xyz", rpy).as_matrix()


def mount_transform(mount: ArmMount) -> np.ndarray:
    """4x4 pose of an arm's ``base_link`` in the robot ``base`` frame."""
    t = np.eye(4)
    t[:3, :3] = rot_rpy(mount.rpy)
    t[:3, 3] = mount.pos
    return t


def base_T_camera(rig: RigGeometry) -> np.ndarray:
    """4x4 pose of the ego camera (OpenCV axes) in the base frame."""
    tilt = math.radians(rig.ego_tilt_deg)
    x_right = np.array([0.0, -1.0, 0.0])
    z_optical = np.array([math.cos(tilt), 0.0, -math.sin(tilt)])
    y_down = np.cross(z_optical, x_right)
    t = np.eye(4)
    t[:3, :3] = np.stack([x_right, y_down, z_optical], axis=1)
    t[:3, 3] = rig.ego_pos
    return t


def world_T_base(base_pose: np.ndarray) -> np.ndarray:
    """(..., 4, 4) poses of the base on the ground from (..., 3) poses (x, y, heading)."""
    planar = se2_to_matrix(base_pose)
    t = np.zeros((*planar.shape[:-2], 4, 4))
    t[..., :2, :2] = planar[..., :2, :2]
    t[..., :2, 3] = planar[..., :2, 2]
    t[..., 2, 2] = t[..., 3, 3] = 1.0
    return t


def grippers_in_base(joints: np.ndarray, rig: RigGeometry) -> np.ndarray:
    """(..., 2, 3) left and right gripper (``ee_gripper_link``) positions in the base frame by FK."""
    joints = np.asarray(joints, dtype=np.float64)
    half = len(viperx.JOINT_NAMES)
    if joints.shape[-1] != 2 * half:
        raise ValueError(f"joints must have {2 * half} values per frame (left, right), got shape {joints.shape}")
    out = []
    for mount, q in ((rig.left_mount, joints[..., :half]), (rig.right_mount, joints[..., half:])):
        out.append(transform_points(mount_transform(mount), viperx.ee_position(q[..., : len(viperx.ARM_JOINT_NAMES)])))
    return np.stack(out, axis=-2)


def grippers_in_camera(joints: np.ndarray, rig: RigGeometry) -> np.ndarray:
    """(..., 6) gripper xyz L, R in the ego camera frame: ``observation.ee_pos`` for robot frames."""
    camera_T_base = invert_pose(base_T_camera(rig))
    return transform_points(camera_T_base, grippers_in_base(joints, rig)).reshape(*np.shape(joints)[:-1], 6)


def camera_pose_in_world(base_pose: np.ndarray, rig: RigGeometry) -> np.ndarray:
    """``observation.camera_pose`` (xyz + quaternion xyzw) of the ego camera for a base pose."""
    position, quat = pose_to_position_quat(world_T_base(base_pose) @ base_T_camera(rig))
    return np.concatenate([position, quat])


__all__ = [
    "CAMERA_NAMES",
    "ArmMount",
    "RigGeometry",
    "base_T_camera",
    "camera_pose_in_world",
    "grippers_in_base",
    "grippers_in_camera",
    "mount_transform",
    "rot_rpy",
    "world_T_base",
]
