"""Tests for the ViperX 300s parameter table and forward kinematics.

Expected values are worked out by hand from the published link lengths (vx300s.urdf.xacro), not by
calling the implementation:

    shoulder axis height     h  = 0.079 + 0.04805        = 0.12705
    elbow axis               e  = (0.05955, 0, 0.12705 + 0.3) = (0.05955, 0, 0.42705)
    wrist_angle axis x       xw = 0.05955 + 0.2 + 0.1    = 0.35955
    EE at home               p0 = (0.536494, 0, 0.42705)
    elbow -> EE lever        0.536494 - 0.05955          = 0.476944 (along x)
    wrist_angle -> EE lever  0.536494 - 0.35955          = 0.176944 (along x)

Rotations about +y by t map (x, z) -> (x cos t + z sin t, -x sin t + z cos t).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lerobot_emma.embodiment import viperx as vx

DEG = np.pi / 180.0


def _q(**kw: float) -> np.ndarray:
    q = np.zeros(6)
    for k, val in kw.items():
        q[vx.ARM_JOINT_NAMES.index(k)] = val
    return q


def _rot(axis: str, angle: float) -> np.ndarray:
    """Rotation by ``angle`` rad about one axis, from scipy (independent of the code under test)."""
    return Rotation.from_euler(axis, angle).as_matrix()


# ---------------------------------------------------------------- published constants


def test_published_constants_verbatim() -> None:
    # Interbotix mr_descriptions.py, class vx300s (Slist is given transposed there).
    slist_t = np.array(
        [
            [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, -0.12705, 0.0, 0.0],
            [0.0, 1.0, 0.0, -0.42705, 0.0, 0.05955],
            [1.0, 0.0, 0.0, 0.0, 0.42705, 0.0],
            [0.0, 1.0, 0.0, -0.42705, 0.0, 0.35955],
            [1.0, 0.0, 0.0, 0.0, 0.42705, 0.0],
        ]
    )
    m = np.array([[1.0, 0, 0, 0.536494], [0, 1.0, 0, 0], [0, 0, 1.0, 0.42705], [0, 0, 0, 1.0]])
    np.testing.assert_array_equal(vx.SCREW_AXES, slist_t)
    np.testing.assert_array_equal(vx.HOME_POSE, m)
    assert not vx.SCREW_AXES.flags.writeable


def test_urdf_chain_sums_to_home_pose() -> None:
    # Two independent published sources agree: URDF joint origins + fixed EE offsets == M.
    total = vx.JOINT_ORIGIN_OFFSETS.sum(axis=0) + vx.EE_ARM_OFFSET + vx.FINGERS_OFFSET + vx.EE_GRIPPER_OFFSET
    np.testing.assert_allclose(total, [0.536494, 0.0, 0.42705], atol=1e-12)


def test_joint_table() -> None:
    assert vx.ARM_JOINT_NAMES == ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
    assert vx.JOINT_NAMES == (*vx.ARM_JOINT_NAMES, "gripper")
    assert tuple(j.name for j in vx.JOINTS) == vx.JOINT_NAMES
    ids = {j.name: j.servo_ids for j in vx.JOINTS}
    # vx300s.yaml motor config.
    assert ids == {
        "waist": (1,),
        "shoulder": (2, 3),
        "elbow": (4, 5),
        "forearm_roll": (6,),
        "wrist_angle": (7,),
        "wrist_rotate": (8,),
        "gripper": (9,),
    }
    by = {j.name: j for j in vx.JOINTS}
    assert by["shoulder"].shadow_reversed and by["elbow"].shadow_reversed
    assert by["shoulder"].drive_modes == (1, 0) and by["elbow"].drive_modes == (1, 0)
    assert not any(by[n].shadow_reversed for n in ("waist", "forearm_roll", "wrist_angle", "wrist_rotate"))
    assert {j.servo_model for j in vx.ARM_JOINTS[:5]} == {"XM540-W270"}
    assert by["wrist_rotate"].servo_model == by["gripper"].servo_model == "XM430-W350"
    # URDF limits in degrees.
    assert by["shoulder"].lower == pytest.approx(-106 * DEG)
    assert by["shoulder"].upper == pytest.approx(72 * DEG)
    assert by["elbow"].lower == pytest.approx(-101 * DEG) and by["elbow"].upper == pytest.approx(92 * DEG)
    assert by["wrist_angle"].lower == pytest.approx(-107 * DEG)
    assert by["wrist_angle"].upper == pytest.approx(128 * DEG)
    assert by["waist"].upper == pytest.approx(np.pi, abs=1e-4)
    with pytest.raises(AttributeError):
        by["waist"].lower = 0.0  # type: ignore[misc]
    # The yaml sleep pose must itself be reachable.
    assert bool(vx.check_limits(vx.SLEEP_POSE))


# ---------------------------------------------------------------- forward kinematics


def test_fk_home_equals_m() -> None:
    np.testing.assert_allclose(vx.forward_kinematics(np.zeros(6)), vx.HOME_POSE, atol=1e-12)


def test_fk_waist_90() -> None:
    # Rotating about the vertical waist axis (through the origin) maps (x, 0, z) -> (0, x, z).
    t = vx.forward_kinematics(_q(waist=90 * DEG))
    np.testing.assert_allclose(t[:3, 3], [0.0, 0.536494, 0.42705], atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], _rot("z", np.pi / 2), atol=1e-12)


def test_fk_elbow_minus_90_points_forearm_up() -> None:
    # Forearm lever (0.476944, 0, 0) about the elbow axis by -90 deg -> (0, 0, 0.476944).
    # EE = (0.05955, 0, 0.42705 + 0.476944) = (0.05955, 0, 0.903994); gripper x-axis points up.
    t = vx.forward_kinematics(_q(elbow=-90 * DEG))
    np.testing.assert_allclose(t[:3, 3], [0.05955, 0.0, 0.903994], atol=1e-12)
    np.testing.assert_allclose(t[:3, 0], [0.0, 0.0, 1.0], atol=1e-12)


def test_fk_shoulder_minus_90() -> None:
    # Lever from the shoulder axis (0, 0, 0.12705) to the EE: (0.536494, 0, 0.3).
    # Ry(-90): (x, z) -> (-z, x) = (-0.3, 0.536494); EE = (-0.3, 0, 0.12705 + 0.536494) = (-0.3, 0, 0.663544).
    t = vx.forward_kinematics(_q(shoulder=-90 * DEG))
    np.testing.assert_allclose(t[:3, 3], [-0.3, 0.0, 0.663544], atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], _rot("y", -np.pi / 2), atol=1e-12)


def test_fk_shoulder_minus_90_elbow_plus_90() -> None:
    # Upper arm (0.05955, 0, 0.3) rotated by Ry(-90) -> (-0.3, 0, 0.05955): elbow at (-0.3, 0, 0.1866).
    # The forearm's net rotation is Ry(-90 + 90) = I, so EE = (-0.3 + 0.476944, 0, 0.1866).
    t = vx.forward_kinematics(_q(shoulder=-90 * DEG, elbow=90 * DEG))
    np.testing.assert_allclose(t[:3, 3], [0.176944, 0.0, 0.1866], atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], np.eye(3), atol=1e-12)


def test_fk_wrist_angle_plus_90_points_down() -> None:
    # Lever (0.176944, 0, 0) about the wrist_angle axis at (0.35955, 0, 0.42705) by +90 deg
    # -> (0, 0, -0.176944); EE = (0.35955, 0, 0.250106), gripper x-axis points down.
    t = vx.forward_kinematics(_q(wrist_angle=90 * DEG))
    np.testing.assert_allclose(t[:3, 3], [0.35955, 0.0, 0.250106], atol=1e-12)
    np.testing.assert_allclose(t[:3, 0], [0.0, 0.0, -1.0], atol=1e-12)


def test_fk_forearm_roll_then_wrist_angle() -> None:
    # forearm_roll +90 deg (about +x) turns the wrist_angle axis from +y to +z; wrist_angle +90 deg then
    # swings the 0.176944 lever from +x to +y: EE = (0.35955, 0.176944, 0.42705).
    t = vx.forward_kinematics(_q(forearm_roll=90 * DEG, wrist_angle=90 * DEG))
    np.testing.assert_allclose(t[:3, 3], [0.35955, 0.176944, 0.42705], atol=1e-12)


@pytest.mark.parametrize("joint", ["forearm_roll", "wrist_rotate"])
@pytest.mark.parametrize("angle", [-2.0, 0.7, 3.0])
def test_fk_roll_joints_keep_position(joint: str, angle: float) -> None:
    # Both roll axes are the line y = 0, z = 0.42705 along x, which passes through the EE.
    t = vx.forward_kinematics(_q(**{joint: angle}))
    np.testing.assert_allclose(t[:3, 3], [0.536494, 0.0, 0.42705], atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], _rot("x", angle), atol=1e-12)


def test_fk_rotation_is_proper_and_batched_matches_loop() -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(vx.ARM_JOINT_LOWER, vx.ARM_JOINT_UPPER, size=(4, 5, 6))
    t = vx.forward_kinematics(q)
    assert t.shape == (4, 5, 4, 4)
    for idx in np.ndindex(4, 5):
        np.testing.assert_allclose(t[idx], vx.forward_kinematics(q[idx]), atol=1e-12)
    r = t[..., :3, :3]
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    np.testing.assert_allclose(t[..., 3, :], np.broadcast_to([0, 0, 0, 1.0], (4, 5, 4)), atol=0)
    p = vx.ee_position(q)
    assert p.shape == (4, 5, 3)
    np.testing.assert_allclose(p, t[..., :3, 3])
    # Triangle inequality: |shoulder -> EE| <= |upper arm (0.05955, 0.3)| + |elbow -> EE| (0.476944).
    d = np.linalg.norm(p - np.array([0, 0, 0.12705]), axis=-1)
    assert np.all(d <= np.hypot(0.05955, 0.3) + 0.476944 + 1e-9)


def _urdf_chain_fk(q: np.ndarray) -> np.ndarray:
    """Independent FK: walk the vx300s.urdf.xacro joint chain (origin xyz, then rotate about local axis)."""
    chain = [  # (origin xyz from the URDF, local axis)
        ((0, 0, 0.079), "z"),
        ((0, 0, 0.04805), "y"),
        ((0.05955, 0, 0.3), "y"),
        ((0.2, 0, 0), "x"),
        ((0.1, 0, 0), "y"),
        ((0.069744, 0, 0), "x"),
    ]
    t = np.eye(4)
    for (xyz, axis), angle in zip(chain, q, strict=True):
        step = np.eye(4)
        step[:3, 3] = xyz
        step[:3, :3] = _rot(axis, angle)
        t = t @ step
    ee = np.eye(4)
    ee[0, 3] = 0.042825 + 0.025875 + 0.0385  # ee_arm + ee_bar + ee_gripper
    return t @ ee


def test_fk_matches_urdf_chain() -> None:
    rng = np.random.default_rng(1)
    for q in rng.uniform(-np.pi, np.pi, size=(50, 6)):
        np.testing.assert_allclose(vx.forward_kinematics(q), _urdf_chain_fk(q), atol=1e-12)


def test_fk_accepts_lists_and_empty_batch() -> None:
    np.testing.assert_allclose(vx.ee_position([0, 0, 0, 0, 0, 0]), [0.536494, 0, 0.42705])
    assert vx.forward_kinematics(np.zeros((0, 6))).shape == (0, 4, 4)


_BAD_SHAPES = [np.zeros(5), np.zeros(7), np.zeros((3, 7)), np.float64(0.0), np.zeros((6, 1))]


@pytest.mark.parametrize("bad", _BAD_SHAPES)
def test_fk_bad_shape_raises(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="shape"):
        vx.forward_kinematics(bad)


@pytest.mark.parametrize("val", [np.nan, np.inf])
def test_fk_nonfinite_raises(val: float) -> None:
    q = np.zeros((2, 6))
    q[1, 3] = val
    with pytest.raises(ValueError, match="NaN"):
        vx.forward_kinematics(q)
    with pytest.raises(ValueError):
        vx.ee_position(q)


# ---------------------------------------------------------------- joint frames


def test_joint_frames_reproduce_screw_axes() -> None:
    frames = vx.joint_frames_at_home()
    assert tuple(f.name for f in frames) == vx.ARM_JOINT_NAMES
    # Cumulative URDF joint origins, by hand.
    expected_points = [
        [0.0, 0.0, 0.079],
        [0.0, 0.0, 0.12705],
        [0.05955, 0.0, 0.42705],
        [0.25955, 0.0, 0.42705],
        [0.35955, 0.0, 0.42705],
        [0.429294, 0.0, 0.42705],
    ]
    expected_axes = [[0, 0, 1], [0, 1, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0]]
    for f, p, w, s in zip(frames, expected_points, expected_axes, vx.SCREW_AXES, strict=True):
        np.testing.assert_allclose(f.point, p, atol=1e-12)
        np.testing.assert_allclose(f.axis, w, atol=0)
        np.testing.assert_allclose(np.linalg.norm(f.axis), 1.0)
        np.testing.assert_allclose(np.concatenate([f.axis, -np.cross(f.axis, f.point)]), s, atol=1e-12)


# ---------------------------------------------------------------- gripper


def test_gripper_endpoints() -> None:
    assert float(vx.gripper_opening_from_joint(-0.6213)) == pytest.approx(0.0)
    assert float(vx.gripper_opening_from_joint(1.4910)) == pytest.approx(1.0)
    assert float(vx.gripper_joint_from_opening(0.0)) == pytest.approx(-0.6213)
    assert float(vx.gripper_joint_from_opening(1.0)) == pytest.approx(1.4910)
    assert float(vx.gripper_finger_position_from_opening(0.0)) == pytest.approx(0.01844)
    assert float(vx.gripper_finger_position_from_opening(1.0)) == pytest.approx(0.05800)
    assert float(vx.gripper_opening_from_finger_position(0.05800)) == pytest.approx(1.0)
    # Midpoint of the ALOHA range: (1.4910 - 0.6213) / 2 = 0.43485 rad <-> 0.5.
    assert float(vx.gripper_opening_from_joint(0.43485)) == pytest.approx(0.5)


def test_gripper_round_trip_and_clipping() -> None:
    x = np.linspace(0.0, 1.0, 11).reshape(11, 1) * np.ones((1, 3))
    np.testing.assert_allclose(vx.gripper_opening_from_joint(vx.gripper_joint_from_opening(x)), x, atol=1e-12)
    np.testing.assert_allclose(
        vx.gripper_opening_from_finger_position(vx.gripper_finger_position_from_opening(x)), x, atol=1e-12
    )
    assert vx.gripper_opening_from_joint(x).shape == (11, 3)
    np.testing.assert_array_equal(vx.gripper_opening_from_joint([-5.0, 5.0]), [0.0, 1.0])
    np.testing.assert_allclose(vx.gripper_joint_from_opening([-1.0, 2.0]), [-0.6213, 1.4910])
    with pytest.raises(ValueError, match="NaN"):
        vx.gripper_opening_from_joint([0.0, np.nan])
    with pytest.raises(ValueError):
        vx.gripper_joint_from_opening(np.nan)


# ---------------------------------------------------------------- limits


def test_check_and_clip_limits() -> None:
    assert bool(vx.check_limits(np.zeros(6)))
    assert bool(vx.check_limits(np.zeros(7)))
    q = np.zeros((3, 6))
    q[1, 1] = 80 * DEG  # shoulder upper limit is 72 deg
    q[2, 4] = -110 * DEG  # wrist_angle lower limit is -107 deg
    np.testing.assert_array_equal(vx.check_limits(q), [True, False, False])
    c = vx.clip_to_limits(q)
    assert c[1, 1] == pytest.approx(72 * DEG) and c[2, 4] == pytest.approx(-107 * DEG)
    assert np.all(vx.check_limits(c))
    assert bool(vx.check_limits(q[1], tol=10 * DEG))
    g = np.zeros(7)
    g[6] = 2.0  # beyond the open gripper angle 1.4910
    assert not bool(vx.check_limits(g))
    assert vx.clip_to_limits(g)[6] == pytest.approx(1.4910)
    with pytest.raises(ValueError, match="shape"):
        vx.check_limits(np.zeros(5))
    with pytest.raises(ValueError, match="NaN"):
        vx.clip_to_limits(np.full(6, np.nan))
