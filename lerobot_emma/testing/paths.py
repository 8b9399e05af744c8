"""Human-like ground-plane head trajectories with known structure, for tests and benchmarks.

A person walks omnidirectionally: forward along smooth curves, sidesteps, walks backwards, turns in
place and stands still, while the head yaw wanders away from the walking direction (as in the real
Aria sample, where gaze turns 60-170 degrees from the direction of travel).
"""

from __future__ import annotations

import numpy as np

from lerobot_emma.geometry import integrate_unicycle

# (name, forward speed m/s, lateral speed m/s, body turn rate rad/s)
_SEGMENTS = (
    ("walk", 1.1, 0.0, 0.0),
    ("walk_curve", 0.9, 0.0, 0.6),
    ("sidestep", 0.0, 0.4, 0.0),
    ("backwards", -0.5, 0.0, 0.0),
    ("turn_in_place", 0.0, 0.0, 1.2),
    ("stand", 0.0, 0.0, 0.0),
)


def feasible_unicycle_path(duration_s: float, fps: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A path integrated from a smooth, in-bounds (v, omega) sequence: ``(poses, v, omega)``, each of length K."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * fps))
    t = np.arange(n) / fps
    phases = rng.uniform(0, 2 * np.pi, 4)
    v = 0.7 + 0.5 * np.sin(0.31 * t + phases[0]) + 0.2 * np.sin(0.83 * t + phases[1])
    omega = 0.8 * np.sin(0.47 * t + phases[2]) + 0.3 * np.sin(1.3 * t + phases[3])
    return integrate_unicycle(np.zeros(3), v, omega, 1.0 / fps), v, omega


def omnidirectional_human_path(duration_s: float, fps: float, seed: int = 0) -> np.ndarray:
    """(K, 3) ground-plane head poses (x, y, head yaw) of an omnidirectional walker with a free-looking head."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * fps))
    dt = 1.0 / fps
    body = np.zeros((n, 3))
    k = 0
    while k < n:
        name, forward, lateral, turn = _SEGMENTS[rng.integers(len(_SEGMENTS))]
        length = min(n - k, int(rng.uniform(1.5, 5.0) * fps))
        sign = rng.choice([-1.0, 1.0])
        for i in range(k, k + length):
            prev = body[i - 1] if i > 0 else body[0]
            c, s = np.cos(prev[2]), np.sin(prev[2])
            lat = sign * lateral
            body[i] = prev + dt * np.array([c * forward - s * lat, s * forward + c * lat, sign * turn])
        k += length
    # Smooth the segment joins (people do not jump between gaits), then let the head look around.
    kernel = np.hanning(int(0.6 * fps) | 1)
    kernel /= kernel.sum()
    padded = np.pad(body, ((len(kernel) // 2, len(kernel) // 2), (0, 0)), mode="edge")
    body = np.stack([np.convolve(padded[:, j], kernel, mode="valid") for j in range(3)], axis=1)
    t = np.arange(n) * dt
    look = 0.9 * np.sin(0.21 * t + rng.uniform(0, 6.3)) + 0.5 * np.sin(0.67 * t + rng.uniform(0, 6.3))
    sway = 0.01 * np.sin(2 * np.pi * 1.8 * t)  # ~1 cm lateral head bob at step frequency
    head = body.copy()
    head[:, 0] -= sway * np.sin(body[:, 2])
    head[:, 1] += sway * np.cos(body[:, 2])
    head[:, 2] = body[:, 2] + look
    return head
