"""Camera projection models of Aria calibrations: pinhole (``Pinhole`` / ``Linear``) and Fisheye624.

The one implementation behind rectification (:mod:`lerobot_emma.aria.rectify`), the Aria camera driver, the
fake recordings and the simulated person's camera. Vectorized numpy: ``project`` maps camera-frame points
(..., 3) (OpenCV axes: x right, y down, z along the optical axis) to pixels (..., 2), NaN behind the camera;
``unproject`` maps pixels (..., 2) to unit rays (..., 3).

Fisheye624 is projectaria-tools' ``FisheyeRadTanThinPrism`` (numK = 6, one focal length; formula in
:mod:`lerobot_emma.aria.calibration`). Unprojection inverts it as projectaria-tools does: Newton's method on
the tangential / thin-prism distortion, then on the radial polynomial for the angle off the optical axis.

Pixel convention: integer coordinates are pixel centres (OpenCV, projectaria-tools); a model for another
resolution is rescaled as projectaria-tools ``CameraCalibration.rescale`` does (``c' = (c + 0.5) s - 0.5``,
``f' = f s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lerobot_emma.aria.calibration import CameraCalibration

__all__ = [
    "ARIA_RGB_SENSOR_SIZES",
    "FISHEYE624",
    "CameraModel",
    "Fisheye624Camera",
    "PinholeCamera",
    "calibration_image_size",
    "camera_model",
    "fisheye624_project",
    "fisheye624_unproject",
    "pixel_grid",
    "remap_coordinates",
]

FISHEYE624 = "FisheyeRadTanThinPrism"
PINHOLE_MODELS = ("Pinhole", "Linear")  # both [fx, fy, cx, cy]
ARIA_RGB_SENSOR_SIZES = (2880, 1408)  # full-resolution and binned Aria RGB frames (square)
NEWTON_ITERATIONS = 50
NEWTON_TOLERANCE = 1e-13


def _scale(width: int, height: int, new_width: int, new_height: int) -> tuple[float, float]:
    """Per-axis scale from one resolution to another; ValueError when the aspect ratio differs."""
    sx, sy = new_width / width, new_height / height
    if abs(sx - sy) > 1e-3 * max(sx, sy):
        raise ValueError(
            f"frames of {new_width}x{new_height} px do not have the aspect ratio of the calibrated {width}x{height} "
            "px; they cannot be the same camera"
        )
    return sx, sy


@dataclass(frozen=True)
class PinholeCamera:
    """An undistorted pinhole camera: focal lengths and principal point in pixels, image size."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_fov(cls, width: int, height: int, fovy_deg: float = 90.0) -> PinholeCamera:
        """Square-pixel camera with vertical field of view ``fovy_deg`` and a centred principal point."""
        if width <= 0 or height <= 0 or not 0.0 < fovy_deg < 180.0:
            raise ValueError(
                f"pinhole camera needs a positive size and 0 < fovy < 180, got {width}x{height}, {fovy_deg}"
            )
        f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, int(width), int(height))

    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def focal_length(self) -> tuple[float, float]:
        """(fx, fy) in pixels."""
        return self.fx, self.fy

    @property
    def params(self) -> np.ndarray:
        """``[fx, fy, cx, cy]``, as a ``Pinhole`` calibration stores them."""
        return np.array([self.fx, self.fy, self.cx, self.cy])

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) of camera-frame points (..., 3); NaN behind the camera."""
        points = np.asarray(points, dtype=np.float64)
        z = np.where(points[..., 2] > 1e-9, points[..., 2], np.nan)
        return np.stack([self.fx * points[..., 0] / z + self.cx, self.fy * points[..., 1] / z + self.cy], axis=-1)

    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        """Unit rays (..., 3) through pixels (..., 2)."""
        pixels = np.asarray(pixels, dtype=np.float64)
        a, b = (pixels[..., 0] - self.cx) / self.fx, (pixels[..., 1] - self.cy) / self.fy
        rays = np.stack([a, b, np.ones_like(a)], axis=-1)
        return rays / np.linalg.norm(rays, axis=-1, keepdims=True)

    def rescaled(self, width: int, height: int) -> PinholeCamera:
        """The same camera for frames of ``width`` x ``height`` (same aspect ratio)."""
        sx, sy = _scale(self.width, self.height, width, height)
        return PinholeCamera(
            self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5, int(width), int(height)
        )


def _fisheye624_split(params: np.ndarray) -> tuple[float, float, float, np.ndarray, float, float, np.ndarray]:
    params = np.asarray(params, dtype=np.float64)
    if params.shape != (15,):
        raise ValueError(f"Fisheye624 needs 15 params [f, cx, cy, k0..k5, p0, p1, s0..s3], got shape {params.shape}")
    return params[0], params[1], params[2], params[3:9], params[9], params[10], params[11:15]


def fisheye624_project(points: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Pixels (..., 2) of camera-frame points (..., 3) under the Fisheye624 model; NaN behind the camera."""
    points = np.asarray(points, dtype=np.float64)
    f, cx, cy, k, p0, p1, (s0, s1, s2, s3) = _fisheye624_split(params)
    z = np.where(points[..., 2] > 1e-9, points[..., 2], np.nan)
    a, b = points[..., 0] / z, points[..., 1] / z
    r = np.hypot(a, b)
    th = np.arctan(r)
    th2 = th * th
    poly = 1.0 + th2 * (k[0] + th2 * (k[1] + th2 * (k[2] + th2 * (k[3] + th2 * (k[4] + th2 * k[5])))))
    scale = np.where(r > 1e-12, th * poly / np.where(r > 1e-12, r, 1.0), 1.0)
    xr, yr = scale * a, scale * b
    rd2 = xr * xr + yr * yr
    ux = xr + (2 * xr * xr + rd2) * p0 + 2 * xr * yr * p1 + s0 * rd2 + s1 * rd2 * rd2
    uy = yr + (2 * yr * yr + rd2) * p1 + 2 * xr * yr * p0 + s2 * rd2 + s3 * rd2 * rd2
    return np.stack([f * ux + cx, f * uy + cy], axis=-1)


