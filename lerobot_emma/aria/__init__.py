"""The Project Aria / MPS formats, read and written (pandas/numpy; projectaria-tools only for VRS).

``layout`` locates a recording's files, ``columns`` holds the MPS CSV column layouts, ``mps`` reads
trajectories and hand poses, ``calibration`` reads camera calibrations, ``camera_models`` projects with them
(pinhole, Fisheye624), ``rectify`` resamples Aria frames into the schema's upright pinhole camera (cv2),
``align`` puts the streams on one clock, and ``writers`` writes every file of a recording (the simulated
person and the fake recordings of tests and benchmarks use them). All readers validate strictly and name the
file in every error. This package imports only the readers; import the other modules directly.
"""

from .calibration import (
    FISHEYE624_PARAM_NAMES,
    CameraCalibration,
    read_calibration_json,
    read_online_calibration,
    rgb_calibration,
)
from .layout import AriaRecording
from .mps import (
    HandPoses,
    MPSFormatError,
    Trajectory,
    read_closed_loop_trajectory,
    read_frame_timestamps,
    read_open_loop_trajectory,
    read_wrist_and_palm_poses,
)

__all__ = [
    "FISHEYE624_PARAM_NAMES",
    "AriaRecording",
    "CameraCalibration",
    "HandPoses",
    "MPSFormatError",
    "Trajectory",
    "read_calibration_json",
    "read_closed_loop_trajectory",
    "read_frame_timestamps",
    "read_online_calibration",
    "read_open_loop_trajectory",
    "read_wrist_and_palm_poses",
    "rgb_calibration",
]
