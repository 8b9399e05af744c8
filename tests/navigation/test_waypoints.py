"""Tests of the displacement-based egocentric waypoint history (paper IV-A.2) with hand-worked walks."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_emma.schema import WAYPOINT_HISTORY
from lerobot_emma.waypoints import D_THRESH, WaypointHistory, waypoint_history

FPS = 30
PAPER_SPACING = 0.5  # the hand-worked walks below use the paper's example spacing, not the project default


def straight_walk(speed: float, distance: float, heading: float = 0.0, axis: int = 0) -> np.ndarray:
    """Poses walking ``distance`` metres along world x (axis 0) or y (axis 1) at ``speed`` m/s, sampled at 30 fps.

    Positions are (k * speed) / fps, exact binary fractions at every multiple of 0.5 m for the speeds used.
    """
    n = round(distance * FPS / abs(speed)) + 1
    poses = np.zeros((n, 3))
    poses[:, axis] = np.sign(speed) * (np.arange(n) * abs(speed)) / FPS
    poses[:, 2] = heading
    return poses


def test_defaults() -> None:
    assert D_THRESH == 0.2
    assert WaypointHistory().history == WAYPOINT_HISTORY == 10


def test_the_persons_back_step_from_the_table_leaves_waypoints() -> None:
    # The simulated person steps back 0.45 m after the pick: at the paper's 0.5 m nothing is recorded and the history
    # is a walker's just past a waypoint; at the default spacing it shows the step.
    poses = straight_walk(-0.5, 0.45)
    np.testing.assert_allclose(waypoint_history(poses, history=3, d_thresh=PAPER_SPACING)[-1, :, 0], 0.45, atol=1e-9)
    np.testing.assert_allclose(waypoint_history(poses, history=3)[-1, :, 0], [0.05, 0.25, 0.45], atol=1e-9)


def test_straight_walk_waypoints_every_half_metre() -> None:
    poses = straight_walk(0.5, 3.0)
    out = waypoint_history(poses, d_thresh=PAPER_SPACING)
    assert out.shape == (len(poses), 10, 3)
    # 2.5 m walked: waypoints at 0, 0.5, ..., 2.5 m, the newest being the current pose; the 4 older slots pad
    k = 150
    assert poses[k, 0] == 2.5
    expected = np.zeros((10, 3))
    expected[:6, 0] = [0.0, -0.5, -1.0, -1.5, -2.0, -2.5]
    expected[6:, 0] = -2.5
    np.testing.assert_allclose(out[k], expected, atol=1e-12)
    # 0.2 m further on the newest waypoint is 0.2 m behind
    k = 162
    assert poses[k, 0] == pytest.approx(2.7)
    expected[:6, 0] = [-0.2, -0.7, -1.2, -1.7, -2.2, -2.7]
    expected[6:, 0] = -2.7
    np.testing.assert_allclose(out[k], expected, atol=1e-12)
    # after 3 m: seven waypoints
    np.testing.assert_allclose(out[-1, :, 0], [0.0, -0.5, -1.0, -1.5, -2.0, -2.5, -3.0, -3.0, -3.0, -3.0], atol=1e-12)
    np.testing.assert_allclose(out[..., 1:], 0.0, atol=1e-12)


def test_just_below_threshold_records_no_waypoint() -> None:
    out = waypoint_history(
        np.array([[0.0, 0.0, 0.0], [0.49, 0.0, 0.0], [0.5, 0.0, 0.0]]), history=3, d_thresh=PAPER_SPACING
    )
    np.testing.assert_allclose(out[1, :, 0], [-0.49, -0.49, -0.49])
    np.testing.assert_allclose(out[2, :, 0], [0.0, -0.5, -0.5])  # >= d_thresh records


def test_waypoints_are_speed_invariant() -> None:
    slow = straight_walk(0.5, 3.0)
    fast = straight_walk(1.5, 3.0)
    assert len(slow) == 181 and len(fast) == 61
    np.testing.assert_array_equal(slow[::3], fast)  # the same path, three times as many frames when slow
    out_slow, out_fast = waypoint_history(slow, d_thresh=PAPER_SPACING), waypoint_history(fast, d_thresh=PAPER_SPACING)
    np.testing.assert_array_equal(out_slow[::3], out_fast)
    # the same set of recorded waypoint positions (world x = current x + ego x, heading 0)
    for out, poses in ((out_slow, slow), (out_fast, fast)):
        world_x = np.unique(np.round(out[-1, :, 0] + poses[-1, 0], 12))
        np.testing.assert_allclose(world_x, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0], atol=1e-12)


def test_walk_along_y_is_expressed_in_ego_frame() -> None:
    # walking along world +y facing +y: earlier waypoints are behind, i.e. at negative ego x
    poses = straight_walk(1.5, 1.0, heading=np.pi / 2, axis=1)
    out = waypoint_history(poses, history=4, d_thresh=PAPER_SPACING)
    np.testing.assert_allclose(
        out[-1], [[0.0, 0.0, 0.0], [-0.5, 0.0, 0.0], [-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], atol=1e-12
    )


def test_walking_backwards_records_waypoints_ahead() -> None:
    poses = straight_walk(-0.5, 1.0)  # facing +x, stepping backwards along -x
    out = waypoint_history(poses, history=3, d_thresh=PAPER_SPACING)
    np.testing.assert_allclose(out[-1], [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]], atol=1e-12)


def test_padding_repeats_the_start_pose() -> None:
    start = np.array([2.0, -1.0, 0.7])
    out = waypoint_history(start[None], history=5, d_thresh=PAPER_SPACING)
    np.testing.assert_allclose(out, np.zeros((1, 5, 3)), atol=1e-12)
    # 0.1 m ahead (along the heading), nothing recorded yet: every slot is the start pose, 0.1 m behind
    ahead = start + [0.1 * np.cos(0.7), 0.1 * np.sin(0.7), 0.0]
    out = waypoint_history(np.stack([start, ahead]), history=5, d_thresh=PAPER_SPACING)
    np.testing.assert_allclose(out[1], np.tile([-0.1, 0.0, 0.0], (5, 1)), atol=1e-12)
    # the same as a base that stood still at the start before the episode
    still = waypoint_history(np.stack([start] * 6 + [ahead]), history=5, d_thresh=PAPER_SPACING)
    np.testing.assert_allclose(still[-1], out[1], atol=1e-12)


def test_jitter_below_threshold_adds_nothing() -> None:
    x = 0.2 * np.sin(np.linspace(0.0, 20.0, 200))
    poses = np.column_stack([x, 0.1 * np.cos(np.linspace(0.0, 13.0, 200)) - 0.1, np.zeros(200)])
    out = waypoint_history(poses, history=4, d_thresh=PAPER_SPACING)
    # the only waypoint is the start (0, 0): every slot equals it, seen from the current pose
    np.testing.assert_allclose(out, np.repeat(-poses[:, None, :], 4, axis=1), atol=1e-12)


def test_turning_in_place_adds_no_waypoint_but_rotates_history() -> None:
    thetas = np.linspace(0.0, 4 * np.pi, 121)
    poses = np.column_stack([np.full(121, 1.0), np.full(121, 2.0), thetas])
    out = waypoint_history(poses, history=3, d_thresh=PAPER_SPACING)
    np.testing.assert_allclose(out[..., :2], 0.0, atol=1e-12)
    rel = out[..., 2]
    expected = np.mod(-thetas + np.pi, 2 * np.pi) - np.pi
    diff = np.mod(rel - expected[:, None] + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(diff, 0.0, atol=1e-9)
    assert np.all(rel >= -np.pi) and np.all(rel < np.pi)

    # walk 1 m along +x, then turn left by 90 deg in place: the path walked (behind the old heading) now lies
    # on the ego frame's +y (left) side, and the waypoints' headings are -90 deg relative to the new one
    walk = straight_walk(0.5, 1.0)
    turn = np.column_stack([np.full(31, 1.0), np.zeros(31), np.linspace(0.0, np.pi / 2, 31)])
    out = waypoint_history(np.concatenate([walk, turn[1:]]), history=4, d_thresh=PAPER_SPACING)
    expected = [[0.0, 0.0, -np.pi / 2], [0.0, 0.5, -np.pi / 2], [0.0, 1.0, -np.pi / 2], [0.0, 1.0, -np.pi / 2]]
    np.testing.assert_allclose(out[-1], expected, atol=1e-12)
    before_turn = out[len(walk) - 1]
    np.testing.assert_allclose(before_turn[:, 0], [0.0, -0.5, -1.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(before_turn[:, 1:], 0.0, atol=1e-12)


def test_oldest_waypoints_drop_out_of_a_full_history() -> None:
    out = waypoint_history(straight_walk(1.5, 2.5), history=3, d_thresh=PAPER_SPACING)
    np.testing.assert_allclose(out[-1, :, 0], [0.0, -0.5, -1.0], atol=1e-12)


def test_other_threshold() -> None:
    out = waypoint_history(straight_walk(1.5, 3.0), history=5, d_thresh=1.0)
    np.testing.assert_allclose(out[-1, :, 0], [0.0, -1.0, -2.0, -3.0, -3.0], atol=1e-12)
    out = waypoint_history(straight_walk(1.5, 3.0), history=5, d_thresh=0.25)
    np.testing.assert_allclose(out[-1, :, 0], [0.0, -0.25, -0.5, -0.75, -1.0], atol=1e-12)


def test_streaming_equals_batch() -> None:
    rng = np.random.default_rng(0)
    n = 400
    heading = np.cumsum(rng.normal(0.0, 0.05, n)) + 3.0
    speed = rng.uniform(0.0, 1.6, n)
    xy = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * (speed / FPS)[:, None], axis=0)
    poses = np.column_stack([xy, heading])
    batch = waypoint_history(poses, history=6, d_thresh=0.4)
    tracker = WaypointHistory(history=6, d_thresh=0.4)
    for _ in range(2):  # the second episode after reset() is the same as the first
        tracker.reset()
        stream = np.stack([tracker.update(p) for p in poses])
        np.testing.assert_array_equal(stream, batch)
    assert stream.shape == (n, 6, 3)


def test_empty_episode() -> None:
    out = waypoint_history(np.zeros((0, 3)), history=4)
    assert out.shape == (0, 4, 3)


@pytest.mark.parametrize("history", [0, -1])
def test_rejects_bad_history(history: int) -> None:
    with pytest.raises(ValueError):
        WaypointHistory(history=history)
    with pytest.raises(ValueError):
        waypoint_history(np.zeros((2, 3)), history=history)


@pytest.mark.parametrize("d_thresh", [0.0, -0.5, float("nan"), float("inf")])
def test_rejects_bad_threshold(d_thresh: float) -> None:
    with pytest.raises(ValueError):
        WaypointHistory(d_thresh=d_thresh)


@pytest.mark.parametrize("shape", [(5, 2), (3,), (5, 3, 1), (5, 4)])
def test_rejects_bad_pose_arrays(shape) -> None:
    with pytest.raises(ValueError):
        waypoint_history(np.zeros(shape))


@pytest.mark.parametrize("pose", [[0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [np.nan, 0.0, 0.0], [0.0, 0.0, np.inf]])
def test_update_rejects_bad_pose(pose) -> None:
    tracker = WaypointHistory()
    tracker.update(np.zeros(3))
    with pytest.raises(ValueError):
        tracker.update(np.array(pose))


def test_batch_rejects_non_finite_pose() -> None:
    with pytest.raises(ValueError):
        waypoint_history(np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]))