def fisheye624_unproject(pixels: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Unit rays (..., 3) through pixels (..., 2) under the Fisheye624 model (the inverse of the projection)."""
    pixels = np.asarray(pixels, dtype=np.float64)
    f, cx, cy, k, p0, p1, (s0, s1, s2, s3) = _fisheye624_split(params)
    ux, uy = (pixels[..., 0] - cx) / f, (pixels[..., 1] - cy) / f
    # Undo the tangential and thin-prism terms: solve distort(x, y) = (ux, uy) for the radially distorted (x, y).
    x, y = ux.copy(), uy.copy()
    for _ in range(NEWTON_ITERATIONS):
        rd2 = x * x + y * y
        ex = x + (3 * x * x + y * y) * p0 + 2 * x * y * p1 + s0 * rd2 + s1 * rd2 * rd2 - ux
        ey = y + (x * x + 3 * y * y) * p1 + 2 * x * y * p0 + s2 * rd2 + s3 * rd2 * rd2 - uy
        gx, gy = s0 + 2 * s1 * rd2, s2 + 2 * s3 * rd2
        j00 = 1 + 6 * x * p0 + 2 * y * p1 + 2 * x * gx
        j01 = 2 * y * p0 + 2 * x * p1 + 2 * y * gx
        j10 = 2 * x * p1 + 2 * y * p0 + 2 * x * gy
        j11 = 1 + 6 * y * p1 + 2 * x * p0 + 2 * y * gy
        det = j00 * j11 - j01 * j10
        dx, dy = (j11 * ex - j01 * ey) / det, (j00 * ey - j10 * ex) / det
        x, y = x - dx, y - dy
        if not np.nanmax(np.abs(np.concatenate([np.ravel(dx), np.ravel(dy), [0.0]]))) > NEWTON_TOLERANCE:
            break
    # Undo the radial polynomial: solve th * (1 + k0 th^2 + ... + k5 th^12) = rd for the angle off the axis.
    rd = np.hypot(x, y)
    th = rd.copy()
    for _ in range(NEWTON_ITERATIONS):
        th2 = th * th
        poly = 1.0 + th2 * (k[0] + th2 * (k[1] + th2 * (k[2] + th2 * (k[3] + th2 * (k[4] + th2 * k[5])))))
        dpoly = 1.0 + th2 * (
            3 * k[0] + th2 * (5 * k[1] + th2 * (7 * k[2] + th2 * (9 * k[3] + th2 * (11 * k[4] + th2 * 13 * k[5]))))
        )
        step = (th * poly - rd) / dpoly
        th = th - step
        if not np.nanmax(np.abs(np.append(np.ravel(step), 0.0))) > NEWTON_TOLERANCE:
            break
    sin_over_rd = np.where(rd > 1e-12, np.sin(th) / np.where(rd > 1e-12, rd, 1.0), 1.0)
    return np.stack([x * sin_over_rd, y * sin_over_rd, np.cos(th)], axis=-1)


@dataclass(frozen=True, eq=False)
class Fisheye624Camera:
    """A Fisheye624 (``FisheyeRadTanThinPrism``) camera: its 15 params and the image size they describe."""

    params: np.ndarray = field(repr=False)
    width: int
    height: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", np.array(self.params, dtype=np.float64))
        _fisheye624_split(self.params)

    @property
    def focal_length(self) -> tuple[float, float]:
        """(f, f): Fisheye624 has one focal length."""
        return float(self.params[0]), float(self.params[0])

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) of camera-frame points (..., 3); NaN behind the camera."""
        return fisheye624_project(points, self.params)

    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        """Unit rays (..., 3) through pixels (..., 2)."""
        return fisheye624_unproject(pixels, self.params)

    def rescaled(self, width: int, height: int) -> Fisheye624Camera:
        """The same camera for frames of ``width`` x ``height`` (same aspect ratio; distortion unchanged)."""
        s, _ = _scale(self.width, self.height, width, height)
        params = self.params.copy()
        params[0] *= s
        params[1:3] = (params[1:3] + 0.5) * s - 0.5
        return Fisheye624Camera(params, int(width), int(height))


CameraModel = PinholeCamera | Fisheye624Camera


def calibration_image_size(calibration: CameraCalibration) -> tuple[int, int]:
    """(width, height) the calibration describes; the Aria RGB sensor size is inferred when the file omits it."""
    if calibration.image_size is not None:
        return calibration.image_size
    if calibration.model != FISHEYE624:
        raise ValueError(f"calibration of {calibration.label!r} ({calibration.model}) has no image size")
    cx, cy = calibration.principal_point
    size = min(ARIA_RGB_SENSOR_SIZES, key=lambda s: abs(s - (cx + cy)))
    return size, size


def camera_model(calibration: CameraCalibration, size: tuple[int, int] | None = None) -> CameraModel:
    """The projection model of ``calibration``, for frames of ``size`` = (width, height) if given."""
    width, height = calibration_image_size(calibration)
    if calibration.model == FISHEYE624:
        model: CameraModel = Fisheye624Camera(calibration.params, width, height)
    elif calibration.model in PINHOLE_MODELS:
        model = PinholeCamera(*(float(p) for p in calibration.params), width, height)
    else:
        raise ValueError(f"camera {calibration.label!r}: projection model {calibration.model!r} is not supported")
    if size is None or tuple(size) == (width, height):
        return model
    try:
        return model.rescaled(*size)
    except ValueError as exc:
        raise ValueError(f"camera {calibration.label!r}: {exc}") from None


def pixel_grid(width: int, height: int) -> np.ndarray:
    """(height, width, 2) pixel-centre coordinates (u, v) of an image."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    return np.stack([u, v], axis=-1)


def remap_coordinates(
    source: CameraModel, target: CameraModel, R_source_target: np.ndarray | None = None
) -> np.ndarray:
    """For each pixel of ``target``, the (u, v) in ``source`` seeing the same ray; NaN where source cannot.

    ``R_source_target`` rotates target-frame directions into the source frame (identity when None). The result
    (target height, width, 2) is what ``cv2.remap`` samples a source frame at to produce the target view.
    """
    rays = target.unproject(pixel_grid(target.width, target.height))
    if R_source_target is not None:
        rays = rays @ np.asarray(R_source_target, dtype=np.float64).T
    return source.project(rays)
