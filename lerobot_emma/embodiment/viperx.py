"""Interbotix ViperX 300s (``vx300s``, 6-DoF + gripper) parameter table and forward kinematics.

This is the single source of truth for the arm's kinematics, joint table and gripper mapping. The
dataset converters (gripper positions by FK), the MuJoCo model generator (MJCF built from these
parameters) and the hardware robot (Dynamixel bus configuration) all read it, so that the three can
never disagree.

Frames
    Space frame = ``vx300s/base_link`` (arm base, z up, x forward); end-effector =
    ``vx300s/ee_gripper_link`` (between the finger tips, x along the approach direction).
    All lengths in metres, angles in radians, joint order ``JOINT_NAMES``.

Sources (numbers copied verbatim, not re-derived)
    * Home pose ``M`` and space-frame screw axes ``Slist``: Interbotix ``interbotix_ros_toolboxes``,
      ``interbotix_xs_toolbox/interbotix_xs_modules/interbotix_xs_modules/xs_robot/mr_descriptions.py``
      (class ``vx300s``; identical in the ROS1 copy ``.../src/interbotix_xs_modules/mr_descriptions.py``
      and in TrossenRobotics ``interbotix_xsarms_docs`` ``docs/specifications/vx300s.rst``).
      Copyright 2022 Trossen Robotics, BSD-3-Clause.
    * Joint limits and link offsets: Interbotix ``interbotix_ros_manipulators``,
      ``interbotix_ros_xsarms/interbotix_xsarm_descriptions/urdf/vx300s.urdf.xacro``
      (BSD-2-Clause, Copyright 2020-2022 Interbotix). The chain of joint origins there sums to ``M``
      (0.05955 + 0.2 + 0.1 + 0.069744 + 0.042825 + 0.025875 + 0.0385 = 0.536494;
      0.079 + 0.04805 + 0.3 = 0.42705), which cross-checks the two sources.
    * Dynamixel IDs, drive modes, shadow servos, position limits in ticks and sleep pose:
      ``interbotix_ros_manipulators``, ``interbotix_ros_xsarms/interbotix_xsarm_control/config/vx300s.yaml``
      (BSD-2-Clause). Servo models: TrossenRobotics ``interbotix_xsarms_docs``
      ``docs/_data/servos_vx300s.csv`` (XM540-W270 for IDs 1-7, XM430-W350 for IDs 8-9).
      Note: the docs' "Default Joint Limits" table lists wrist_angle as ID 6 and forearm_roll as ID 7;
      the motor config yaml (which the driver actually loads) and the servo CSV give forearm_roll = 6,
      wrist_angle = 7, which is what is used here.
    * Gripper open/closed constants: ALOHA / Mobile ALOHA ``constants.py``
      (MarkFzp/act-plus-plus ``constants.py``, MarkFzp/mobile-aloha ``aloha_scripts/constants.py``;
      MIT License, Copyright 2023 Tony Z. Zhao): ``PUPPET_GRIPPER_JOINT_OPEN = 1.4910``,
      ``PUPPET_GRIPPER_JOINT_CLOSE = -0.6213`` (gripper servo angle, rad) and
      ``PUPPET_GRIPPER_POSITION_OPEN = 0.05800``, ``PUPPET_GRIPPER_POSITION_CLOSE = 0.01844``
      (left finger prismatic position, m; right finger = -left). ALOHA maps between them linearly
      through the normalized opening, and so do we.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "ARM_JOINT_NAMES",
    "ARM_JOINT_LOWER",
    "ARM_JOINT_UPPER",
    "ARM_JOINTS",
    "CALIBRATION_POSES",
    "EE_ARM_OFFSET",
    "EE_GRIPPER_OFFSET",
    "FINGERS_OFFSET",
    "GRIPPER_FINGER_POSITION_CLOSE",
    "GRIPPER_FINGER_POSITION_OPEN",
    "GRIPPER_JOINT",
    "GRIPPER_JOINT_CLOSE",
    "GRIPPER_JOINT_OPEN",
    "HOME_POSE",
    "JOINTS",
    "JOINT_NAMES",
    "JOINT_ORIGIN_OFFSETS",
    "SCREW_AXES",
    "SLEEP_POSE",
    "JointFrame",
    "JointSpec",
    "check_limits",
    "clip_to_limits",
    "ee_position",
    "forward_kinematics",
    "gripper_finger_position_from_opening",
    "gripper_joint_from_opening",
    "gripper_opening_from_finger_position",
    "gripper_opening_from_joint",
    "joint_frames_at_home",
]


def _frozen(a: ArrayLike) -> np.ndarray:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------------------------------
# Product-of-exponentials description (Interbotix mr_descriptions.py, class vx300s).
# --------------------------------------------------------------------------------------------------

#: Space-frame screw axes, one row per arm joint: (wx, wy, wz, vx, vy, vz). Interbotix stores the
#: transpose (axes as columns, ``Slist``); the rows here are the rows of their literal.
SCREW_AXES: np.ndarray = _frozen(
    [
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, -0.12705, 0.0, 0.0],
        [0.0, 1.0, 0.0, -0.42705, 0.0, 0.05955],
        [1.0, 0.0, 0.0, 0.0, 0.42705, 0.0],
        [0.0, 1.0, 0.0, -0.42705, 0.0, 0.35955],
        [1.0, 0.0, 0.0, 0.0, 0.42705, 0.0],
    ]
)

#: Home configuration (all arm joints at 0) of ``ee_gripper_link`` in ``base_link`` (``M``).
HOME_POSE: np.ndarray = _frozen(
    [
        [1.0, 0.0, 0.0, 0.536494],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.42705],
        [0.0, 0.0, 0.0, 1.0],
    ]
)

# --------------------------------------------------------------------------------------------------
# Joint table (URDF limits, motor config yaml IDs / drive modes, Trossen servo CSV models).
# --------------------------------------------------------------------------------------------------

ARM_JOINT_NAMES: tuple[str, ...] = (
    "waist",
    "shoulder",
    "elbow",
    "forearm_roll",
    "wrist_angle",
    "wrist_rotate",
)
JOINT_NAMES: tuple[str, ...] = (*ARM_JOINT_NAMES, "gripper")

#: Joint origins relative to the parent joint (URDF ``<origin xyz>``; every ``rpy`` is 0, so all
#: joint frames are parallel to ``base_link`` at home). Entry i is the offset of joint i from joint
#: i-1 (from ``base_link`` for the waist).
JOINT_ORIGIN_OFFSETS: np.ndarray = _frozen(
    [
        [0.0, 0.0, 0.079],  # waist        base_link -> shoulder_link
        [0.0, 0.0, 0.04805],  # shoulder     shoulder_link -> upper_arm_link
        [0.05955, 0.0, 0.3],  # elbow        upper_arm_link -> upper_forearm_link
        [0.2, 0.0, 0.0],  # forearm_roll upper_forearm_link -> lower_forearm_link
        [0.1, 0.0, 0.0],  # wrist_angle  lower_forearm_link -> wrist_link
        [0.069744, 0.0, 0.0],  # wrist_rotate wrist_link -> gripper_link
    ]
)
#: gripper_link -> ee_arm_link (fixed joint ``ee_arm``); the gripper servo horn sits 0.005675 further.
EE_ARM_OFFSET: np.ndarray = _frozen([0.042825, 0.0, 0.0])
#: ee_arm_link -> fingers_link (``gripper_bar`` 0 + ``ee_bar`` 0.025875); finger slides along +-y here.
FINGERS_OFFSET: np.ndarray = _frozen([0.025875, 0.0, 0.0])
#: fingers_link -> ee_gripper_link (fixed joint ``ee_gripper``).
EE_GRIPPER_OFFSET: np.ndarray = _frozen([0.0385, 0.0, 0.0])

#: Sleep pose from the motor config yaml ``sleep_positions`` (arm joints only; gripper entry is 0).
SLEEP_POSE: np.ndarray = _frozen([0.0, -1.85, 1.55, 0.0, 0.8, 0.0])
#: Poses an arm's zero can be calibrated in: "factory" (Interbotix factory zero, homing offsets 0) or
#: "sleep" (offsets measured with the arm held in ``SLEEP_POSE``).
CALIBRATION_POSES: tuple[str, ...] = ("factory", "sleep")

_PI_OFFSET = 0.00001  # URDF ``pi_offset``: continuous-ish joints stop just short of +-pi.


@dataclass(frozen=True)
class JointSpec:
    """One joint of the vx300s: position limits and the Dynamixel servo(s) that drive it.

    ``servo_ids[0]`` is the primary servo; further IDs are shadows that follow the primary on the bus
    (their ``Secondary_ID`` register is set to the primary's ID). ``drive_modes`` holds the yaml's
    ``Drive_Mode`` per servo (bit 0 = 1: reverse direction); ``shadow_reversed`` is True when the
    shadow turns opposite to its primary (mirrored mounting). ``position_limit_ticks`` is the
    firmware (Min_Position_Limit, Max_Position_Limit) in 0..4095 ticks, identical for the shadows.
    """

    name: str
    lower: float
    upper: float
    servo_model: str
    servo_ids: tuple[int, ...]
    shadow_reversed: bool = False
    drive_modes: tuple[int, ...] = (0,)
    position_limit_ticks: tuple[int, int] = (0, 4095)

    def __post_init__(self) -> None:
        if not self.lower < self.upper:
            raise ValueError(f"joint {self.name!r}: lower {self.lower} must be < upper {self.upper}")
        if len(self.drive_modes) != len(self.servo_ids):
            raise ValueError(f"joint {self.name!r}: need one drive mode per servo id")
        if self.shadow_reversed and len(self.servo_ids) < 2:
            raise ValueError(f"joint {self.name!r}: shadow_reversed requires a shadow servo")


ARM_JOINTS: tuple[JointSpec, ...] = (
    JointSpec("waist", -np.pi + _PI_OFFSET, np.pi - _PI_OFFSET, "XM540-W270", (1,)),
    JointSpec(
        "shoulder",
        float(np.radians(-106.0)),
        float(np.radians(72.0)),
        "XM540-W270",
        (2, 3),
        shadow_reversed=True,
        drive_modes=(1, 0),
        position_limit_ticks=(841, 2867),
    ),
    JointSpec(
        "elbow",
        float(np.radians(-101.0)),
        float(np.radians(92.0)),
        "XM540-W270",
        (4, 5),
        shadow_reversed=True,
        drive_modes=(1, 0),
        position_limit_ticks=(898, 3094),
    ),
    JointSpec("forearm_roll", -np.pi + _PI_OFFSET, np.pi - _PI_OFFSET, "XM540-W270", (6,)),
    JointSpec(
        "wrist_angle",
        float(np.radians(-107.0)),
        float(np.radians(128.0)),
        "XM540-W270",
        (7,),
        drive_modes=(1,),
        position_limit_ticks=(830, 3504),
    ),
    JointSpec("wrist_rotate", -np.pi + _PI_OFFSET, np.pi - _PI_OFFSET, "XM430-W350", (8,)),
)

# --------------------------------------------------------------------------------------------------
# Gripper (ALOHA puppet gripper constants, MIT).
# --------------------------------------------------------------------------------------------------

#: Gripper servo angle (rad) when fully open / closed (ALOHA ``PUPPET_GRIPPER_JOINT_OPEN/CLOSE``).
GRIPPER_JOINT_OPEN: float = 1.4910
GRIPPER_JOINT_CLOSE: float = -0.6213
#: Left-finger prismatic position (m) when open / closed (ALOHA ``PUPPET_GRIPPER_POSITION_OPEN/CLOSE``).
#: The right finger sits at minus this value.
GRIPPER_FINGER_POSITION_OPEN: float = 0.05800
GRIPPER_FINGER_POSITION_CLOSE: float = 0.01844

#: The gripper joint; its URDF joint is ``continuous``, so the limits are ALOHA's closed/open angles.
GRIPPER_JOINT: JointSpec = JointSpec("gripper", GRIPPER_JOINT_CLOSE, GRIPPER_JOINT_OPEN, "XM430-W350", (9,))
JOINTS: tuple[JointSpec, ...] = (*ARM_JOINTS, GRIPPER_JOINT)

ARM_JOINT_LOWER: np.ndarray = _frozen([j.lower for j in ARM_JOINTS])
ARM_JOINT_UPPER: np.ndarray = _frozen([j.upper for j in ARM_JOINTS])
_ALL_LOWER = _frozen([j.lower for j in JOINTS])
_ALL_UPPER = _frozen([j.upper for j in JOINTS])


def _as_finite(x: ArrayLike, what: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} contains NaN or inf")
    return arr


def gripper_opening_from_joint(rad: ArrayLike) -> np.ndarray:
    """Normalized gripper opening in [0, 1] (0 closed, 1 open) from the gripper servo angle (rad).

    Linear between ``GRIPPER_JOINT_CLOSE`` and ``GRIPPER_JOINT_OPEN``; the result is clipped to
    [0, 1], so angles beyond the calibrated range saturate. Vectorized; any shape, same shape out.
    """
    q = _as_finite(rad, "gripper joint angle")
    x = (q - GRIPPER_JOINT_CLOSE) / (GRIPPER_JOINT_OPEN - GRIPPER_JOINT_CLOSE)
    return np.clip(x, 0.0, 1.0)


def gripper_joint_from_opening(x: ArrayLike) -> np.ndarray:
    """Gripper servo angle (rad) for a normalized opening ``x`` (clipped to [0, 1] first)."""
    s = np.clip(_as_finite(x, "gripper opening"), 0.0, 1.0)
    return GRIPPER_JOINT_CLOSE + s * (GRIPPER_JOINT_OPEN - GRIPPER_JOINT_CLOSE)


def gripper_finger_position_from_opening(x: ArrayLike) -> np.ndarray:
    """Left-finger linear position (m) for a normalized opening ``x`` (clipped to [0, 1] first)."""
    s = np.clip(_as_finite(x, "gripper opening"), 0.0, 1.0)
    return GRIPPER_FINGER_POSITION_CLOSE + s * (GRIPPER_FINGER_POSITION_OPEN - GRIPPER_FINGER_POSITION_CLOSE)


def gripper_opening_from_finger_position(m: ArrayLike) -> np.ndarray:
    """Normalized opening in [0, 1] from the left-finger linear position (m); result clipped."""
    p = _as_finite(m, "finger position")
    x = (p - GRIPPER_FINGER_POSITION_CLOSE) / (GRIPPER_FINGER_POSITION_OPEN - GRIPPER_FINGER_POSITION_CLOSE)
    return np.clip(x, 0.0, 1.0)


# --------------------------------------------------------------------------------------------------
# Forward kinematics (space-frame product of exponentials).
# --------------------------------------------------------------------------------------------------


def _as_arm_q(q: ArrayLike) -> np.ndarray:
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != len(ARM_JOINT_NAMES):
        raise ValueError(
            f"arm joint positions must have shape (6,) or (..., 6) in order {ARM_JOINT_NAMES}; got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("arm joint positions contain NaN or inf")
    return arr


def _skew(w: np.ndarray) -> np.ndarray:
    wx, wy, wz = w
    return np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])


def _exp_revolute_twist(screw: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """exp([S] theta) for a unit-rotation screw S = (w, v), |w| = 1, over a batch of angles.

    Rodrigues: R = I + sin(t) W + (1 - cos(t)) W^2,
    p = (I t + (1 - cos(t)) W + (t - sin(t)) W^2) v, with W = [w]. Returns shape theta.shape + (4, 4).
    """
    w_hat = _skew(screw[:3])
    w_hat2 = w_hat @ w_hat
    v = screw[3:]
    s = np.sin(theta)[..., None, None]
    c = np.cos(theta)[..., None, None]
    t = theta[..., None, None]
    eye = np.eye(3)
    rot = eye + s * w_hat + (1.0 - c) * w_hat2
    g = eye * t + (1.0 - c) * w_hat + (t - s) * w_hat2
    out = np.zeros(theta.shape + (4, 4))
    out[..., :3, :3] = rot
    out[..., :3, 3] = g @ v
    out[..., 3, 3] = 1.0
    return out


def forward_kinematics(q: ArrayLike) -> np.ndarray:
    """Pose of ``ee_gripper_link`` in ``base_link``: T = e^[S1]q1 ... e^[S6]q6 M.

    ``q``: arm joint angles (rad), shape (6,) or batched (..., 6), order ``ARM_JOINT_NAMES``.
    Returns (4, 4) or (..., 4, 4) homogeneous transforms. Raises ValueError on bad shape / NaN.
    """
    qa = _as_arm_q(q)
    t = np.broadcast_to(np.eye(4), qa.shape[:-1] + (4, 4)).copy()
    for i, screw in enumerate(SCREW_AXES):
        t = t @ _exp_revolute_twist(screw, qa[..., i])
    return t @ HOME_POSE


def ee_position(q: ArrayLike) -> np.ndarray:
    """Position (m) of ``ee_gripper_link`` in ``base_link``; shape (3,) or (..., 3)."""
    return forward_kinematics(q)[..., :3, 3]


@dataclass(frozen=True)
class JointFrame:
    """A joint axis at the home configuration: unit ``axis`` (w) and a ``point`` q on it (base_link).

    The point is the URDF joint origin, so ``point`` differences are the link offsets the MJCF body
    chain needs; it satisfies v = -w x q for the joint's published screw axis.
    """

    name: str
    axis: np.ndarray
    point: np.ndarray


def joint_frames_at_home() -> tuple[JointFrame, ...]:
    """Axis and origin of each of the 6 arm joints at home, in ``base_link``.

    Points are the cumulative URDF joint origins; each is checked to lie on the published screw
    axis (v = -w x q), so a model built from these frames reproduces ``SCREW_AXES`` exactly.
    """
    points = np.cumsum(JOINT_ORIGIN_OFFSETS, axis=0)
    frames = []
    for name, screw, point in zip(ARM_JOINT_NAMES, SCREW_AXES, points, strict=True):
        w = screw[:3].copy()
        v_from_point = -np.cross(w, point)
        if not np.allclose(v_from_point, screw[3:], atol=1e-9):
            raise AssertionError(f"URDF origin of {name} is not on its screw axis")  # pragma: no cover
        w.setflags(write=False)
        p = point.copy()
        p.setflags(write=False)
        frames.append(JointFrame(name=name, axis=w, point=p))
    return tuple(frames)


# --------------------------------------------------------------------------------------------------
# Limits.
# --------------------------------------------------------------------------------------------------


def _limits_for(q: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] not in (len(ARM_JOINTS), len(JOINTS)):
        raise ValueError(f"joint positions must have shape (..., 6) (arm) or (..., 7) (arm + gripper); got {arr.shape}")
    if np.any(np.isnan(arr)):
        raise ValueError("joint positions contain NaN")
    if arr.shape[-1] == len(ARM_JOINTS):
        return arr, ARM_JOINT_LOWER, ARM_JOINT_UPPER
    return arr, _ALL_LOWER, _ALL_UPPER


def check_limits(q: ArrayLike, tol: float = 0.0) -> np.ndarray:
    """Whether each configuration lies within the joint limits (inclusive, widened by ``tol`` rad).

    ``q``: shape (..., 6) arm or (..., 7) arm + gripper angle. Returns a bool array of shape (...)
    (a 0-d array for a single configuration).
    """
    arr, lo, hi = _limits_for(q)
    return np.all((arr >= lo - tol) & (arr <= hi + tol), axis=-1)


def clip_to_limits(q: ArrayLike) -> np.ndarray:
    """Clip joint positions of shape (..., 6) or (..., 7) into the joint limits."""
    arr, lo, hi = _limits_for(q)
    return np.clip(arr, lo, hi)
