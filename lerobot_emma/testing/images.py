"""Test images for fake camera streams."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["pattern_frame"]


def pattern_frame(i: int, width: int, height: int) -> np.ndarray:
    """A textured test image that changes with the frame index (cheap to make, not trivial to encode)."""
    y, x = np.mgrid[0:height, 0:width]
    image = np.empty((height, width, 3), dtype=np.uint8)
    image[..., 0] = (x * 255 // max(1, width - 1)).astype(np.uint8)
    image[..., 1] = (y * 255 // max(1, height - 1)).astype(np.uint8)
    image[..., 2] = ((x // 16 + y // 16 + i) % 2 * 200).astype(np.uint8)
    cv2.circle(image, (int((i * 7) % width), height // 2), max(2, width // 20), (255, 255, 0), -1)
    return image
