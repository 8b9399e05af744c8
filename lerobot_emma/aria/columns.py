"""Column layouts of the MPS CSV files, as MPS writes them (the public sample's headers, in order).

One definition for the readers (:mod:`lerobot_emma.aria.mps`, which look columns up by name) and the writers
(:mod:`lerobot_emma.aria.writers`, which write them in this order).
"""

from __future__ import annotations

TIMESTAMP = "tracking_timestamp_us"
UTC_TIMESTAMP = "utc_timestamp_ns"
QUALITY = "quality_score"
SIDES = ("left", "right")


def position_columns(frame: str) -> tuple[str, ...]:
    """``t{x,y,z}_<frame>_device``: the device position in ``frame`` ("world", "odometry" or "ecef")."""
    return tuple(f"t{a}_{frame}_device" for a in "xyz")


def quaternion_columns(frame: str) -> tuple[str, ...]:
    """``q{x,y,z,w}_<frame>_device``: the device orientation in ``frame`` (xyzw)."""
    return tuple(f"q{a}_{frame}_device" for a in "xyzw")


def gravity_columns(frame: str) -> tuple[str, ...]:
    """``gravity_{x,y,z}_<frame>``: gravity in ``frame`` (m/s^2)."""
    return tuple(f"gravity_{a}_{frame}" for a in "xyz")


# Linear velocity: closed loop expresses it in the device frame, open loop in the odometry frame.
LINEAR_VELOCITY = {
    "world": tuple(f"device_linear_velocity_{a}_device" for a in "xyz"),
    "odometry": tuple(f"device_linear_velocity_{a}_odometry" for a in "xyz"),
}
ANGULAR_VELOCITY = tuple(f"angular_velocity_{a}_device" for a in "xyz")
UID = {"world": "graph_uid", "odometry": "session_uid"}
ECEF = ("geo_available", *position_columns("ecef"), *quaternion_columns("ecef"))

CLOSED_LOOP_COLUMNS: tuple[str, ...] = (
    UID["world"], TIMESTAMP, UTC_TIMESTAMP, *position_columns("world"), *quaternion_columns("world"),
    *LINEAR_VELOCITY["world"], *ANGULAR_VELOCITY, *gravity_columns("world"), QUALITY, *ECEF,
)  # fmt: skip
OPEN_LOOP_COLUMNS: tuple[str, ...] = (
    TIMESTAMP, UTC_TIMESTAMP, UID["odometry"], *position_columns("odometry"), *quaternion_columns("odometry"),
    *LINEAR_VELOCITY["odometry"], *ANGULAR_VELOCITY, *gravity_columns("odometry"), QUALITY,
)  # fmt: skip


def confidence_column(side: str) -> str:
    """``<side>_tracking_confidence``: > 0 when the hand is tracked (MPS writes -1 otherwise)."""
    return f"{side}_tracking_confidence"


def hand_point_columns(side: str, part: str) -> tuple[str, ...]:
    """``t{x,y,z}_<side>_<part>_device``: a wrist or palm position in the device frame."""
    return tuple(f"t{a}_{side}_{part}_device" for a in "xyz")


def hand_normal_columns(side: str, part: str) -> tuple[str, ...]:
    """``n{x,y,z}_<side>_<part>_device``: a palm or wrist normal in the device frame (v2 files only)."""
    return tuple(f"n{a}_{side}_{part}_device" for a in "xyz")


WRIST_AND_PALM_V1_COLUMNS: tuple[str, ...] = (
    TIMESTAMP,
    *(
        c
        for s in SIDES
        for c in (confidence_column(s), *hand_point_columns(s, "wrist"), *hand_point_columns(s, "palm"))
    ),
)
HAND_NORMAL_COLUMNS: tuple[str, ...] = tuple(
    c for s in SIDES for part in ("palm", "wrist") for c in hand_normal_columns(s, part)
)
WRIST_AND_PALM_V2_COLUMNS: tuple[str, ...] = (*WRIST_AND_PALM_V1_COLUMNS, *HAND_NORMAL_COLUMNS)

FRAME_TIMESTAMPS_COLUMNS: tuple[str, ...] = ("frame_index", TIMESTAMP)  # our rgb_timestamps.csv
