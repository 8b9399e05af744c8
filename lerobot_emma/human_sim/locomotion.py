"""Walking and turning keyframes for motion scripts: routes around tables, walks along them, turns in place.

Obstacles are ground rectangles ``(centre (2,), half sizes (2,))``; the walking body's centre keeps
:data:`CLEARANCE` from their edges. Head yaw is decoupled from the walking direction throughout: the head
leads a turn, and may glance aside while walking.
"""

from __future__ import annotations

import math

import numpy as np

from lerobot_emma.human_sim.motion import Keyframes

__all__ = ["CLEARANCE", "clearance", "route", "turn_in_place", "walk"]

CLEARANCE = 0.45  # the walking body's centre keeps this far from table edges (m)
Obstacle = tuple[np.ndarray, np.ndarray]


def clearance(a: np.ndarray, b: np.ndarray, obstacles: list[Obstacle]) -> float:
    """Smallest distance from the segment a-b to any obstacle rectangle (centre, half sizes) on the ground."""
    pts = np.asarray(a, dtype=float) + np.linspace(0.0, 1.0, 200)[:, None] * (np.asarray(b) - np.asarray(a))
    dists = [np.linalg.norm(np.maximum(np.abs(pts - c) - h, 0.0), axis=1).min() for c, h in obstacles]
    return float(min(dists, default=np.inf))


def route(start: np.ndarray, goal: np.ndarray, obstacles: list[Obstacle]) -> list[np.ndarray]:
    """A walking route: straight when clear of the obstacles, else via the nearest clear corner of one."""
    if clearance(start, goal, obstacles) >= CLEARANCE - 0.05:
        return [start, goal]
    best: list[np.ndarray] | None = None
    for c, h in obstacles:
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            w = c + np.array([sx, sy]) * (h + CLEARANCE)
            if min(clearance(start, w, obstacles), clearance(w, goal, obstacles)) < CLEARANCE - 0.06:
                continue
            length = np.linalg.norm(w - start) + np.linalg.norm(goal - w)
            if best is None or length < np.linalg.norm(best[1] - start) + np.linalg.norm(goal - best[1]):
                best = [start, w, goal]
    if best is None:
        raise RuntimeError(f"no walking route from {start} to {goal} around the tables")
    return best


def _unwrap_to(reference: float, heading: float) -> float:
    """``heading`` moved by whole turns to within pi of ``reference``."""
    return reference + float(np.angle(np.exp(1j * (heading - reference))))


def turn_in_place(
    keys: Keyframes,
    t: float,
    yaw_from: float,
    yaw_to: float,
    head_lead: float,
    turn_rate: float,
    **hold: float | np.ndarray,
) -> float:
    """Keyframes of a turn in place from ``yaw_from`` to ``yaw_to`` (unwrapped) starting at ``t``; returns its end.

    The head first turns ``head_lead`` ahead of the torso (0.4 s), leads the turn and reaches ``yaw_to`` at 75%
    of it; the torso turns at ``turn_rate`` (rad/s, plus 0.3 s). Channels in ``hold`` are keyed at their given
    value at the start and the end of the turn.
    """
    t += 0.4
    keys.set(t, head=yaw_from + head_lead, yaw=yaw_from, **hold)
    t_turn = abs(yaw_to - yaw_from) / turn_rate + 0.3
    keys.set(t + 0.75 * t_turn, head=yaw_to)
    t += t_turn
    keys.set(t, yaw=yaw_to, head=yaw_to, **hold)
    return t


def walk(
    keys: Keyframes,
    t: float,
    path: list[np.ndarray],
    yaw_start: float,
    yaw_goal: float,
    walk_speed: float,
    glance: float | None = None,
) -> tuple[float, float]:
    """Keyframes of a forward walk along ``path`` from ``t`` facing ``yaw_start``; returns (end time, end heading).

    Speed profile: accelerate, cruise, decelerate (distance fractions 0.1 / 0.5 / 0.9 at time fractions
    0.2 / 0.5 / 0.8) at ``walk_speed`` on average (plus 0.6 s); at a corner the torso turns into the next leg
    while walking; on a straight path the head glances ``glance`` rad aside in the first half; the last 40%
    turns the torso into ``yaw_goal`` (the returned end heading is it, unwrapped).
    """
    pts = np.asarray(path, dtype=float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    t_walk = float(seg.sum()) / walk_speed + 0.6
    prof_d, prof_t = np.array([0.0, 0.1, 0.5, 0.9, 1.0]), np.array([0.0, 0.2, 0.5, 0.8, 1.0])

    def point(fd: float) -> np.ndarray:
        i = min(int(np.searchsorted(cum, fd, side="right")) - 1, len(seg) - 1)
        return pts[i] + (fd - cum[i]) / (cum[i + 1] - cum[i]) * (pts[i + 1] - pts[i])

    knots = sorted({*prof_d[1:-1].tolist(), *cum[1:-1].tolist()})
    for fd in knots:
        keys.set(t + float(np.interp(fd, prof_d, prof_t)) * t_walk, xy=point(fd))
    headings = [yaw_start]
    for a, b in zip(pts[1:-1], pts[2:], strict=True):
        headings.append(_unwrap_to(headings[-1], math.atan2(b[1] - a[1], b[0] - a[0])))
    yaw_end = _unwrap_to(headings[-1], yaw_goal)
    turns: list[tuple[float, float, float]] = []  # (time, torso yaw, head yaw)
    for i, fd in enumerate(cum[1:-1]):  # turn into the next leg around each corner
        tc = t + float(np.interp(fd, prof_d, prof_t)) * t_walk
        turns += [(tc - 0.5, headings[i], headings[i]), (tc + 0.5, headings[i + 1], headings[i + 1])]
    t_final = t + 0.6 * t_walk
    turns = [kk for kk in turns if t + 0.05 < kk[0] < t_final - 0.2]
    if glance is not None and len(pts) == 2:
        turns += [(t + 0.25 * t_walk, yaw_start, yaw_start), (t + 0.42 * t_walk, yaw_start, yaw_start + glance)]
    turns.sort()
    for tk, yb, yh in turns:
        keys.set(tk, yaw=yb, head=yh)
    keys.set(t_final, yaw=headings[-1], head=headings[-1])
    keys.set(t + t_walk, xy=pts[-1], yaw=yaw_end, head=yaw_end)
    return t + t_walk, yaw_end
