"""Scripted human motion: keyframed channels, the person they describe, and the registry of task scripts.

A task's motion script (one module per task in :mod:`lerobot_emma.human_sim.motions`) subclasses
:class:`MotionScript` and registers itself with :func:`register_motion`. It reads what it needs from the
compiled scene (:class:`SceneContext`), sets keyframes with :class:`Keyframes` (walking and turning with the
helpers of :mod:`lerobot_emma.human_sim.locomotion`), names its segments with their phase labels, and says
where the objects it moves are (:meth:`MotionScript.objects_at`) and what else its ground truth records
(:meth:`MotionScript.truth`). The base class turns the keyframes into the demonstrator at any time.

Channels, each interpolated with monotone C1 PCHIP (flat at holds): ``xy`` (body position on the ground),
``yaw`` (torso heading), ``head`` (head yaw, decoupled from the torso), ``pitch`` (head pitch, down > 0),
``lh`` / ``rh`` (palm centres in the body frame: x forward, y left, z up from the ground).
Gait: the head bobs and sways with the distance walked; an idle (low) hand swings; a low-frequency sway is
always on. Objects are posed kinematically (the person's hands may carry them; the robot's never do).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

import mujoco
import numpy as np
from scipy.interpolate import PchipInterpolator

from lerobot_emma.envs import scene as task_scene
from lerobot_emma.human_sim.body import NECK_TO_EYE, PALM_TO_WRIST
from lerobot_emma.human_sim.config import HumanDemoConfig

__all__ = [
    "MANIPULATION",
    "NAVIGATION",
    "Keyframes",
    "MotionScript",
    "MotionState",
    "SceneContext",
    "Segment",
    "TaskTruth",
    "camera_rotation",
    "motion_script",
    "motion_tasks",
    "register_motion",
    "rz",
    "to_body_frame",
]

MANIPULATION, NAVIGATION = 0, 1  # the schema's phase labels
STEP_LENGTH = 0.65  # m per step: head bob period


@dataclass(frozen=True)
class Segment:
    """One scripted segment: name, phase label (0 manipulation, 1 navigation), start/end seconds."""

    name: str
    phase: int
    start: float
    end: float


@dataclass
class MotionState:
    """The demonstrator at times t (N,): world-frame poses; hands stacked (left, right)."""

    t: np.ndarray
    body: np.ndarray  # (N, 3) ground pose x, y, torso heading
    eye: np.ndarray  # (N, 3) camera centre
    R_world_camera: np.ndarray  # (N, 3, 3) upright OpenCV camera
    head_yaw: np.ndarray  # (N,) optical-axis heading
    palm: np.ndarray  # (N, 2, 3)
    wrist: np.ndarray  # (N, 2, 3)
    palm_normal: np.ndarray  # (N, 2, 3)
    hand_yaw: np.ndarray  # (N,) both hands' fingers point along the torso heading
    objects: dict[str, np.ndarray] = field(default_factory=dict)  # free body name -> (N, 3) position, upright

    @property
    def T_world_camera(self) -> np.ndarray:
        """(N, 4, 4) poses of the upright camera."""
        T = np.zeros((len(self.t), 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = self.R_world_camera, self.eye, 1.0
        return T


@dataclass(frozen=True)
class TaskTruth:
    """What a task adds to ``ground_truth.json``: scene facts, per-frame arrays and label legends."""

    scene: dict[str, Any] = field(default_factory=dict)
    frames: dict[str, np.ndarray] = field(default_factory=dict)
    legends: dict[str, dict[str, str]] = field(default_factory=dict)


@dataclass(frozen=True)
class SceneContext:
    """What a motion script is built from: the task's seeded layout and the compiled, forwarded scene."""

    task: str
    layout: task_scene.SceneLayout
    model: mujoco.MjModel
    data: mujoco.MjData
    config: HumanDemoConfig
    rng: np.random.Generator

    @property
    def table_obstacles(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The tables as ground rectangles (centre, half sizes) to walk around."""
        return [(np.array(xy), np.array(task_scene.TABLE_HALF)) for xy in self.layout.tables.values()]


def rz(yaw: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) about the vertical by ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros((*np.shape(yaw), 3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out


def camera_rotation(yaw: np.ndarray, pitch_down: np.ndarray) -> np.ndarray:
    """R_world_camera (..., 3, 3) of an unrolled OpenCV camera (x right, y down, z optical axis)."""
    yaw, pitch = np.asarray(yaw, dtype=float), np.asarray(pitch_down, dtype=float)
    fwd = np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)], axis=-1)
    right = np.stack([np.sin(yaw), -np.cos(yaw), np.zeros_like(yaw)], axis=-1)
    down = np.cross(fwd, right)
    return np.stack([right, down, fwd], axis=-1)


def to_body_frame(world_xyz: np.ndarray, body: np.ndarray) -> np.ndarray:
    """A world point in the frame of the body pose (x, y, heading): x forward, y left, z up from the ground."""
    d = np.asarray(world_xyz, dtype=float) - np.array([body[0], body[1], 0.0])
    return rz(-body[2]) @ d


class Keyframes:
    """Keyframes per channel; each channel is interpolated with PCHIP (monotone, C1, flat at holds)."""

    def __init__(self) -> None:
        self.keys: dict[str, list[tuple[float, np.ndarray]]] = {}

    def set(self, t: float, **channels: float | np.ndarray) -> None:
        """Key the given channels at time ``t`` (after the channel's last key, or replacing one at ``t``)."""
        for name, value in channels.items():
            points = self.keys.setdefault(name, [])
            value = np.atleast_1d(np.asarray(value, dtype=float))
            if points and t <= points[-1][0] + 1e-9:
                if abs(t - points[-1][0]) < 1e-9:
                    points[-1] = (t, value)
                    continue
                raise ValueError(f"keyframe for {name!r} at t={t:.3f} s is not after t={points[-1][0]:.3f} s")
            points.append((t, value))

    def build(self, t_end: float) -> dict[str, PchipInterpolator]:
        """One interpolator per channel on [0, t_end], holding the first and last keys."""
        out = {}
        for name, points in self.keys.items():
            if points[-1][0] < t_end:
                points = [*points, (t_end, points[-1][1])]
            if points[0][0] > 0.0:
                points = [(0.0, points[0][1]), *points]
            t = np.array([p[0] for p in points])
            v = np.stack([p[1] for p in points])
            out[name] = PchipInterpolator(t, v, axis=0, extrapolate=False)
        return out


class MotionScript(ABC):
    """A task's scripted demonstration: keyframes -> the demonstrator at any time, plus the objects it moves.

    Subclasses draw their own random choices from ``rng`` after this base class, set keyframes, append
    :attr:`segments` and call :meth:`_finish`; they implement :meth:`from_scene` and :meth:`objects_at`.
    """

    implements_work_variation = False  # whether the script reads HumanDemoConfig's stance and back-step variation

    def __init__(self, config: HumanDemoConfig, rng: np.random.Generator) -> None:
        if config.varies_work and not self.implements_work_variation:
            raise ValueError(
                f"{type(self).__name__}: --sim.stance_jitter_m, --sim.stance_jitter_rad and --sim.back_step_m are "
                "implemented for handover_wine only"
            )
        self.config = config
        self.segments: list[Segment] = []
        self._sway_phase = rng.uniform(0, 2 * np.pi, size=(3, 3))
        self._sway_freq = rng.uniform(0.15, 0.6, size=(3, 3))

    @classmethod
    @abstractmethod
    def from_scene(cls, scene: SceneContext) -> MotionScript:
        """The script for one seeded scene (reads object and site positions from ``scene``)."""

    @abstractmethod
    def objects_at(self, person: MotionState) -> dict[str, np.ndarray]:
        """(N, 3) positions, or (N, 7) poses (position + quaternion wxyz), of the free bodies this task moves, by body
        name, at the person's times (a position alone keeps the body upright and unrotated)."""

    def truth(self, state: MotionState) -> TaskTruth:
        """The task's additions to ``ground_truth.json`` (none by default)."""
        return TaskTruth()

    def _finish(self, keys: Keyframes, duration: float) -> None:
        """Freeze the script: interpolate the keyframes on [0, duration] and measure the distance walked."""
        self.duration = duration
        self._splines = keys.build(duration)
        self._grid = np.linspace(0.0, duration, int(duration * 1000) + 1)
        xy = self._splines["xy"](self._grid)
        step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        self._s = np.concatenate([[0.0], np.cumsum(step)])  # distance walked: drives the gait
        self._speed = np.concatenate([[0.0], step / np.diff(self._grid)])

    def channels_at(self, t: np.ndarray, *names: str) -> dict[str, np.ndarray]:
        """The interpolated values of keyframed channels at times ``t``."""
        return {name: self._splines[name](np.asarray(t, dtype=float)) for name in names}

    def phase_at(self, t: np.ndarray) -> np.ndarray:
        """Ground-truth phase label of each time (the scripted segment it falls in)."""
        t = np.asarray(t, dtype=float)
        out = np.full(t.shape, NAVIGATION, dtype=int)
        for seg in self.segments:
            out[(t >= seg.start) & (t < seg.end)] = seg.phase
        out[t >= self.segments[-1].end] = self.segments[-1].phase
        return out

    def state(self, t: np.ndarray) -> MotionState:
        """The demonstrator and the objects it moves at times ``t`` (seconds from the start, within [0, duration])."""
        person = self.person_at(t)
        person.objects = self.objects_at(person)
        return person

    def person_at(self, t: np.ndarray) -> MotionState:
        """The demonstrator alone (no objects) at times ``t``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.min() < 0.0 or t.max() > self.duration + 1e-9:
            raise ValueError(f"{type(self).__name__}.state: times must lie in [0, {self.duration:.3f}] s")
        t = np.clip(t, 0.0, self.duration)
        sp = {name: spline(t) for name, spline in self._splines.items()}
        xy, yaw = sp["xy"], sp["yaw"][:, 0]
        head_yaw, pitch = sp["head"][:, 0], sp["pitch"][:, 0]
        s = np.interp(t, self._grid, self._s)
        speed = np.interp(t, self._grid, self._speed)
        gait = np.clip(speed / 0.6, 0.0, 1.0)
        Rb = rz(yaw)
        left = Rb[:, :, 1]
        # head: eye ahead of the yaw axis, bob/sway with the distance walked, a slow sway always on
        sway = np.zeros((len(t), 3))
        for axis, amp in enumerate((0.006, 0.006, 0.004)):
            waves = np.sin(2 * np.pi * self._sway_freq[axis][None] * t[:, None] + self._sway_phase[axis][None])
            sway[:, axis] = amp * np.sum(waves, axis=1) / 3.0
        eye = np.zeros((len(t), 3))
        eye[:, :2] = xy + NECK_TO_EYE * np.stack([np.cos(head_yaw), np.sin(head_yaw)], axis=1)
        eye[:, :2] += 0.012 * np.sin(np.pi * s / STEP_LENGTH)[:, None] * left[:, :2]
        eye[:, 2] = self.config.eye_height - 0.02 * np.sin(np.pi * s / STEP_LENGTH) ** 2
        eye += sway
        pitch = pitch + 0.01 * np.sin(2 * np.pi * s / STEP_LENGTH) * gait
        R = camera_rotation(head_yaw, pitch)
        # hands: body-frame targets; an idle (low) hand swings with the gait
        local = np.stack([sp["lh"], sp["rh"]], axis=1)  # (N, 2, 3)
        swing = 0.12 * np.sin(np.pi * s / STEP_LENGTH) * gait
        low = local[:, :, 2] < 0.9
        local[:, 0, 0] += np.where(low[:, 0], swing, 0.0)
        local[:, 1, 0] -= np.where(low[:, 1], swing, 0.0)
        palm = np.einsum("nij,nkj->nki", Rb, local)
        palm[:, :, :2] += xy[:, None, :]
        fwd = Rb[:, :, 0]
        wrist = palm - PALM_TO_WRIST * fwd[:, None, :]
        normal = np.stack([-left, left], axis=1)  # palms face inward: left hand -y, right hand +y
        return MotionState(t, np.column_stack([xy, yaw]), eye, R, head_yaw, palm, wrist, normal, yaw)


_ScriptT = TypeVar("_ScriptT", bound=type[MotionScript])
_MOTIONS: dict[str, type[MotionScript]] = {}


def register_motion(*tasks: str) -> Callable[[_ScriptT], _ScriptT]:
    """Class decorator: the decorated :class:`MotionScript` performs ``tasks`` (names of :mod:`envs.tasks`)."""

    def add(cls: _ScriptT) -> _ScriptT:
        for task in tasks:
            if task in _MOTIONS and _MOTIONS[task] is not cls:
                raise ValueError(f"a motion script for task {task!r} is already registered ({_MOTIONS[task]})")
            _MOTIONS[task] = cls
        return cls

    return add


def motion_tasks() -> tuple[str, ...]:
    """The tasks the simulated person can perform (those with a registered motion script)."""
    return tuple(_MOTIONS)


def motion_script(task: str) -> type[MotionScript]:
    """The motion script class registered for ``task``; ValueError listing the known tasks otherwise."""
    if task not in _MOTIONS:
        raise ValueError(f"unknown simulated-person task {task!r}; choose one of {list(_MOTIONS)}")
    return _MOTIONS[task]
