"""The ego camera of an Aria recording sampled at a fixed rate: poses, and ground-projected head waypoints.

What retargeting a recording's walk needs (``lerobot-emma-retarget``, the demo's figures) without converting it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_emma.aria import read_closed_loop_trajectory, rgb_calibration
from lerobot_emma.aria.align import device_poses_at
from lerobot_emma.aria.calibration import upright_T_device_camera
from lerobot_emma.aria.mps import Trajectory
from lerobot_emma.geometry import ground_project, up_from_gravity


def ego_camera_poses(trajectory: Trajectory, calibration: Path, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame times (us) at ``fps`` over a trajectory and the upright ego camera poses T_world_camera there."""
    T_device_camera = upright_T_device_camera(rgb_calibration(calibration))
    t0, t1 = trajectory.timestamps_us[0], trajectory.timestamps_us[-1]
    times_us = np.arange(t0, t1 + 1, 1e6 / fps).astype(np.int64)
    return times_us, device_poses_at(trajectory, times_us) @ T_device_camera


def ego_waypoints(trajectory_csv: Path, calibration: Path, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame times (us) at ``fps`` and the ground-projected ego camera poses (K, 3) at those times.

    "Up" is the trajectory's median gravity direction, so a world frame that is not z-up projects correctly.
    """
    trajectory = read_closed_loop_trajectory(trajectory_csv)
    times_us, T_world_camera = ego_camera_poses(trajectory, calibration, fps)
    up = up_from_gravity(np.median(trajectory.gravity, axis=0))
    return times_us, ground_project(T_world_camera, up=up)
