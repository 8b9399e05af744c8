"""Displacement-based egocentric waypoint history (paper IV-A.2).

A waypoint is recorded at the first pose of an episode and then each time the base has moved at least
``d_thresh`` from the last recorded waypoint, which makes the history speed-invariant: the same path
walked slowly or fast gives the same waypoints. At each frame the ``history`` newest waypoints (newest
first, the current frame's pose included when it was just recorded) are expressed in the ego frame at
that frame.

Padding: until ``history`` waypoints exist, the missing (older) slots repeat the oldest waypoint, the
pose at which the episode started, as if the base had stood there before the episode began. A robot
that has not moved and a human who has not walked therefore see the same history. The streaming
:class:`WaypointHistory` (used by the env and the robots at run time) and the batch
:func:`waypoint_history` (used by the converters) are one implementation.
"""

from __future__ import annotations

import numpy as np

from lerobot_emma.geometry import se2_relative
from lerobot_emma.schema import WAYPOINT_HISTORY

# Metres between waypoints (the paper's example is 0.5). The simulated person's first navigation move is a 0.45 m
# back step from the table: at 0.5 m it left no waypoint, so a robot whose base had crept 5 cm forward from where it
# picked had the history of a person walking on past a waypoint, and the navigation head drove on (run 15).
D_THRESH = 0.2


class WaypointHistory:
    """Streaming waypoint history: ``reset`` at the start of an episode, then ``update`` once per frame."""

    def __init__(self, history: int = WAYPOINT_HISTORY, d_thresh: float = D_THRESH):
        if history < 1:
            raise ValueError(f"waypoint history length must be >= 1, got {history}")
        if not (np.isfinite(d_thresh) and d_thresh > 0):
            raise ValueError(f"d_thresh must be a positive distance in metres, got {d_thresh!r}")
        self.history = history
        self.d_thresh = d_thresh
        self._waypoints: list[np.ndarray] = []

    def reset(self) -> None:
        self._waypoints = []

    def update(self, pose: np.ndarray) -> np.ndarray:
        """Add the world pose (x, y, heading) of this frame; return the (history, 3) ego-frame waypoints."""
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (3,) or not np.isfinite(pose).all():
            raise ValueError(f"base pose must be a finite (x, y, heading) triple, got {pose!r}")
        if not self._waypoints or np.hypot(*(pose[:2] - self._waypoints[-1][:2])) >= self.d_thresh:
            self._waypoints.append(pose)
            del self._waypoints[: -self.history]
        newest_first = self._waypoints[::-1]
        newest_first += [self._waypoints[0]] * (self.history - len(newest_first))
        return se2_relative(pose, np.stack(newest_first))


def waypoint_history(poses: np.ndarray, history: int = WAYPOINT_HISTORY, d_thresh: float = D_THRESH) -> np.ndarray:
    """(N, history, 3) ego-frame waypoint histories for an episode's (N, 3) world poses."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3) = (x, y, heading), got {poses.shape}")
    tracker = WaypointHistory(history, d_thresh)
    return np.stack([tracker.update(pose) for pose in poses]) if len(poses) else np.zeros((0, history, 3))
