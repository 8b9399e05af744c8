"""One converted episode in the EMMA schema: per-frame arrays plus a stream of camera frames.

Converters build an :class:`Episode`; :mod:`lerobot_emma.datasets.writer` writes it with LeRobot. Arrays
hold every non-image feature of :func:`lerobot_emma.schema.emma_features` as float32 (N, D); images are
produced lazily (decoding a recording is the expensive part), one dict of camera frames per output frame.
Absent modalities are the schema's filler: exactly :func:`lerobot_emma.schema.blank_frame` zeros with their
validity flags 0.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from lerobot_emma import schema


@dataclass
class Episode:
    """Arrays (N, D) of the non-image features and a factory of per-frame camera images."""

    source: str  # the input file or folder, for error messages
    task: str
    arrays: dict[str, np.ndarray]
    images: Callable[[], Iterator[dict[str, np.ndarray]]]
    info: dict = field(default_factory=dict)  # conversion diagnostics (not written to the dataset)

    def __post_init__(self) -> None:
        lengths = {key: len(value) for key, value in self.arrays.items()}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"{self.source}: features have different frame counts {lengths}")
        if self.num_frames < 1:
            raise ValueError(f"{self.source}: empty episode (no frames to write)")
        for key, value in self.arrays.items():
            if not np.isfinite(value).all():
                raise ValueError(f"{self.source}: non-finite values in {key} (a converter bug: filler must be 0)")
            self.arrays[key] = np.ascontiguousarray(value, dtype=np.float32)

    @property
    def num_frames(self) -> int:
        return len(next(iter(self.arrays.values())))


def check_frame_rate(source: str, source_fps: float, fps: int, resample: bool) -> None:
    """Refuse a recording whose rate is not the dataset's unless resampling was asked for (``--convert.resample``).

    Both converters write :data:`lerobot_emma.schema.FPS` by default, so their datasets merge; a recording at another
    rate is never resampled silently.
    """
    if abs(source_fps - fps) > 0.01 * fps and not resample:
        raise ValueError(
            f"{source}: recorded at {source_fps:g} fps, the dataset is {fps} fps: pass --convert.resample=true to "
            f"resample it (nearest frame), or --convert.fps={round(source_fps)} to keep the recording's rate (a "
            "dataset at another rate cannot be merged with the others)"
        )


def zero_images(image_shape: tuple[int, int, int], keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Filler camera frames (the schema's zeros) for image features an embodiment lacks."""
    blank = np.zeros(image_shape, dtype=np.uint8)
    return dict.fromkeys(keys, blank)


def action_rows(
    n: int,
    joints: np.ndarray | None = None,
    ee_world: np.ndarray | None = None,
    ee_valid: np.ndarray | None = None,
    base_pose: np.ndarray | None = None,
    base_command: np.ndarray | None = None,
    phase: np.ndarray | None = None,
) -> np.ndarray:
    """(n, len(ACTION_NAMES)) world-frame action rows; a group given as None stays filler with flag 0.

    ``ee_world`` is (n, 2, 3) or (n, 6) with NaN where a hand is untracked; ``ee_valid`` (n, 2) overrides the
    flags derived from NaNs. Navigation (``base_pose``, ``base_command``) is one group with one flag.
    """
    s = schema.ACTION_SLICES
    out = np.zeros((n, len(schema.ACTION_NAMES)), dtype=np.float64)
    flags = np.zeros((n, 5))
    if joints is not None:
        out[:, s["joints"]] = joints
        flags[:, 0] = 1.0
    if ee_world is not None:
        ee = np.asarray(ee_world, dtype=np.float64).reshape(n, 2, 3)
        valid = np.isfinite(ee).all(axis=2) if ee_valid is None else np.asarray(ee_valid, dtype=bool)
        out[:, s["ee_world"]] = np.where(valid[:, :, None], np.nan_to_num(ee), 0.0).reshape(n, 6)
        flags[:, 1:3] = valid
    if base_pose is not None:
        out[:, s["base_pose"]] = base_pose
        out[:, s["base_command"]] = base_command if base_command is not None else 0.0
        flags[:, 3] = 1.0
    if phase is not None:
        out[:, s["phase"]] = np.asarray(phase, dtype=np.float64).reshape(n, 1)
        flags[:, 4] = 1.0
    out[:, s["valid"]] = flags
    return out
