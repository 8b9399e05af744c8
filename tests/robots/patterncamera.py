"""A frame-serving LeRobot camera, standing in for the Aria glasses and the D405s in the driver tests.

LeRobot's camera factory finds the device class of a config in ``<package>.<classname lowercased>``, hence
this module's name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from lerobot.cameras import CameraConfig
from lerobot.cameras.camera import Camera

from lerobot_emma.embodiment import rig

FRAME_HW = (48, 64)  # the simulated cameras' native size; the robot resizes to image_size


@CameraConfig.register_subclass("emma_test_pattern")
@dataclass
class PatternCameraConfig(CameraConfig):
    """A camera whose frames are a constant colour ``value`` (per channel: value, value + 1, value + 2)."""

    value: int = 0


class PatternCamera(Camera):
    """LeRobot camera interface over synthetic frames (found by LeRobot's make_device_from_device_class)."""

    def __init__(self, config: PatternCameraConfig) -> None:
        super().__init__(config)
        self.config = config
        self.connected = False

    @property
    def is_connected(self) -> bool:
        return self.connected

    @staticmethod
    def find_cameras() -> list[dict[str, Any]]:
        return []

    def connect(self, warmup: bool = True) -> None:
        self.connected = True

    def _frame(self) -> np.ndarray:
        frame = np.empty((self.config.height, self.config.width, 3), dtype=np.uint8)
        frame[:] = [self.config.value, self.config.value + 1, self.config.value + 2]
        return frame

    def read(self) -> np.ndarray:
        return self._frame()

    def async_read(self, timeout_ms: float = 200) -> np.ndarray:
        return self._frame()

    def read_latest(self, max_age_ms: int = 500) -> np.ndarray:
        return self._frame()

    def disconnect(self) -> None:
        self.connected = False


def pattern_cameras() -> dict[str, CameraConfig]:
    """One pattern camera per rig camera, each its own colour."""
    h, w = FRAME_HW
    return {
        name: PatternCameraConfig(fps=30, width=w, height=h, value=10 * (k + 1))
        for k, name in enumerate(rig.CAMERA_NAMES)
    }
