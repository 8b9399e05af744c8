"""One rule for every 16-D robot command (``schema.ROBOT_COMMAND_NAMES``): the env, ``emma_sim`` and ``emma``.

A command holding a value that is not finite, or that lies beyond a limit by more than :data:`LIMIT_MARGIN` of
that limit's range, is rejected (:class:`CommandRejected`, naming every such value); any other command is
clamped to the limits: the ViperX joint limits, gripper opening [0, 1], |v| <= 1.6 m/s, |omega| <= 1.5 rad/s.
So a policy that is slightly out of range still runs, and one that is faulty (NaN, degrees for radians, a
runaway base command) shows as faulty instead of driving at a limit.
"""

from __future__ import annotations

import numpy as np

from lerobot_emma import schema
from lerobot_emma.embodiment import viperx
from lerobot_emma.embodiment.base import MAX_ANGULAR_VELOCITY, MAX_LINEAR_VELOCITY

#: Tolerance beyond a limit, as a fraction of the limit's range (hi - lo), within which a value is clamped.
LIMIT_MARGIN = 0.05

COMMAND_LOWER = np.concatenate([viperx.ARM_JOINT_LOWER, [0.0]] * 2 + [[-MAX_LINEAR_VELOCITY, -MAX_ANGULAR_VELOCITY]])
COMMAND_UPPER = np.concatenate([viperx.ARM_JOINT_UPPER, [1.0]] * 2 + [[MAX_LINEAR_VELOCITY, MAX_ANGULAR_VELOCITY]])


class CommandRejected(ValueError):
    """A robot command that is not finite or too far beyond a limit; nothing of it was executed."""


def beyond_limits(values: np.ndarray, margin: float = LIMIT_MARGIN) -> np.ndarray:
    """(..., 16) True where a command value is not finite or beyond its limit by more than ``margin`` of its range."""
    slack = margin * (COMMAND_UPPER - COMMAND_LOWER)
    with np.errstate(invalid="ignore"):
        return ~np.isfinite(values) | (values < COMMAND_LOWER - slack) | (values > COMMAND_UPPER + slack)


def check_command(command: np.ndarray, margin: float = LIMIT_MARGIN) -> np.ndarray:
    """The command clamped to the limits (float64, shape (16,)), or :class:`CommandRejected` (ValueError: shape)."""
    values = np.asarray(command, dtype=np.float64).reshape(-1)
    names = schema.ROBOT_COMMAND_NAMES
    if values.shape != (len(names),):
        raise ValueError(f"robot command must have {len(names)} values {names}, got shape {values.shape}")
    bad = beyond_limits(values, margin)
    if bad.any():
        detail = ", ".join(
            f"{names[i]}={values[i]:.4g} (limits [{COMMAND_LOWER[i]:.4g}, {COMMAND_UPPER[i]:.4g}])"
            for i in np.flatnonzero(bad)
        )
        raise CommandRejected(
            f"rejected robot command: {detail}; values must be finite and within {100 * margin:.0f}% of the limit "
            "range beyond a limit (radians, gripper opening [0, 1], m/s, rad/s)"
        )
    return np.clip(values, COMMAND_LOWER, COMMAND_UPPER)
