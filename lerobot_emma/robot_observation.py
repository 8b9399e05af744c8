"""The schema's robot observations from joint readings and base odometry: one implementation for all users.

The env, the ``emma_sim`` and ``emma`` robots and the robot dataset converter all compute the schema's robot
observations here (through the rig geometry of :mod:`lerobot_emma.embodiment.rig`), so a policy trained on
converted data finds at deployment exactly the inputs it was trained on.

LeRobot ``Robot`` layout
    ``Robot.observation_features`` must be flat: ``lerobot-record`` stores every scalar feature in
    ``observation.state`` (in declaration order) and every camera as ``observation.images.<name>``.
    :func:`robot_observation_features` declares the scalars as :data:`ROBOT_STATE_NAMES`: the schema's
    robot observation keys flattened in :data:`STATE_LAYOUT` order. :func:`flatten_observation` and
    :func:`split_robot_state` convert between that flat layout and the schema's keys (the robot
    converter and the policy's processor use the latter on recorded or live robot data).
"""

from __future__ import annotations

import numpy as np

from lerobot_emma import schema
from lerobot_emma.embodiment.rig import CAMERA_NAMES, RigGeometry, base_T_camera, grippers_in_base, world_T_base
from lerobot_emma.geometry import ground_project, invert_pose, pose_to_position_quat, transform_points
from lerobot_emma.waypoints import D_THRESH, WaypointHistory


class RobotObservationBuilder:
    """Streams the schema's non-image robot observations from joint readings and base odometry.

    ``reset()`` at the start of each episode (the waypoint history restarts), then call once per frame.
    """

    def __init__(self, rig: RigGeometry | None = None, waypoint_history: int = schema.WAYPOINT_HISTORY):
        self.rig = rig or RigGeometry()
        self._waypoints = WaypointHistory(waypoint_history, D_THRESH)
        self._camera_T_base = invert_pose(base_T_camera(self.rig))

    def reset(self) -> None:
        self._waypoints.reset()

    def __call__(self, joints: np.ndarray, base_pose: np.ndarray) -> dict[str, np.ndarray]:
        """Schema observations (float32) for 14 joint readings and the odometry base pose (x, y, heading)."""
        joints = np.asarray(joints, dtype=np.float64)
        base_pose = np.asarray(base_pose, dtype=np.float64)
        if joints.shape != (len(schema.JOINT_NAMES),) or not np.isfinite(joints).all():
            raise ValueError(f"joints must be {len(schema.JOINT_NAMES)} finite values, got {joints!r}")
        if base_pose.shape != (3,) or not np.isfinite(base_pose).all():
            raise ValueError(f"base pose must be a finite (x, y, heading), got {base_pose!r}")
        world_T_camera = world_T_base(base_pose) @ base_T_camera(self.rig)
        ee = transform_points(self._camera_T_base, grippers_in_base(joints, self.rig)).reshape(6)
        position, quat = pose_to_position_quat(world_T_camera)
        obs = {
            schema.OBS_STATE: joints,
            schema.OBS_EE_POS: ee,
            schema.OBS_WAYPOINTS: self._waypoints.update(ground_project(world_T_camera)).reshape(-1),
            schema.OBS_CAMERA_POSE: np.concatenate([position, quat]),
            schema.OBS_BASE_POSE: base_pose,
            schema.OBS_EMBODIMENT: np.array([float(schema.Embodiment.ROBOT)]),
            schema.OBS_VALID: np.ones(len(schema.OBS_VALID_NAMES)),
        }
        return {key: value.astype(np.float32) for key, value in obs.items()}


# Flat LeRobot ``Robot`` layout of the non-image observations, in ``observation.state`` order. Every name ends
# in ``.pos``: LeRobot 0.6.1's ``lerobot-rollout`` (rollout/context.py) forwards to the policy only the scalar
# robot features named ``*.pos`` / ``*.vel`` and would silently drop the rest.
STATE_LAYOUT: tuple[tuple[str, tuple[str, ...]], ...] = (
    (schema.OBS_STATE, tuple(f"{j}.pos" for j in schema.JOINT_NAMES)),
    (schema.OBS_EE_POS, tuple(f"ee.{n}.pos" for n in schema.EE_NAMES)),
    (schema.OBS_WAYPOINTS, tuple(f"{n}.pos" for n in schema.waypoint_names())),
    (schema.OBS_CAMERA_POSE, tuple(f"camera.{n}.pos" for n in schema.CAMERA_POSE_NAMES)),
    (schema.OBS_BASE_POSE, tuple(f"base.{n}.pos" for n in schema.BASE_POSE_NAMES)),
    (schema.OBS_EMBODIMENT, ("embodiment.pos",)),
    (schema.OBS_VALID, tuple(f"valid.{n}.pos" for n in schema.OBS_VALID_NAMES)),
)
ROBOT_STATE_NAMES: tuple[str, ...] = tuple(name for _, names in STATE_LAYOUT for name in names)


def robot_observation_features(image_shape: tuple[int, int, int] = schema.IMAGE_SHAPE) -> dict[str, type | tuple]:
    """``Robot.observation_features`` shared by ``emma`` and ``emma_sim``: scalars, then the cameras."""
    return {**dict.fromkeys(ROBOT_STATE_NAMES, float), **{name: tuple(image_shape) for name in CAMERA_NAMES}}


def robot_action_features() -> dict[str, type]:
    """``Robot.action_features`` shared by ``emma`` and ``emma_sim``: the schema's 16-D command."""
    return dict.fromkeys(schema.ROBOT_COMMAND_NAMES, float)


def flatten_observation(obs: dict[str, np.ndarray]) -> dict[str, float]:
    """Schema observation keys (from :class:`RobotObservationBuilder`) to the flat ``Robot`` layout."""
    flat = {}
    for key, names in STATE_LAYOUT:
        values = np.asarray(obs[key], dtype=np.float64).reshape(-1)
        if values.shape != (len(names),):
            raise ValueError(f"{key}: expected {len(names)} values, got {values.shape}")
        flat.update(zip(names, values.tolist(), strict=True))
    return flat


def split_robot_state(state: np.ndarray) -> dict[str, np.ndarray]:
    """A recorded ``observation.state`` in :data:`ROBOT_STATE_NAMES` order (..., D) to the schema's keys."""
    state = np.asarray(state)
    if state.shape[-1] != len(ROBOT_STATE_NAMES):
        raise ValueError(
            f"robot observation.state must have {len(ROBOT_STATE_NAMES)} values (ROBOT_STATE_NAMES), got {state.shape}"
        )
    out, start = {}, 0
    for key, names in STATE_LAYOUT:
        out[key] = state[..., start : start + len(names)]
        start += len(names)
    return out


__all__ = [
    "ROBOT_STATE_NAMES",
    "STATE_LAYOUT",
    "RobotObservationBuilder",
    "flatten_observation",
    "robot_action_features",
    "robot_observation_features",
    "split_robot_state",
]
