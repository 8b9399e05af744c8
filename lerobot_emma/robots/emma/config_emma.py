"""``--robot.type=emma``: configuration of the EMMA hardware robot (2x ViperX 300s, AgileX TRACER, Aria + 2x D405)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.cameras import CameraConfig
from lerobot.cameras.realsense import RealSenseCameraConfig
from lerobot.robots import RobotConfig

from lerobot_emma import schema
from lerobot_emma.embodiment import viperx
from lerobot_emma.embodiment.rig import CAMERA_NAMES, RigGeometry
from lerobot_emma.robots.emma.config_aria_camera import AriaCameraConfig
from lerobot_emma.robots.tracer import TracerConfig

#: Sleep pose of the ViperX yaml plus a closed gripper: where ``disconnect()`` parks each arm.
DEFAULT_REST_POSE: tuple[float, ...] = (*(float(q) for q in viperx.SLEEP_POSE), 0.0)


def default_cameras() -> dict[str, CameraConfig]:
    """Aria glasses as the ego camera, D405s on the wrists (replace the serials with yours)."""
    return {
        "ego": AriaCameraConfig(fps=30, width=schema.IMAGE_SHAPE[1], height=schema.IMAGE_SHAPE[0]),
        "wrist_left": RealSenseCameraConfig(serial_number_or_name="D405_LEFT_SERIAL", fps=30, width=640, height=480),
        "wrist_right": RealSenseCameraConfig(serial_number_or_name="D405_RIGHT_SERIAL", fps=30, width=640, height=480),
    }


@RobotConfig.register_subclass("emma")
@dataclass
class EmmaRobotConfig(RobotConfig):
    """Ports, safety limits, rest pose, cameras and rig extrinsics of the EMMA robot.

    Units: radians and gripper opening [0, 1] for the arms, m/s and rad/s for the base, seconds.
    """

    # Dynamixel U2D2 serial ports of the two arms (1 Mbit/s, Protocol 2.0).
    left_arm_port: str = "/dev/ttyDXL_puppet_left"
    right_arm_port: str = "/dev/ttyDXL_puppet_right"
    # TRACER base on classical CAN (SocketCAN ``can0`` at 500 kbit/s by default); caps may only be lowered.
    base: TracerConfig = field(default_factory=TracerConfig)
    # Largest change of an arm target per send_action (rad, opening), relative to the present position, as
    # LeRobot's ``max_relative_target``; a dict maps schema joint names (``left_waist`` ...) to caps.
    max_relative_target: float | dict[str, float] | None = 0.1
    # A shadow servo differing from its primary by more than this (rad) raises ShadowMismatchError.
    shadow_tolerance: float = 0.05
    # "factory": Interbotix factory zero (homing offsets 0); "sleep": measured with the arms held in the sleep pose.
    calibration_pose: str = "factory"
    gripper_current_limit: int | None = 300
    # disconnect(): stop the base, park both arms at the rest pose, then disable torque.
    rest_pose_left: tuple[float, ...] = DEFAULT_REST_POSE
    rest_pose_right: tuple[float, ...] = DEFAULT_REST_POSE
    rest_max_step: float = 0.03  # rad per rest_period while parking
    rest_period: float = 0.02
    rest_tolerance: float = 0.05
    rest_timeout: float = 15.0
    disable_torque_on_disconnect: bool = True
    # cameras: exactly ego, wrist_left, wrist_right; frames are resized to image_size x image_size (as emma_sim)
    cameras: dict[str, CameraConfig] = field(default_factory=default_cameras)
    image_size: int = schema.IMAGE_SHAPE[0]
    # hand-eye extrinsics: arm bases and the ego camera in the base frame (used by FK for observation.ee_pos)
    rig: RigGeometry = field(default_factory=RigGeometry)

    def __post_init__(self) -> None:
        super().__post_init__()
        if set(self.cameras) != set(CAMERA_NAMES):
            raise ValueError(
                f"emma robot config: cameras must be exactly {list(CAMERA_NAMES)} (the schema's image keys), "
                f"got {sorted(self.cameras)}"
            )
        ego = self.cameras["ego"]
        if isinstance(ego, AriaCameraConfig) and abs(ego.fov_deg - self.rig.ego_fovy_deg) > 1e-6:
            raise ValueError(
                f"emma robot config: the ego camera's fov_deg ({ego.fov_deg}) must equal rig.ego_fovy_deg "
                f"({self.rig.ego_fovy_deg}): one ego camera model for human, sim and robot frames"
            )
        if self.calibration_pose not in viperx.CALIBRATION_POSES:
            raise ValueError(f"emma robot config: calibration_pose must be one of {viperx.CALIBRATION_POSES}")
        for side in ("left", "right"):
            rest = getattr(self, f"rest_pose_{side}")
            if len(rest) != len(viperx.JOINT_NAMES):
                raise ValueError(f"emma robot config: rest_pose_{side} needs {len(viperx.JOINT_NAMES)} values")
            if not bool(viperx.check_limits([*rest[:-1], viperx.gripper_joint_from_opening(rest[-1])])):
                raise ValueError(f"emma robot config: rest_pose_{side} {rest} is outside the ViperX joint limits")
        if self.image_size < 16:
            raise ValueError(f"emma robot config: image_size must be >= 16, got {self.image_size}")
        for name in ("shadow_tolerance", "rest_max_step", "rest_period", "rest_timeout"):
            if not getattr(self, name) > 0:
                raise ValueError(f"emma robot config: {name} must be > 0")
        if isinstance(self.max_relative_target, (int, float)) and not self.max_relative_target > 0:
            raise ValueError("emma robot config: max_relative_target must be > 0 (or null to disable)")
