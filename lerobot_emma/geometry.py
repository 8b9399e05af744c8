"""SE(2)/SE(3) helpers, angle wrapping and the ground-plane projection of an ego camera pose.

Conventions used across the package:
- quaternions are scalar-last ``(qx, qy, qz, qw)``, the order of Aria MPS CSVs and scipy;
- a pose ``T_a_b`` maps points from frame ``b`` into frame ``a`` (4x4 homogeneous);
- SE(2) poses are ``(x, y, theta)`` arrays with ``theta`` in radians, never wrapped on storage
  (headings stay continuous along a trajectory; differences go through :func:`wrap_angle`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# Ego camera axes follow OpenCV: x right, y down, z along the optical axis.
_OPTICAL_AXIS = np.array([0.0, 0.0, 1.0])
_IMAGE_UP_AXIS = np.array([0.0, -1.0, 0.0])


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles to [-pi, pi), the paper's ``wrap(a) = ((a + pi) mod 2pi) - pi``."""
    wrapped = np.mod(np.asarray(angle, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi
    # np.mod can round a tiny negative remainder up to exactly 2 pi, which would give +pi.
    return np.where(wrapped >= np.pi, wrapped - 2.0 * np.pi, wrapped)


def pose_matrix(position: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """Build (..., 4, 4) homogeneous transforms from positions (..., 3) and quaternions (..., 4)."""
    position = np.asarray(position, dtype=np.float64)
    quat_xyzw = np.asarray(quat_xyzw, dtype=np.float64)
    if position.shape[-1] != 3 or quat_xyzw.shape[-1] != 4 or position.shape[:-1] != quat_xyzw.shape[:-1]:
        raise ValueError(f"pose_matrix: shapes {position.shape} and {quat_xyzw.shape} are not (..., 3), (..., 4)")
    batch = position.shape[:-1]
    rot = Rotation.from_quat(quat_xyzw.reshape(-1, 4)).as_matrix().reshape(*batch, 3, 3)
    out = np.zeros((*batch, 4, 4))
    out[..., :3, :3] = rot
    out[..., :3, 3] = position
    out[..., 3, 3] = 1.0
    return out


def pose_to_position_quat(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split (..., 4, 4) transforms into positions (..., 3) and xyzw quaternions (..., 4)."""
    pose = np.asarray(pose, dtype=np.float64)
    batch = pose.shape[:-2]
    quat = Rotation.from_matrix(pose[..., :3, :3].reshape(-1, 3, 3)).as_quat().reshape(*batch, 4)
    return pose[..., :3, 3].copy(), quat


def invert_pose(pose: np.ndarray) -> np.ndarray:
    """Invert (..., 4, 4) rigid transforms without a general matrix inverse."""
    pose = np.asarray(pose, dtype=np.float64)
    rot_t = np.swapaxes(pose[..., :3, :3], -1, -2)
    out = np.zeros_like(pose)
    out[..., :3, :3] = rot_t
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rot_t, pose[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply (..., 4, 4) transforms to (..., 3) points (broadcasting over leading axes)."""
    pose = np.asarray(pose, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    return np.einsum("...ij,...j->...i", pose[..., :3, :3], points) + pose[..., :3, 3]


def up_from_gravity(gravity_world: np.ndarray) -> np.ndarray:
    """Unit up vector(s) of the world from gravity vector(s) (MPS writes gravity as (0, 0, -9.81))."""
    gravity_world = np.asarray(gravity_world, dtype=np.float64)
    norm = np.linalg.norm(gravity_world, axis=-1, keepdims=True)
    if np.any(norm < 1e-6):
        raise ValueError("up_from_gravity: zero gravity vector")
    return -gravity_world / norm


def ground_project(T_world_camera: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Project ego camera poses (..., 4, 4) onto the ground plane as SE(2) poses (..., 3).

    The position is the camera centre dropped along ``up``. The heading is the direction the camera
    faces on the ground: for an unrolled camera pitched by phi, the optical axis projects to
    ``cos(phi) d`` and the image-up axis to ``sin(phi) d`` (d the facing direction), so
    ``cos(phi) * proj(optical) + sin(phi) * proj(image_up) = d`` at any pitch, looking straight down or
    up included, where the optical axis alone has no horizontal part. The world must be gravity-aligned
    with ``up`` (default +z); headings are unwrapped along the leading axis of a trajectory.
    """
    T_world_camera = np.asarray(T_world_camera, dtype=np.float64)
    if T_world_camera.shape[-2:] != (4, 4):
        raise ValueError(f"ground_project: expected (..., 4, 4) poses, got {T_world_camera.shape}")
    rot = T_world_camera[..., :3, :3]
    position = T_world_camera[..., :3, 3]
    if up is not None and not np.allclose(up, [0.0, 0.0, 1.0]):
        # Rotate the world so that ``up`` becomes +z (minimal rotation, heading origin follows).
        align, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [np.asarray(up, dtype=np.float64)])
        align = align.as_matrix()
        rot, position = align @ rot, position @ align.T
    optical, image_up = rot @ _OPTICAL_AXIS, rot @ _IMAGE_UP_AXIS
    cos_pitch, sin_pitch = image_up[..., 2:], -optical[..., 2:]
    forward = cos_pitch * optical + sin_pitch * image_up
    heading = np.arctan2(forward[..., 1], forward[..., 0])
    if heading.ndim >= 1:
        heading = np.unwrap(heading, axis=0)
    return np.stack([position[..., 0], position[..., 1], heading], axis=-1)


def se2_to_matrix(pose: np.ndarray) -> np.ndarray:
    """(..., 3) SE(2) poses to (..., 3, 3) homogeneous matrices."""
    pose = np.asarray(pose, dtype=np.float64)
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    out = np.zeros((*pose.shape[:-1], 3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = c, -s, pose[..., 0]
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = s, c, pose[..., 1]
    out[..., 2, 2] = 1.0
    return out


def se2_compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Compose SE(2) poses ``a * b`` (b expressed in a's frame), broadcasting; headings add unwrapped."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, a[..., 2] + b[..., 2]], axis=-1)


def se2_relative(reference: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Express world SE(2) ``poses`` in the frame of ``reference`` (``reference^-1 * poses``).

    The relative heading is wrapped to [-pi, pi), so a chunk's heading does not depend on how many
    turns the trajectory made before it.
    """
    reference = np.asarray(reference, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    dx = poses[..., 0] - reference[..., 0]
    dy = poses[..., 1] - reference[..., 1]
    c, s = np.cos(reference[..., 2]), np.sin(reference[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy, wrap_angle(poses[..., 2] - reference[..., 2])], axis=-1)


def unicycle_step(pose: np.ndarray, v: np.ndarray | float, omega: np.ndarray | float, dt: float) -> np.ndarray:
    """One explicit-Euler step of the paper's differential-drive model (Eq. 1 constraints)."""
    pose = np.asarray(pose, dtype=np.float64)
    theta = pose[..., 2]
    return np.stack(
        [pose[..., 0] + v * np.cos(theta) * dt, pose[..., 1] + v * np.sin(theta) * dt, theta + omega * dt],
        axis=-1,
    )


def arc_velocities(poses: np.ndarray, dt: float) -> np.ndarray:
    """(N, 2) unicycle velocities (v, omega) that drive each SE(2) pose of ``poses`` (N, 3) to the next one along
    a constant-curvature arc in ``dt`` seconds: the inverse of exact arc integration (a base's odometry read back
    as the velocity it moved with). The last frame, which has no next pose, repeats the one before it.
    """
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 3 or len(poses) < 2:
        raise ValueError(f"arc_velocities needs (N >= 2, 3) poses, got shape {poses.shape}")
    step = np.diff(poses, axis=0)
    turn = wrap_angle(step[:, 2])
    mid = poses[:-1, 2] + turn / 2  # an arc's chord points along its mean heading
    chord = step[:, 0] * np.cos(mid) + step[:, 1] * np.sin(mid)
    arc = chord / np.sinc(turn / (2 * np.pi))  # chord = arc * sin(turn / 2) / (turn / 2)
    velocities = np.stack([arc, turn], axis=1) / dt
    return np.vstack([velocities, velocities[-1:]])


def integrate_unicycle(start: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Poses (K, 3) reached from ``start`` by commands v[k], omega[k] applied for k = 0..K-2 (explicit Euler).

    Vectorised with cumulative sums; equals a step-by-step loop of :func:`unicycle_step` up to round-off.
    """
    start = np.asarray(start, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)[:-1]
    omega = np.asarray(omega, dtype=np.float64)[:-1]
    theta = np.concatenate([[start[2]], start[2] + np.cumsum(omega * dt)])
    x = np.concatenate([[start[0]], start[0] + np.cumsum(v * np.cos(theta[:-1]) * dt)])
    y = np.concatenate([[start[1]], start[1] + np.cumsum(v * np.sin(theta[:-1]) * dt)])
    return np.stack([x, y, theta], axis=1)


def interpolate_poses(
    times: np.ndarray, positions: np.ndarray, quats_xyzw: np.ndarray, query_times: np.ndarray
) -> np.ndarray:
    """SE(3) poses (Q, 4, 4) at ``query_times``: positions linearly, rotations by slerp.

    ``times`` must be strictly increasing and cover every query time (no extrapolation).
    """
    from scipy.spatial.transform import Slerp

    times = np.asarray(times, dtype=np.float64)
    query_times = np.asarray(query_times, dtype=np.float64)
    if times.ndim != 1 or len(times) < 2 or np.any(np.diff(times) <= 0):
        raise ValueError("interpolate_poses: times must be a strictly increasing 1-D array of >= 2 samples")
    if query_times.size and (query_times.min() < times[0] or query_times.max() > times[-1]):
        raise ValueError(
            f"interpolate_poses: queries span [{query_times.min()}, {query_times.max()}] but poses only "
            f"[{times[0]}, {times[-1]}]"
        )
    positions = np.asarray(positions, dtype=np.float64)
    out_pos = np.stack([np.interp(query_times, times, positions[:, i]) for i in range(3)], axis=-1)
    rot = Slerp(times, Rotation.from_quat(quats_xyzw))(query_times).as_matrix()
    out = np.zeros((len(query_times), 4, 4))
    out[:, :3, :3] = rot
    out[:, :3, 3] = out_pos
    out[:, 3, 3] = 1.0
    return out
