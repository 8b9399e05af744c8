"""The EMMA dataset schema: the one contract between converters, policy, sim env and robots.

Every EMMA dataset (human Aria recordings and robot episodes alike) is a LeRobotDataset v3 with exactly
the features of :func:`emma_features`, the same ``fps`` and ``robot_type``, so LeRobot's own
``lerobot-edit-dataset --operation.type=merge`` merges them and stock ``lerobot-train`` co-trains on the
result. LeRobot requires every frame to carry every feature: a modality an embodiment lacks (wrist
images and joints for humans, navigation for static robot episodes) is written as zeros and flagged
invalid in a mask, and the policy and the per-source statistics ignore it.

Units
    joints in radians; gripper as a normalized opening in [0, 1] (0 closed, 1 open); positions in
    metres; headings in radians (continuous along an episode in world frames, wrapped to [-pi, pi)
    when relative); base commands in m/s and rad/s.

Frames
    world   SLAM world of the Aria MPS trajectory for humans, odometry frame for robots. Gravity-aligned,
            z up.
    camera  the ego camera at time t: the rectified, upright pinhole view of the Aria RGB camera (on
            the human's head or on the robot's mast), OpenCV axes (x right, y down, z optical axis).
            Hand and gripper positions (``observation.ee_pos`` and the hand part of a predicted chunk)
            are expressed here, in the camera frame *at observation time t* (paper IV-A).
    base    the robot base at time t on the ground: x forward, y left, z up. For humans it is the
            retargeted base pose of paper Eq. 1 (or, with ``--convert.retarget=false``, the ground-projected head
            pose). Navigation targets are future base poses (x, y, heading) in this frame at t: our
            reading of the paper's "(x, y, omega)" navigation head, since a pose chunk integrates to
            the commands it implies.
    ego     the ground projection of the ego camera at time t (position under the camera, heading of
            the optical axis; :func:`lerobot_emma.geometry.ground_project`). The waypoint history
            ``observation.waypoints`` is expressed here (paper IV-A.2). On the robot the camera sits
            above the base's turning centre looking forward, so ego and base frames coincide up to
            the mount offset in the robot config.

Actions
    LeRobot builds an action chunk by stacking the ``action`` of future frames, so ``action`` holds
    per-frame targets in the *world* frame (plus their validity), and the current camera and base poses
    are stored as observations. The policy's processor expresses a chunk in the frames at t with
    :func:`express_action_chunk` (a per-frame chunk would become a chunk of chunks).

The robot command
    Env and robots execute a 16-D command: 14 joint targets (:data:`JOINT_NAMES`) and the base
    (linear m/s, angular rad/s), named :data:`ROBOT_COMMAND_NAMES`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from lerobot_emma.embodiment.viperx import JOINT_NAMES as ARM_JOINT_NAMES
from lerobot_emma.geometry import invert_pose, pose_matrix, se2_relative, transform_points

FPS = 30
ROBOT_TYPE = "emma"
WAYPOINT_HISTORY = 10  # K_h: at the default 0.2 m spacing (waypoints.D_THRESH), the last ~2 m travelled
IMAGE_SHAPE = (224, 224, 3)  # (height, width, channels) of every camera feature


class Embodiment(IntEnum):
    """Value of ``observation.embodiment``: selects stems, heads and per-source statistics."""

    HUMAN = 0
    ROBOT = 1


SIDES = ("left", "right")
JOINT_NAMES: tuple[str, ...] = tuple(f"{side}_{joint}" for side in SIDES for joint in ARM_JOINT_NAMES)
GRIPPER_INDICES = (JOINT_NAMES.index("left_gripper"), JOINT_NAMES.index("right_gripper"))
ROBOT_COMMAND_NAMES: tuple[str, ...] = (*(f"{j}.pos" for j in JOINT_NAMES), "base_linear.vel", "base_angular.vel")

# Feature keys.
OBS_IMAGE_EGO = "observation.images.ego"
OBS_IMAGE_WRIST_LEFT = "observation.images.wrist_left"
OBS_IMAGE_WRIST_RIGHT = "observation.images.wrist_right"
IMAGE_KEYS = (OBS_IMAGE_EGO, OBS_IMAGE_WRIST_LEFT, OBS_IMAGE_WRIST_RIGHT)
OBS_STATE = "observation.state"  # 14 joint positions (robot); zeros for humans
OBS_EE_POS = "observation.ee_pos"  # hand/gripper xyz L, R in the camera frame at t
OBS_WAYPOINTS = "observation.waypoints"  # K_h past waypoints (x, y, heading) in the ego frame at t, newest first
OBS_CAMERA_POSE = "observation.camera_pose"  # T_world_camera at t: xyz + quaternion xyzw
OBS_BASE_POSE = "observation.base_pose"  # base pose at t in the world: x, y, heading
OBS_EMBODIMENT = "observation.embodiment"  # Embodiment value
OBS_VALID = "observation.valid"  # per-modality validity of the observation at t (1 valid, 0 filler)
ACTION = "action"

EE_NAMES = tuple(f"{side}_{axis}" for side in SIDES for axis in "xyz")
CAMERA_POSE_NAMES = ("x", "y", "z", "qx", "qy", "qz", "qw")
BASE_POSE_NAMES = ("x", "y", "theta")
OBS_VALID_NAMES = ("state", "wrist_images", "ee_left", "ee_right", "waypoints")

# ``action`` layout: per-frame world-frame targets followed by their validity flags.
ACTION_GROUPS: dict[str, tuple[str, ...]] = {
    "joints": tuple(f"joint.{j}" for j in JOINT_NAMES),  # joint targets (robot)
    "ee_world": tuple(f"ee_world.{n}" for n in EE_NAMES),  # palm / gripper xyz in the world
    "base_pose": tuple(f"base.{n}" for n in BASE_POSE_NAMES),  # base pose in the world
    "base_command": ("base.v", "base.omega"),  # base velocity over this frame (m/s, rad/s): commanded or measured
    "phase": ("phase",),  # 0 manipulation, 1 navigation
    "valid": ("valid.joints", "valid.ee_left", "valid.ee_right", "valid.base", "valid.phase"),
}
ACTION_NAMES: tuple[str, ...] = tuple(name for names in ACTION_GROUPS.values() for name in names)


def _slices(groups: dict[str, tuple[str, ...]]) -> dict[str, slice]:
    out, start = {}, 0
    for group, names in groups.items():
        out[group] = slice(start, start + len(names))
        start += len(names)
    return out


ACTION_SLICES: dict[str, slice] = _slices(ACTION_GROUPS)
# Action dims that are flags, not quantities: never normalized, never regressed.
ACTION_FLAG_DIMS = tuple(range(ACTION_SLICES["phase"].start, len(ACTION_NAMES)))


def waypoint_names(history: int = WAYPOINT_HISTORY) -> tuple[str, ...]:
    """Names of the flattened waypoint history, newest waypoint first."""
    return tuple(f"wp{i}.{n}" for i in range(history) for n in BASE_POSE_NAMES)


def emma_features(
    image_shape: tuple[int, int, int] = IMAGE_SHAPE, waypoint_history: int = WAYPOINT_HISTORY, use_videos: bool = True
) -> dict[str, dict]:
    """The LeRobot ``features`` of every EMMA dataset (for ``LeRobotDataset.create``)."""
    if len(image_shape) != 3 or image_shape[2] != 3 or min(image_shape) <= 0:
        raise ValueError(f"image_shape must be (height, width, 3), got {image_shape}")
    if waypoint_history < 1:
        raise ValueError(f"waypoint_history must be >= 1, got {waypoint_history}")
    image = {
        "dtype": "video" if use_videos else "image",
        "shape": tuple(image_shape),
        "names": ["height", "width", "channels"],
    }

    def vector(names: tuple[str, ...]) -> dict:
        return {"dtype": "float32", "shape": (len(names),), "names": list(names)}

    return {
        **{key: dict(image) for key in IMAGE_KEYS},
        OBS_STATE: vector(JOINT_NAMES),
        OBS_EE_POS: vector(EE_NAMES),
        OBS_WAYPOINTS: vector(waypoint_names(waypoint_history)),
        OBS_CAMERA_POSE: vector(CAMERA_POSE_NAMES),
        OBS_BASE_POSE: vector(BASE_POSE_NAMES),
        OBS_EMBODIMENT: vector(("embodiment",)),
        OBS_VALID: vector(OBS_VALID_NAMES),
        ACTION: vector(ACTION_NAMES),
    }


def blank_frame(features: dict[str, dict]) -> dict[str, np.ndarray]:
    """A frame of zeros for every non-default feature: the filler that absent modalities keep."""
    frame = {}
    for key, spec in features.items():
        if key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
            continue
        dtype = np.uint8 if spec["dtype"] in ("video", "image") else np.dtype(spec["dtype"])
        frame[key] = np.zeros(spec["shape"], dtype=dtype)
    return frame


@dataclass(frozen=True)
class ActionChunkAtT:
    """A chunk of world-frame ``action`` rows expressed in the frames at observation time t."""

    joints: np.ndarray  # (K, 14)
    ee_camera: np.ndarray  # (K, 6) hand / gripper xyz L, R in the camera frame at t
    base_relative: np.ndarray  # (K, 3) future base poses in the base frame at t, heading wrapped
    base_command: np.ndarray  # (K, 2)
    phase: np.ndarray  # (K,)
    valid: np.ndarray  # (K, 5) flags in ACTION_GROUPS["valid"] order


def express_action_chunk(action: np.ndarray, camera_pose: np.ndarray, base_pose: np.ndarray) -> ActionChunkAtT:
    """Express a (K, len(ACTION_NAMES)) chunk of world-frame targets in the camera and base frames at t.

    ``camera_pose`` is ``observation.camera_pose`` at t (xyz + quaternion xyzw), ``base_pose`` is
    ``observation.base_pose`` at t. This is the reference that the policy's processor implements.
    """
    action = np.asarray(action, dtype=np.float64)
    if action.ndim != 2 or action.shape[1] != len(ACTION_NAMES):
        raise ValueError(f"action chunk must have shape (K, {len(ACTION_NAMES)}), got {action.shape}")
    T_camera_world = invert_pose(pose_matrix(np.asarray(camera_pose)[:3], np.asarray(camera_pose)[3:]))
    ee_world = action[:, ACTION_SLICES["ee_world"]].reshape(-1, 2, 3)
    return ActionChunkAtT(
        joints=action[:, ACTION_SLICES["joints"]],
        ee_camera=transform_points(T_camera_world, ee_world).reshape(-1, 6),
        base_relative=se2_relative(np.asarray(base_pose, dtype=np.float64), action[:, ACTION_SLICES["base_pose"]]),
        base_command=action[:, ACTION_SLICES["base_command"]],
        phase=action[:, ACTION_SLICES["phase"]][:, 0],
        valid=action[:, ACTION_SLICES["valid"]],
    )
