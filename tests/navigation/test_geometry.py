"""Tests of lerobot_emma.geometry against hand-worked numbers and analytic solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lerobot_emma.geometry import (
    arc_velocities,
    ground_project,
    integrate_unicycle,
    interpolate_poses,
    invert_pose,
    pose_matrix,
    pose_to_position_quat,
    se2_compose,
    se2_relative,
    se2_to_matrix,
    transform_points,
    unicycle_step,
    up_from_gravity,
    wrap_angle,
)

S45 = math.sqrt(0.5)
QUAT_Z90 = np.array([0.0, 0.0, S45, S45])  # 90 deg about +z, xyzw
QUAT_X90 = np.array([S45, 0.0, 0.0, S45])  # 90 deg about +x


def camera_rotation(forward, image_up) -> np.ndarray:
    """R_world_camera of an OpenCV camera (x right, y down, z optical axis) built from its view directions."""
    z = np.asarray(forward, dtype=float)
    z = z / np.linalg.norm(z)
    up = np.asarray(image_up, dtype=float)
    up = up - np.dot(up, z) * z
    y = -up / np.linalg.norm(up)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)


def camera_pose(forward, image_up, position=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = camera_rotation(forward, image_up)
    T[:3, 3] = position
    return T


def yaw_pitch_camera(yaw: float, pitch_down: float, position=(0.0, 0.0, 1.6)) -> np.ndarray:
    """Camera with heading ``yaw`` looking ``pitch_down`` radians below the horizon, unrolled."""
    c, s = math.cos(yaw), math.sin(yaw)
    forward = (math.cos(pitch_down) * c, math.cos(pitch_down) * s, -math.sin(pitch_down))
    image_up = (math.sin(pitch_down) * c, math.sin(pitch_down) * s, math.cos(pitch_down))
    return camera_pose(forward, image_up, position)


# --------------------------------------------------------------------------------------------
# wrap_angle
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("angle", "expected"),
    [
        (0.0, 0.0),
        (np.pi, -np.pi),  # the interval is half open: +pi maps to -pi
        (-np.pi, -np.pi),
        (2 * np.pi, 0.0),
        (-2 * np.pi, 0.0),
        (3 * np.pi, -np.pi),
        (-3 * np.pi, -np.pi),
        (1.5 * np.pi, -0.5 * np.pi),
        (-1.5 * np.pi, 0.5 * np.pi),
        (7.0, 7.0 - 2 * np.pi),
        (-7.0, -7.0 + 2 * np.pi),
        (np.pi - 1e-9, np.pi - 1e-9),
        (-np.pi + 1e-9, -np.pi + 1e-9),
        (1e-300, 0.0),
        (-1e-300, 0.0),
    ],
)
def test_wrap_angle_edge_values(angle: float, expected: float) -> None:
    out = wrap_angle(angle)
    assert out.shape == ()
    assert float(out) == pytest.approx(expected, abs=1e-12)
    assert -np.pi <= float(out) < np.pi


def test_wrap_angle_is_paper_definition_on_arrays() -> None:
    angles = np.random.default_rng(0).uniform(-40.0, 40.0, size=(50, 7))
    out = wrap_angle(angles)
    assert out.shape == angles.shape
    assert np.all(out >= -np.pi) and np.all(out < np.pi)
    # differs from the input by a whole number of turns
    turns = (angles - out) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    paper = np.array([((a + math.pi) % (2 * math.pi)) - math.pi for a in angles.ravel()]).reshape(angles.shape)
    np.testing.assert_allclose(out, paper, atol=1e-12)


def test_wrap_angle_just_below_minus_pi_stays_in_half_open_range() -> None:
    angle = np.nextafter(-np.pi, -np.inf)  # one ulp below -pi: wraps to just below +pi
    assert float(wrap_angle(angle)) < np.pi


# --------------------------------------------------------------------------------------------
# SE(3) helpers
# --------------------------------------------------------------------------------------------


def test_pose_matrix_hand_worked_90deg_about_z() -> None:
    T = pose_matrix([1.0, 2.0, 3.0], QUAT_Z90)
    expected = np.array([[0.0, -1.0, 0.0, 1.0], [1.0, 0.0, 0.0, 2.0], [0.0, 0.0, 1.0, 3.0], [0.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(T, expected, atol=1e-12)
    # x axis -> y axis, then translate
    np.testing.assert_allclose(transform_points(T, [1.0, 0.0, 0.0]), [1.0, 3.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(transform_points(T, [0.0, 1.0, 0.0]), [0.0, 2.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(transform_points(T, [0.0, 0.0, 5.0]), [1.0, 2.0, 8.0], atol=1e-12)


def test_pose_matrix_hand_worked_90deg_about_x() -> None:
    T = pose_matrix([0.0, 0.0, 0.0], QUAT_X90)
    # y -> z, z -> -y
    np.testing.assert_allclose(transform_points(T, [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(transform_points(T, [0.0, 0.0, 1.0]), [0.0, -1.0, 0.0], atol=1e-12)


def test_pose_matrix_batches_and_rejects_bad_shapes() -> None:
    T = pose_matrix(np.zeros((2, 5, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (2, 5, 1)))
    assert T.shape == (2, 5, 4, 4)
    np.testing.assert_allclose(T, np.broadcast_to(np.eye(4), (2, 5, 4, 4)))
    with pytest.raises(ValueError):
        pose_matrix(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError):
        pose_matrix(np.zeros((4, 3)), np.zeros((5, 4)))
    with pytest.raises(ValueError):
        pose_matrix(np.zeros(2), [0.0, 0.0, 0.0, 1.0])


def random_poses(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3))
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return pose_matrix(pos, quat), pos, quat


def test_invert_pose_matches_matrix_inverse_and_round_trips() -> None:
    T, _, _ = random_poses(20)
    inv = invert_pose(T)
    np.testing.assert_allclose(inv, np.linalg.inv(T), atol=1e-12)
    np.testing.assert_allclose(inv @ T, np.broadcast_to(np.eye(4), T.shape), atol=1e-12)
    np.testing.assert_allclose(invert_pose(inv), T, atol=1e-12)
    points = np.random.default_rng(1).normal(size=(20, 3))
    np.testing.assert_allclose(transform_points(inv, transform_points(T, points)), points, atol=1e-12)


def test_invert_pose_hand_worked() -> None:
    T = pose_matrix([1.0, 2.0, 3.0], QUAT_Z90)
    # the world point (1, 2, 3) is the frame origin; (1, 3, 3) lies on the frame's x axis
    np.testing.assert_allclose(transform_points(invert_pose(T), [1.0, 2.0, 3.0]), [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(transform_points(invert_pose(T), [1.0, 3.0, 3.0]), [1.0, 0.0, 0.0], atol=1e-12)


def test_transform_points_matches_homogeneous_product() -> None:
    T, _, _ = random_poses(8, seed=3)
    points = np.random.default_rng(4).normal(size=(8, 3))
    homogeneous = np.concatenate([points, np.ones((8, 1))], axis=1)
    expected = np.einsum("nij,nj->ni", T, homogeneous)[:, :3]
    np.testing.assert_allclose(transform_points(T, points), expected, atol=1e-12)
    # one pose applied to many points broadcasts
    many = np.random.default_rng(5).normal(size=(6, 3))
    expected_one = (T[0, :3, :3] @ many.T).T + T[0, :3, 3]
    np.testing.assert_allclose(transform_points(T[0], many), expected_one, atol=1e-12)


def test_pose_to_position_quat_round_trip() -> None:
    T, pos, quat = random_poses(10, seed=6)
    pos2, quat2 = pose_to_position_quat(T)
    np.testing.assert_allclose(pos2, pos, atol=1e-12)
    # q and -q are the same rotation
    np.testing.assert_allclose(np.abs(np.sum(quat2 * quat, axis=1)), 1.0, atol=1e-9)
    np.testing.assert_allclose(pose_matrix(pos2, quat2), T, atol=1e-12)


def test_up_from_gravity() -> None:
    np.testing.assert_allclose(up_from_gravity([0.0, 0.0, -9.81]), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(up_from_gravity([[0.0, -9.81, 0.0]] * 3), [[0.0, 1.0, 0.0]] * 3)
    with pytest.raises(ValueError):
        up_from_gravity([0.0, 0.0, 0.0])


# --------------------------------------------------------------------------------------------
# ground_project
# --------------------------------------------------------------------------------------------


def test_camera_helper_is_a_proper_rotation() -> None:
    R = camera_rotation((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    # looking along +x with z up: right is -y, image-down is -z
    np.testing.assert_allclose(R, [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_ground_project_horizontal_camera_along_x_has_heading_zero() -> None:
    T = camera_pose((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), position=(1.0, 2.0, 1.6))
    out = ground_project(T)
    assert out.shape == (3,)
    np.testing.assert_allclose(out, [1.0, 2.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("yaw", [0.3, 1.0, np.pi / 2, 2.5, -0.7, -2.9, 3.1])
def test_ground_project_yawed_camera_gives_yaw(yaw: float) -> None:
    out = ground_project(yaw_pitch_camera(yaw, 0.0, position=(-3.0, 0.5, 1.7)))
    np.testing.assert_allclose(out[:2], [-3.0, 0.5], atol=1e-12)
    assert float(wrap_angle(out[2] - yaw)) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("pitch_deg", [30.0, 60.0, 89.9, 90.0, -30.0])
@pytest.mark.parametrize("yaw", [0.0, 0.8, -2.0])
def test_ground_project_heading_is_robust_to_pitch(pitch_deg: float, yaw: float) -> None:
    out = ground_project(yaw_pitch_camera(yaw, math.radians(pitch_deg)))
    assert float(wrap_angle(out[2] - yaw)) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("pitch_up_deg", [50.0, 60.0, 89.9])
def test_ground_project_heading_when_looking_up_steeply(pitch_up_deg: float) -> None:
    out = ground_project(yaw_pitch_camera(0.5, -math.radians(pitch_up_deg)))
    assert float(wrap_angle(out[2] - 0.5)) == pytest.approx(0.0, abs=1e-9)


def test_ground_project_looking_straight_down() -> None:
    # optical axis -z, image-up along +y: the wearer faces +y
    T = camera_pose((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), position=(0.4, -0.2, 1.5))
    np.testing.assert_allclose(T[:3, 0], [1.0, 0.0, 0.0], atol=1e-12)  # image right is +x
    np.testing.assert_allclose(ground_project(T), [0.4, -0.2, np.pi / 2], atol=1e-12)


def test_ground_project_drops_position_onto_ground() -> None:
    T = np.stack(
        [yaw_pitch_camera(0.0, 0.2, position=p) for p in [(1.0, 2.0, 0.0), (1.0, 2.0, 1.8), (-4.0, 5.0, -1.0)]]
    )
    out = ground_project(T)
    assert out.shape == (3, 3)
    np.testing.assert_allclose(out[:, :2], [[1.0, 2.0], [1.0, 2.0], [-4.0, 5.0]], atol=1e-12)


def test_ground_project_unwraps_headings_of_a_trajectory_spinning_three_times() -> None:
    yaws = np.linspace(0.0, 6 * np.pi, 181)
    T = np.stack([yaw_pitch_camera(y, 0.4) for y in yaws])
    out = ground_project(T)
    assert out.shape == (181, 3)
    np.testing.assert_allclose(out[:, 2], yaws, atol=1e-9)
    assert out[-1, 2] == pytest.approx(6 * np.pi)
    # and spinning the other way from a heading near pi
    yaws = np.linspace(3.0, 3.0 - 6 * np.pi, 181)
    out = ground_project(np.stack([yaw_pitch_camera(y, 0.4) for y in yaws]))
    np.testing.assert_allclose(out[:, 2], yaws, atol=1e-9)


def test_ground_project_with_y_up_world_matches_z_up_world() -> None:
    rng = np.random.default_rng(7)
    yaws = rng.uniform(-3.0, 3.0, 12)
    pitches = rng.uniform(-0.5, 1.5, 12)
    positions = rng.normal(size=(12, 3))
    T_zup = np.stack([yaw_pitch_camera(y, p, position=x) for y, p, x in zip(yaws, pitches, positions, strict=True)])
    # Rotation of -90 deg about x maps +z to +y: the same scene in a world whose up is +y.
    W = np.eye(4)
    W[:3, :3] = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]
    np.testing.assert_allclose(W[:3, :3] @ [0.0, 0.0, 1.0], [0.0, 1.0, 0.0])
    T_yup = W @ T_zup
    expected = ground_project(T_zup)
    np.testing.assert_allclose(ground_project(T_yup, up=np.array([0.0, 1.0, 0.0])), expected, atol=1e-9)
    np.testing.assert_allclose(ground_project(T_yup, up=up_from_gravity([0.0, -9.81, 0.0])), expected, atol=1e-9)
    # an explicit +z up is the default
    np.testing.assert_allclose(ground_project(T_zup, up=np.array([0.0, 0.0, 1.0])), expected)


def test_ground_project_rejects_bad_shapes() -> None:
    with pytest.raises(ValueError):
        ground_project(np.eye(3))
    with pytest.raises(ValueError):
        ground_project(np.zeros((5, 4, 3)))


# --------------------------------------------------------------------------------------------
# SE(2)
# --------------------------------------------------------------------------------------------


def test_se2_relative_hand_worked() -> None:
    reference = np.array([1.0, 1.0, np.pi / 2])  # at (1, 1) facing +y
    poses = np.array([[1.0, 3.0, np.pi], [0.0, 1.0, np.pi / 2], [2.0, 1.0, 0.0], [1.0, 1.0, np.pi / 2]])
    expected = np.array([[2.0, 0.0, np.pi / 2], [0.0, 1.0, 0.0], [0.0, -1.0, -np.pi / 2], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(se2_relative(reference, poses), expected, atol=1e-12)


def test_se2_relative_heading_is_wrapped() -> None:
    reference = np.array([0.0, 0.0, 10 * np.pi + 0.1])  # after five turns
    out = se2_relative(reference, np.array([[0.0, 0.0, 10 * np.pi + 0.3], [0.0, 0.0, 0.3], [0.0, 0.0, 3 * np.pi]]))
    np.testing.assert_allclose(out[:, 2], [0.2, 0.2, np.pi - 0.1], atol=1e-9)
    assert float(se2_relative(np.zeros(3), np.array([0.0, 0.0, 1.5 * np.pi]))[2]) == pytest.approx(-np.pi / 2)
    out = se2_relative(np.array([0.0, 0.0, 3.0]), np.array([0.0, 0.0, -3.0]))
    assert float(out[2]) == pytest.approx(2 * np.pi - 6.0)


def test_se2_compose_hand_worked_and_unwrapped() -> None:
    a = np.array([1.0, 1.0, np.pi / 2])
    np.testing.assert_allclose(se2_compose(a, np.array([2.0, 0.0, np.pi / 2])), [1.0, 3.0, np.pi], atol=1e-12)
    np.testing.assert_allclose(se2_compose(a, np.array([0.0, 1.0, 0.0])), [0.0, 1.0, np.pi / 2], atol=1e-12)
    # headings add without wrapping
    assert float(se2_compose(np.array([0.0, 0.0, 3.0]), np.array([0.0, 0.0, 3.0]))[2]) == pytest.approx(6.0)


def test_se2_compose_and_relative_are_inverses() -> None:
    rng = np.random.default_rng(8)
    a = np.column_stack([rng.normal(size=(30, 2)), rng.uniform(-20, 20, 30)])
    b = np.column_stack([rng.normal(size=(30, 2)), rng.uniform(-20, 20, 30)])
    rel = se2_relative(a, b)
    back = se2_compose(a, rel)
    np.testing.assert_allclose(back[:, :2], b[:, :2], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(back[:, 2] - b[:, 2]), 0.0, atol=1e-9)
    d = np.column_stack([rng.normal(size=(30, 2)), rng.uniform(-np.pi, np.pi, 30)])
    np.testing.assert_allclose(se2_relative(a, se2_compose(a, d)), d, atol=1e-9)


def test_se2_matrices_agree_with_compose_and_relative() -> None:
    rng = np.random.default_rng(9)
    a = np.column_stack([rng.normal(size=(10, 2)), rng.uniform(-3, 3, 10)])
    b = np.column_stack([rng.normal(size=(10, 2)), rng.uniform(-3, 3, 10)])
    np.testing.assert_allclose(se2_to_matrix(se2_compose(a, b)), se2_to_matrix(a) @ se2_to_matrix(b), atol=1e-12)
    np.testing.assert_allclose(
        se2_to_matrix(se2_relative(a, b)), np.linalg.inv(se2_to_matrix(a)) @ se2_to_matrix(b), atol=1e-12
    )


# --------------------------------------------------------------------------------------------
# Unicycle model
# --------------------------------------------------------------------------------------------


def test_unicycle_step_straight_lines() -> None:
    np.testing.assert_allclose(unicycle_step(np.zeros(3), 1.0, 0.0, 0.1), [0.1, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        unicycle_step(np.array([1.0, 2.0, np.pi / 2]), 2.0, 0.0, 0.5), [1.0, 3.0, np.pi / 2], atol=1e-12
    )
    np.testing.assert_allclose(
        unicycle_step(np.array([0.0, 0.0, np.pi]), -1.0, 0.0, 1.0), [1.0, 0.0, np.pi], atol=1e-12
    )


def test_unicycle_step_is_explicit_euler() -> None:
    # the position moves along the old heading, then the heading turns
    p1 = unicycle_step(np.zeros(3), 1.0, np.pi / 2, 1.0)
    np.testing.assert_allclose(p1, [1.0, 0.0, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(unicycle_step(p1, 1.0, np.pi / 2, 1.0), [1.0, 1.0, np.pi], atol=1e-12)
    # turning in place
    np.testing.assert_allclose(unicycle_step(np.array([2.0, 3.0, 0.5]), 0.0, -1.5, 0.2), [2.0, 3.0, 0.2])


def test_unicycle_step_batches() -> None:
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.pi / 2]])
    out = unicycle_step(poses, np.array([1.0, 2.0]), np.array([0.0, 1.0]), 0.5)
    np.testing.assert_allclose(out, [[0.5, 0.0, 0.0], [0.0, 1.0, np.pi / 2 + 0.5]], atol=1e-12)


def test_integrate_unicycle_follows_circle_arc() -> None:
    # v = 1 m/s, omega = 1 rad/s from the origin facing +x: the unit circle centred at (0, 1)
    dt = 1e-3
    n = round((np.pi / 2) / dt) + 1
    poses = integrate_unicycle(np.zeros(3), np.ones(n), np.ones(n), dt)
    assert poses.shape == (n, 3)
    t = np.arange(n) * dt
    np.testing.assert_allclose(poses[:, 2], t, atol=1e-9)
    np.testing.assert_allclose(poses[:, 0], np.sin(t), atol=2e-3)
    np.testing.assert_allclose(poses[:, 1], 1.0 - np.cos(t), atol=2e-3)
    np.testing.assert_allclose(poses[-1], [1.0, 1.0, np.pi / 2], atol=2e-3)
    # constant radius v / omega about the centre
    np.testing.assert_allclose(np.hypot(poses[:, 0], poses[:, 1] - 1.0), 1.0, atol=2e-3)


def test_integrate_unicycle_equals_step_loop() -> None:
    rng = np.random.default_rng(10)
    start = np.array([0.3, -1.2, 0.7])
    v = rng.uniform(-1.6, 1.6, 50)
    omega = rng.uniform(-1.5, 1.5, 50)
    dt = 0.1
    expected = [start]
    for k in range(49):
        expected.append(unicycle_step(expected[-1], v[k], omega[k], dt))
    poses = integrate_unicycle(start, v, omega, dt)
    assert poses.shape == (50, 3)
    np.testing.assert_array_equal(poses[0], start)
    np.testing.assert_allclose(poses, np.stack(expected), rtol=0, atol=1e-12)
    # the last command moves nothing (K poses from K commands)
    v2, omega2 = v.copy(), omega.copy()
    v2[-1], omega2[-1] = 100.0, -100.0
    np.testing.assert_array_equal(integrate_unicycle(start, v2, omega2, dt), poses)


# --------------------------------------------------------------------------------------------
# interpolate_poses
# --------------------------------------------------------------------------------------------


def test_interpolate_poses_midpoint_of_90deg_rotation() -> None:
    times = np.array([0.0, 1.0])
    positions = np.array([[0.0, 0.0, 0.0], [2.0, 4.0, 6.0]])
    quats = np.array([[0.0, 0.0, 0.0, 1.0], QUAT_Z90])
    out = interpolate_poses(times, positions, quats, np.array([0.0, 0.25, 0.5, 1.0]))
    assert out.shape == (4, 4, 4)
    np.testing.assert_allclose(
        out[:, :3, 3], [[0, 0, 0], [0.5, 1.0, 1.5], [1.0, 2.0, 3.0], [2.0, 4.0, 6.0]], atol=1e-12
    )
    for k, deg in enumerate([0.0, 22.5, 45.0, 90.0]):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        np.testing.assert_allclose(out[k, :3, :3], [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(out[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (4, 1)))


def test_interpolate_poses_exact_at_samples_with_integer_times() -> None:
    times = np.array([1_000_000, 1_001_000, 1_003_000], dtype=np.int64)
    T, pos, quat = random_poses(3, seed=11)
    out = interpolate_poses(times, pos, quat, times)
    np.testing.assert_allclose(out, T, atol=1e-12)


def test_interpolate_poses_takes_short_way_for_sign_flipped_quaternions() -> None:
    quats = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -math.sin(0.05), -math.cos(0.05)]])  # 0.1 rad, sign flipped
    out = interpolate_poses(np.array([0.0, 1.0]), np.zeros((2, 3)), quats, np.array([0.5]))
    angle = math.atan2(out[0, 1, 0], out[0, 0, 0])
    assert angle == pytest.approx(0.05, abs=1e-9)


def test_interpolate_poses_rejects_extrapolation_and_bad_times() -> None:
    times = np.array([0.0, 1.0])
    pos = np.zeros((2, 3))
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    with pytest.raises(ValueError):
        interpolate_poses(times, pos, quats, np.array([-0.1]))
    with pytest.raises(ValueError):
        interpolate_poses(times, pos, quats, np.array([0.5, 1.1]))
    with pytest.raises(ValueError):
        interpolate_poses(np.array([1.0, 0.0]), pos, quats, np.array([0.5]))
    with pytest.raises(ValueError):
        interpolate_poses(np.array([0.0, 0.0]), pos, quats, np.array([0.0]))
    with pytest.raises(ValueError):
        interpolate_poses(np.array([0.0]), pos[:1], quats[:1], np.array([0.0]))


def test_arc_velocities_invert_exact_arc_integration() -> None:
    """Odometry of a base driven at known (v, omega) per step, integrated along exact arcs (as the sim's base and a
    wheel odometry do): the velocities come back, reversing and turning on the spot included."""
    rng = np.random.default_rng(4)
    dt = 1 / 30
    commands = np.column_stack([rng.uniform(-1.5, 1.5, 40), rng.uniform(-1.5, 1.5, 40)])
    commands[5] = (0.8, 0.0)  # straight
    commands[6] = (0.0, 1.2)  # on the spot
    poses = [np.array([1.0, -2.0, 3.0])]
    for v, omega in commands:
        x, y, th = poses[-1]
        if omega:
            step = (
                v / omega * (np.sin(th + omega * dt) - np.sin(th)),
                -v / omega * (np.cos(th + omega * dt) - np.cos(th)),
            )
        else:
            step = (v * dt * np.cos(th), v * dt * np.sin(th))
        poses.append(np.array([x + step[0], y + step[1], th + omega * dt]))
    velocities = arc_velocities(np.stack(poses), dt)
    np.testing.assert_allclose(velocities[:-1], commands, atol=1e-9)
    np.testing.assert_array_equal(velocities[-1], velocities[-2])
    with pytest.raises(ValueError, match=r"needs \(N >= 2, 3\) poses"):
        arc_velocities(np.zeros((1, 3)), dt)
