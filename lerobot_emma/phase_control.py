"""Phase-aware control at inference (EMMA, Sec. IV-C): gate the base and the arms on the predicted phase.

Kept apart from :mod:`lerobot_emma.phase` (labelling with scikit-learn) so that loading a policy imports
neither scikit-learn nor the labelling code. Phases: ``0`` manipulation, ``1`` navigation (P(nav) > 0.5).
"""

from __future__ import annotations

import numpy as np

from lerobot_emma.geometry import se2_relative, wrap_angle

__all__ = [
    "PHASE_SWITCHES",
    "REST_HEADING_RAD",
    "REST_XY_M",
    "arm_hold_mask",
    "arms_moving",
    "chunk_at_rest",
    "modulate_navigation",
]

# How the base leaves a manipulation phase (``EmmaConfig.phase_switch``).
PHASE_SWITCHES = ("ramp", "wait")
# A predicted base chunk whose last pose is this close to the current one has come to rest (navigation_latch).
REST_XY_M, REST_HEADING_RAD = 0.05, 0.1


def _nav_steps(phases: np.ndarray, k: int) -> np.ndarray:
    phases = np.asarray(phases, dtype=float)
    if phases.shape != (k,):
        raise ValueError(f"phases must have shape (K,) = ({k},) matching nav_chunk, got {phases.shape}")
    if not np.all(np.isfinite(phases)):
        raise ValueError("phases must be finite (labels 0/1 or navigation probabilities)")
    return phases > 0.5


def arm_hold_mask(phases: np.ndarray) -> np.ndarray:
    """Boolean (K,): True at navigation steps (P(nav) > 0.5), where the arms should hold their pose (IV-C)."""
    phases = np.asarray(phases, dtype=float)
    if phases.ndim != 1:
        raise ValueError(f"phases must have shape (K,), got {phases.shape}")
    return _nav_steps(phases, phases.shape[0])


def chunk_at_rest(nav_chunks: np.ndarray) -> np.ndarray:
    """Boolean (B,): the predicted base chunk (B, K, 3), poses in the current base frame, ends within
    :data:`REST_XY_M` and :data:`REST_HEADING_RAD` of where it starts (the walk predicted over)."""
    nav = np.asarray(nav_chunks, dtype=float)
    if nav.ndim != 3 or nav.shape[2] != 3:
        raise ValueError(f"nav_chunks must have shape (B, K, 3), got {nav.shape}")
    end = nav[:, -1]
    return (np.hypot(end[:, 0], end[:, 1]) < REST_XY_M) & (np.abs(wrap_angle(end[:, 2])) < REST_HEADING_RAD)


def arms_moving(joints: np.ndarray, reference: np.ndarray, steps: int, fps: float, speed: float) -> np.ndarray:
    """Boolean (B,): the predicted arm targets ``joints`` (B, K, 14) move faster than ``speed`` (rad/s; grippers in
    opening fraction/s) from the current targets ``reference`` (B, 14) over the ``steps`` executed before re-planning:
    ``max |joints[:, steps - 1] - reference| * fps / steps > speed``."""
    q, ref = np.asarray(joints, dtype=float), np.asarray(reference, dtype=float)
    if q.ndim != 3 or ref.shape != (q.shape[0], q.shape[2]) or not 1 <= steps <= q.shape[1]:
        raise ValueError(
            f"joints (B, K, J) with reference (B, J) and 1 <= steps <= K, got {q.shape}, {ref.shape}, {steps}"
        )
    return np.abs(q[:, steps - 1] - ref).max(axis=1) * fps / steps > speed


def modulate_navigation(nav_chunk: np.ndarray, phases: np.ndarray, switch: str = "ramp") -> np.ndarray:
    """Phase-aware modulation of a predicted base chunk (paper IV-C); returns a new (K, 3) array.

    ``nav_chunk`` (K, 3): future base poses (x, y, heading) in the base frame at time t, so the current pose
    is the origin (0, 0, 0) and step k is the pose at t+k+1. ``phases`` (K,): phase of each future step,
    0 manipulation / 1 navigation, or P(navigation) thresholded at 0.5 (exactly 0.5 counts as manipulation,
    the conservative choice: the base holds). ``phases[0]`` is taken as the current phase.

    * Current step manipulation: let j be the first navigation step. Steps k < j become
      ``(k+1)/(j+1) * nav[j]`` -- a linear ramp from the current pose (virtual index -1) to waypoint j, the
      heading ramping along the shortest arc, i.e. ``(k+1)/(j+1) * wrap(heading_j)``; steps >= j are left
      unchanged (``switch="ramp"``, the paper's). ``switch="wait"``: steps < j hold the current pose and steps
      >= j follow the predicted motion from waypoint j on (pose k becomes ``nav[j]^-1 * nav[k]``), so the base
      does not move before the predicted switch. Without any navigation step the whole chunk is zeros (the
      base holds still).
    * Current step navigation: each manipulation step is replaced by the last navigation-phase pose before
      it (the current navigation endpoint), x, y and heading alike; navigation steps are unchanged.

    Removes base drift from head sway during manipulation and makes phase switches smooth.
    """
    nav = np.asarray(nav_chunk, dtype=float)
    if nav.ndim != 2 or nav.shape[1] != 3 or nav.shape[0] < 1:
        raise ValueError(f"nav_chunk must have shape (K, 3) with K >= 1 (x, y, heading), got {nav.shape}")
    if not np.all(np.isfinite(nav)):
        raise ValueError("nav_chunk must be finite")
    if switch not in PHASE_SWITCHES:
        raise ValueError(f"switch must be one of {PHASE_SWITCHES}, got {switch!r}")
    is_nav = _nav_steps(phases, nav.shape[0])
    out = nav.copy()
    if not is_nav[0]:
        nav_idx = np.flatnonzero(is_nav)
        if nav_idx.size == 0:
            return np.zeros_like(nav)
        j = int(nav_idx[0])
        if switch == "wait":
            out[:j] = 0.0
            out[j:] = se2_relative(nav[j], nav[j:])
            return out
        target = nav[j].copy()
        target[2] = float(wrap_angle(target[2]))
        alpha = (np.arange(j) + 1.0) / (j + 1.0)
        out[:j] = alpha[:, None] * target[None, :]
        return out
    last = 0
    for k in range(nav.shape[0]):
        if is_nav[k]:
            last = k
        else:
            out[k] = nav[last]
    return out
