"""Tests of the Aria stream alignment: hand resampling, palms in the world, and the upright ego camera on real data."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from lerobot_emma.aria import read_closed_loop_trajectory, read_wrist_and_palm_poses, rgb_calibration
from lerobot_emma.aria.align import MAX_HAND_GAP_US, device_poses_at, palms_in_world, resample_tracked
from lerobot_emma.aria.calibration import T_SENSOR_UPRIGHT, upright_T_device_camera
from lerobot_emma.aria.mps import HandPoses, Trajectory
from lerobot_emma.geometry import ground_project, pose_matrix, up_from_gravity, wrap_angle

# --------------------------------------------------------------------------------------------
# resample_tracked
# --------------------------------------------------------------------------------------------


def test_max_gap_default() -> None:
    assert MAX_HAND_GAP_US == 200_000


def test_resample_tracked_linear_and_exact_at_samples() -> None:
    t = np.array([1_000_000, 1_100_000, 1_200_000])
    v = np.array([[0.1, -2.0], [0.7, 1.0], [0.3, 0.0]])
    q = np.array([1_000_000, 1_025_000, 1_050_000, 1_100_000, 1_150_000, 1_200_000])
    out = resample_tracked(t, v, q)
    assert out.shape == (6, 2)
    np.testing.assert_array_equal(out[[0, 3, 5]], v)  # bit-exact at the sample times
    np.testing.assert_allclose(out[1], [0.25, -1.25], atol=1e-12)
    np.testing.assert_allclose(out[2], [0.4, -0.5], atol=1e-12)
    np.testing.assert_allclose(out[4], [0.5, 0.5], atol=1e-12)


def test_resample_tracked_nan_outside_samples() -> None:
    t = np.array([100, 200])
    out = resample_tracked(t, np.array([[1.0], [2.0]]), np.array([99, 201, 0, 10_000_000]))
    assert np.isnan(out).all()


def test_resample_tracked_nan_across_long_gaps() -> None:
    t = np.array([0, 100_000, 500_000, 700_000])
    v = np.array([[0.0], [1.0], [5.0], [7.0]])
    out = resample_tracked(t, v, np.array([50_000, 100_001, 300_000, 499_999, 500_000, 600_000]), max_gap_us=200_000)
    np.testing.assert_allclose(out[:, 0], [0.5, np.nan, np.nan, np.nan, 5.0, 6.0], atol=1e-12)
    # a gap of exactly max_gap is still bridged; a larger limit bridges the 400 ms gap
    np.testing.assert_allclose(resample_tracked(t, v, np.array([600_000]), max_gap_us=200_000)[:, 0], [6.0])
    np.testing.assert_allclose(resample_tracked(t, v, np.array([300_000]), max_gap_us=400_000)[:, 0], [3.0])


def test_resample_tracked_untracked_samples() -> None:
    t = np.array([0, 100_000, 200_000, 300_000])
    v = np.array([[0.0, 0.0], [np.nan, np.nan], [2.0, 4.0], [np.nan, np.nan]])
    # the missing sample splits a 200 ms gap: bridged at max_gap 200 ms, masked at 150 ms
    np.testing.assert_allclose(resample_tracked(t, v, np.array([100_000]), 200_000), [[1.0, 2.0]], atol=1e-12)
    out = resample_tracked(t, v, np.array([50_000, 100_000, 150_000, 200_000]), 150_000)
    assert np.isnan(out[:3]).all()
    np.testing.assert_array_equal(out[3], [2.0, 4.0])
    # after the last tracked sample nothing is held
    assert np.isnan(resample_tracked(t, v, np.array([250_000, 300_000]), 10**9)).all()
    # a row with one NaN coordinate is untracked as a whole: never a partial row
    v_partial = np.array([[0.0, 0.0], [1.0, np.nan], [2.0, 4.0], [3.0, 6.0]])
    out = resample_tracked(t, v_partial, np.array([100_000]), 50_000)
    assert np.isnan(out).all()


def test_resample_tracked_all_untracked() -> None:
    out = resample_tracked(np.array([0, 1, 2]), np.full((3, 3), np.nan), np.array([0, 1, 2]))
    assert out.shape == (3, 3) and np.isnan(out).all()


# --------------------------------------------------------------------------------------------
# palms_in_world on a synthetic head motion
# --------------------------------------------------------------------------------------------


def synthetic_trajectory() -> Trajectory:
    """Head moving from (0, 0, 1.5) to (1, 0, 1.5) over 1 s while turning 90 deg about world z."""
    s = math.sqrt(0.5)
    return Trajectory(
        timestamps_us=np.array([0, 1_000_000], dtype=np.int64),
        positions=np.array([[0.0, 0.0, 1.5], [1.0, 0.0, 1.5]]),
        quaternions=np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, s, s]]),
        gravity=np.tile([0.0, 0.0, -9.81], (2, 1)),
        quality_score=np.ones(2),
        graph_uid="synthetic",
        frame="world",
    )


def synthetic_hands() -> HandPoses:
    """Hand samples every 100 ms from -100 ms to 1.1 s; palms fixed in the device frame; right lost 0.3-0.7 s."""
    ts = np.arange(-100_000, 1_100_001, 100_000, dtype=np.int64)
    n = len(ts)
    left = np.tile([0.5, 0.0, 0.0], (n, 1))
    right = np.tile([0.0, 0.3, -0.2], (n, 1))
    lost = (ts >= 300_000) & (ts <= 700_000)
    right[lost] = np.nan
    right_conf = np.where(lost, -1.0, 0.9)
    return HandPoses(
        timestamps_us=ts,
        left_confidence=np.full(n, 0.9),
        right_confidence=right_conf,
        left_wrist=left.copy(),
        left_palm=left,
        right_wrist=right.copy(),
        right_palm=right,
        version=1,
    )


def head_at(t_us: float) -> tuple[np.ndarray, float]:
    """Hand-worked head pose: position and yaw (linear in time for a single-axis slerp)."""
    f = t_us / 1e6
    return np.array([f, 0.0, 1.5]), math.radians(90.0 * f)


def left_world(t_us: float) -> np.ndarray:
    p, yaw = head_at(t_us)
    return p + [0.5 * math.cos(yaw), 0.5 * math.sin(yaw), 0.0]


def right_world(t_us: float) -> np.ndarray:
    p, yaw = head_at(t_us)
    return p + [-0.3 * math.sin(yaw), 0.3 * math.cos(yaw), -0.2]


def test_device_poses_at_hand_worked_and_bounds() -> None:
    traj = synthetic_trajectory()
    T = device_poses_at(traj, np.array([0, 500_000, 1_000_000]))
    c = s = math.sqrt(0.5)
    np.testing.assert_allclose(T[1, :3, :3], [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(T[:, :3, 3], [[0.0, 0.0, 1.5], [0.5, 0.0, 1.5], [1.0, 0.0, 1.5]], atol=1e-12)
    with pytest.raises(ValueError):
        device_poses_at(traj, np.array([-1]))
    with pytest.raises(ValueError):
        device_poses_at(traj, np.array([500_000, 1_000_001]))


def test_palms_in_world_follow_the_turning_head() -> None:
    query = np.array([0, 200_000, 500_000, 1_000_000])
    out = palms_in_world(synthetic_hands(), synthetic_trajectory(), query)
    assert out.shape == (4, 2, 3)
    np.testing.assert_allclose(out[0, 0], [0.5, 0.0, 1.5], atol=1e-12)
    np.testing.assert_allclose(out[2, 0], [0.5 + 0.5 * math.sqrt(0.5), 0.5 * math.sqrt(0.5), 1.5], atol=1e-12)
    np.testing.assert_allclose(out[3, 0], [1.0, 0.5, 1.5], atol=1e-12)
    np.testing.assert_allclose(out[1, 0], left_world(200_000), atol=1e-12)
    np.testing.assert_allclose(out[0, 1], [0.0, 0.3, 1.3], atol=1e-12)
    np.testing.assert_allclose(out[1, 1], right_world(200_000), atol=1e-12)
    np.testing.assert_allclose(out[3, 1], [0.7, 0.0, 1.3], atol=1e-12)
    assert np.isnan(out[2, 1]).all()  # right hand lost for 0.6 s around 0.5 s


def test_palms_in_world_interpolates_world_positions_of_hand_samples() -> None:
    # between two hand samples the palm is the average of the two world positions, each moved with the head
    # pose at its own sample time (not the device-frame palm moved with the head pose at the query time)
    out = palms_in_world(synthetic_hands(), synthetic_trajectory(), np.array([50_000, 250_000, 750_000]))
    np.testing.assert_allclose(out[0, 0], 0.5 * (left_world(0) + left_world(100_000)), atol=1e-12)
    assert np.abs(out[0, 0] - left_world(50_000)).max() > 1e-4
    np.testing.assert_allclose(out[0, 1], 0.5 * (right_world(0) + right_world(100_000)), atol=1e-12)
    assert np.isnan(out[1:, 1]).all()
    assert np.isfinite(out[:, 0]).all()


def test_palms_in_world_outside_trajectory_is_nan() -> None:
    # hand samples before / after the trajectory are dropped, never extrapolated
    out = palms_in_world(synthetic_hands(), synthetic_trajectory(), np.array([-100_000, -50_000, 1_100_000]))
    assert np.isnan(out).all()
    hands = synthetic_hands()
    late = dataclasses.replace(hands, timestamps_us=hands.timestamps_us + 5_000_000)
    assert np.isnan(palms_in_world(late, synthetic_trajectory(), np.array([0, 500_000]))).all()


# --------------------------------------------------------------------------------------------
# Real MPS sample
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def real_trajectory(mps_sample: Path) -> Trajectory:
    return read_closed_loop_trajectory(mps_sample / "trajectory" / "closed_loop_trajectory.csv")


@pytest.fixture(scope="module")
def real_T_world_device(real_trajectory: Trajectory) -> np.ndarray:
    return pose_matrix(real_trajectory.positions, real_trajectory.quaternions)


def test_real_untracked_hands_are_nan_not_origin(real_trajectory: Trajectory, mps_sample: Path) -> None:
    hands = read_wrist_and_palm_poses(mps_sample / "hand_tracking" / "wrist_and_palm_poses.csv")
    inside = (hands.timestamps_us >= real_trajectory.timestamps_us[0]) & (
        hands.timestamps_us <= real_trajectory.timestamps_us[-1]
    )
    query = hands.timestamps_us[inside]
    out = palms_in_world(hands, real_trajectory, query)
    assert out.shape == (len(query), 2, 3)
    # the sample never tracks the left hand, and the right only on a few rows
    assert not hands.left_tracked.any()
    assert np.isnan(out[:, 0]).all()
    right_tracked = hands.right_tracked[inside]
    assert 0 < right_tracked.sum() < len(query)
    np.testing.assert_array_equal(np.isfinite(out[:, 1]).all(axis=1), right_tracked)
    assert np.isnan(out[~right_tracked, 1]).all()  # untracked rows are NaN, not the origin
    # tracked palms: a rigid move keeps the head-to-palm distance of the device frame
    head = device_poses_at(real_trajectory, query[right_tracked])[:, :3, 3]
    dist_world = np.linalg.norm(out[right_tracked, 1] - head, axis=1)
    dist_device = np.linalg.norm(hands.right_palm[inside][right_tracked], axis=1)
    np.testing.assert_allclose(dist_world, dist_device, atol=1e-9)
    assert np.all((dist_device > 0.1) & (dist_device < 1.0))


def test_real_upright_camera_image_up_points_up(
    real_trajectory: Trajectory, real_T_world_device: np.ndarray, mps_sample: Path
) -> None:
    calib = rgb_calibration(mps_sample / "trajectory" / "online_calibration.jsonl")
    T_world_camera = real_T_world_device @ upright_T_device_camera(calib)
    image_up = -T_world_camera[:, :3, 1]
    assert np.median(image_up[:, 2]) > 0.9
    # the raw sensor frame is rotated a quarter turn: its +x axis points down, its image-up is horizontal
    T_world_sensor = real_T_world_device @ calib.T_device_camera
    assert np.median(T_world_sensor[:, 2, 0]) < -0.9
    assert abs(np.median(-T_world_sensor[:, 2, 1])) < 0.2
    np.testing.assert_allclose(T_world_sensor @ T_SENSOR_UPRIGHT, T_world_camera, atol=1e-12)
    # upright: same optical axis, image x = -sensor y, image y = sensor x
    np.testing.assert_allclose(T_world_camera[:, :3, 2], T_world_sensor[:, :3, 2], atol=1e-12)
    np.testing.assert_allclose(T_world_camera[:, :3, 0], -T_world_sensor[:, :3, 1], atol=1e-12)
    np.testing.assert_allclose(T_world_camera[:, :3, 1], T_world_sensor[:, :3, 0], atol=1e-12)


def test_real_ground_heading_follows_walking_direction(
    real_trajectory: Trajectory, real_T_world_device: np.ndarray, mps_sample: Path
) -> None:
    calib = rgb_calibration(mps_sample / "trajectory" / "online_calibration.jsonl")
    T_world_camera = real_T_world_device @ upright_T_device_camera(calib)
    up = up_from_gravity(np.median(real_trajectory.gravity, axis=0))
    ground = ground_project(T_world_camera, up=up)
    t = (real_trajectory.timestamps_us - real_trajectory.timestamps_us[0]) / 1e6
    first = t <= 1.0
    step = real_trajectory.positions[first][-1] - real_trajectory.positions[0]
    assert np.hypot(step[0], step[1]) > 0.4  # the wearer is walking
    walking = math.atan2(step[1], step[0])
    np.testing.assert_allclose(ground[:, :2], T_world_camera[:, :2, 3], atol=1e-12)  # z up: drop the camera centre
    assert abs(math.degrees(float(wrap_angle(ground[0, 2] - walking)))) < 20.0
    assert np.degrees(np.abs(wrap_angle(ground[first, 2] - walking))).max() < 20.0
    # headings stay continuous along the 1 kHz trajectory (unwrapped, no flips)
    assert np.abs(np.diff(ground[:, 2])).max() < 0.1
