"""The ego camera of an Aria recording sampled at a fixed rate: poses, ground-projected head waypoints, phases.

What retargeting a recording's walk and labelling its phases need (``lerobot-emma-retarget``, the demo's figures,
``benchmarks/bench_phase.py``) without converting it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_emma.aria import AriaRecording, read_closed_loop_trajectory, read_wrist_and_palm_poses, rgb_calibration
from lerobot_emma.aria.align import device_poses_at, palms_in_world
from lerobot_emma.aria.calibration import upright_T_device_camera
from lerobot_emma.aria.mps import Trajectory
from lerobot_emma.geometry import ground_project, up_from_gravity
from lerobot_emma.phase import PhaseConfig, PhaseDiagnostics, identify_phases_with_diagnostics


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


def recording_phases(
    recording_dir: Path, fps: float, config: PhaseConfig | None = None
) -> tuple[np.ndarray, np.ndarray, PhaseDiagnostics]:
    """Alg. 1 on a recording at ``fps``: frame times (us), ego camera poses T_world_camera and the phase diagnostics.

    Hands come from the MPS hand tracking (every frame untracked without the file), as in the human converter.
    """
    recording = AriaRecording.from_folder(recording_dir, require_rgb=False)
    trajectory = read_closed_loop_trajectory(recording.closed_loop_trajectory)
    times, T_world_camera = ego_camera_poses(trajectory, recording.calibration, fps)
    palms = np.full((len(times), 2, 3), np.nan)
    if recording.wrist_and_palm_poses is not None:
        palms = palms_in_world(read_wrist_and_palm_poses(recording.wrist_and_palm_poses), trajectory, times)
    return times, T_world_camera, identify_phases_with_diagnostics(T_world_camera[:, :3, 3], palms, fps, config)
