"""Rectification of ego frames to the schema's upright pinhole camera with one precomputed ``cv2.remap``.

Aria RGB is a FISHEYE624 camera (:mod:`lerobot_emma.aria.calibration` documents the model) whose VRS frames
are stored rotated by 90 degrees. Human, sim and robot ego images must share one camera model, so every
ego frame is resampled into an upright pinhole camera (default: 224x224 px, 90 degree field of view, the
simulated robot's ego camera, :class:`lerobot_emma.embodiment.rig.RigGeometry`).

For each output pixel the ray of the target pinhole camera is turned into the source camera's frame (the
upright rotation :data:`lerobot_emma.aria.calibration.T_SENSOR_UPRIGHT` when the source frames are stored
rotated) and projected with the source model; ``cv2.remap`` then samples the source frame there. The maps
are built once per recording. A large downscale (2880 px fisheye to 224 px) is anti-aliased by first
shrinking the source by an integer factor with ``cv2.INTER_AREA`` (a box filter) to ~1.5 source pixels per
target pixel at the image centre.

Camera models: :mod:`lerobot_emma.aria.camera_models` (pixel centres at integer coordinates; a calibration
for another resolution is rescaled as projectaria-tools does). Here lives only the resampling: Aria-specific
because of the upright rotation of the Aria RGB sensor, and below both of its users, the human converter
(:mod:`lerobot_emma.datasets.human`) and the robot's Aria camera driver.
"""

from __future__ import annotations

import cv2
import numpy as np

from lerobot_emma.aria.calibration import T_SENSOR_UPRIGHT, CameraCalibration, stored_rotated
from lerobot_emma.aria.camera_models import PinholeCamera, camera_model, remap_coordinates

__all__ = ["Rectifier", "prescale_factor"]


def prescale_factor(width: int, height: int, ratio: float, density: float = 1.5) -> int:
    """Integer shrink factor dividing the frame size, nearest to ``ratio / density`` without exceeding it."""
    k = max(1, int(round(ratio / density)))
    while k > 1 and (width % k or height % k):
        k -= 1
    return k


class Rectifier:
    """Resamples source frames of one calibrated camera into the upright target pinhole camera."""

    def __init__(
        self,
        calibration: CameraCalibration,
        source_size: tuple[int, int],
        target: PinholeCamera,
        upright: str = "auto",
        antialias: bool = True,
    ):
        width, height = source_size
        source = camera_model(calibration, (width, height))
        self.target = target
        self.source_size = (int(width), int(height))
        self.rotate = stored_rotated(calibration, upright)
        # Anti-aliasing: shrink the source by an integer factor k (cv2.INTER_AREA's fast box-filter path) so
        # that one target pixel covers ~1.5 source pixels at the image centre.
        k = prescale_factor(width, height, source.focal_length[0] / target.fx) if antialias else 1
        self.prescale = 1.0 / k
        self.prescaled_size: tuple[int, int] | None = None
        if k > 1:
            self.prescaled_size = (width // k, height // k)
            source = source.rescaled(*self.prescaled_size)
        # rays of the upright target camera, turned into the stored (sensor) frame when frames are stored rotated
        pix = remap_coordinates(source, target, T_SENSOR_UPRIGHT[:3, :3] if self.rotate else None)
        pix = np.where(np.isfinite(pix), pix, -1e4).astype(np.float32)
        self._map1, self._map2 = cv2.convertMaps(pix[..., 0], pix[..., 1], cv2.CV_16SC2)

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """The upright pinhole view (target height, width, 3) uint8 of one source frame."""
        if image.shape[1::-1] != self.source_size:
            raise ValueError(f"frame of {image.shape[1]}x{image.shape[0]} px, rectifier built for {self.source_size}")
        if self.prescaled_size is not None:
            image = cv2.resize(image, self.prescaled_size, interpolation=cv2.INTER_AREA)
        return cv2.remap(image, self._map1, self._map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
