"""The simulated glasses' RGB camera: what is rendered, how its frames are stored, how it is calibrated.

Every camera renders an upright pinhole view (``render_size`` px, ``render_fovy_deg``) at the pose
``T_world_device @ T_device_upright`` and turns it into the stored frame with :meth:`EgoCamera.to_stored`.
Projection models are :mod:`lerobot_emma.aria.camera_models`, the ones the converter rectifies with.

``pinhole`` (default)
    An upright pinhole camera: frames stored upright, calibration model ``Pinhole``, ``T_device_camera`` the
    upright camera -- how the human converter reads a pinhole calibration.
``fisheye``
    Aria-like: a ``FisheyeRadTanThinPrism`` camera (zero distortion coefficients: equidistant, ``r = f theta``)
    stored rotated by 90 degrees like the real RGB sensor, ``T_device_camera`` the sensor frame; the upright
    view is :data:`lerobot_emma.aria.calibration.T_SENSOR_UPRIGHT` away, as for real recordings. The image
    circle (``fov_deg`` across) is black outside, like a vignetted lens.

Both keep the real sample's device-to-RGB extrinsics, so the Aria *device* frame (the left SLAM camera's) is
not the camera frame. Pixel coordinates follow OpenCV: pixel index ``i`` has its centre at coordinate ``i``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_emma.aria.calibration import T_SENSOR_UPRIGHT, CameraCalibration
from lerobot_emma.aria.camera_models import (
    FISHEYE624,
    CameraModel,
    Fisheye624Camera,
    PinholeCamera,
    pixel_grid,
    remap_coordinates,
)
from lerobot_emma.geometry import invert_pose

__all__ = [
    "DEFAULT_T_DEVICE_RGB",
    "DEFAULT_T_DEVICE_UPRIGHT",
    "CAMERA_MODELS",
    "EgoCamera",
    "FisheyeEgoCamera",
    "PinholeEgoCamera",
    "make_camera",
]

# T_device_camera of the RGB sensor in the public MPS sample (online calibration, median record): the Aria
# device frame is the left SLAM camera's, so the RGB camera sits ~1.3 cm away, turned ~39 deg about x.
_SAMPLE_RGB_QUAT_XYZW = (0.33248397, 0.033968603, 0.041655594, 0.941575996)
_SAMPLE_RGB_TRANSLATION = (-0.004005869, -0.011869797, -0.004418151)


def _sample_T_device_rgb() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(_SAMPLE_RGB_QUAT_XYZW).as_matrix()
    T[:3, 3] = _SAMPLE_RGB_TRANSLATION
    return T


DEFAULT_T_DEVICE_RGB: np.ndarray = _sample_T_device_rgb()
#: The upright view of that camera (the schema's ego camera frame).
DEFAULT_T_DEVICE_UPRIGHT: np.ndarray = DEFAULT_T_DEVICE_RGB @ T_SENSOR_UPRIGHT


@dataclass(frozen=True)
class EgoCamera(ABC):
    """The exported RGB camera (square frames of ``size`` px, field of view ``fov_deg``)."""

    size: int = 224
    fov_deg: float = 90.0
    T_device_upright: np.ndarray = field(default_factory=lambda: DEFAULT_T_DEVICE_UPRIGHT.copy())
    MODEL = ""  # the calibration's model name
    FOV_RANGE = (10.0, 150.0)

    def __post_init__(self) -> None:
        name = type(self).__name__
        if not isinstance(self.size, int | np.integer) or not 16 <= self.size <= 2048:
            raise ValueError(f"{name}: image size must be an integer in [16, 2048] px, got {self.size!r}")
        lo, hi = self.FOV_RANGE
        if not lo <= self.fov_deg <= hi:
            raise ValueError(f"{name}: field of view must be in [{lo:g}, {hi:g}] deg, got {self.fov_deg!r}")
        T = np.asarray(self.T_device_upright, dtype=np.float64)
        if T.shape != (4, 4) or not np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9):
            raise ValueError(f"{name}: T_device_upright must be a rigid 4x4 transform")

    @property
    @abstractmethod
    def stored(self) -> CameraModel:
        """The projection model of the stored frames (what ``calibration.json`` describes)."""

    @property
    @abstractmethod
    def T_upright_camera(self) -> np.ndarray:
        """The stored camera frame in the upright camera frame (4x4)."""

    @property
    @abstractmethod
    def render_fovy_deg(self) -> float:
        """Field of view (deg) of the upright pinhole render."""

    @property
    def render_size(self) -> int:
        """Side (px) of the square upright pinhole render."""
        return int(self.size)

    @property
    def T_device_camera(self) -> np.ndarray:
        """T_device_camera as written to ``calibration.json`` (the frame of the stored pixels)."""
        return np.asarray(self.T_device_upright, dtype=np.float64) @ self.T_upright_camera

    @property
    def calibration(self) -> CameraCalibration:
        """The ``calibration.json`` content: model name, params and extrinsics of the stored frames."""
        return CameraCalibration(
            "camera-rgb", self.T_device_camera, self.MODEL, self.stored.params, (self.size, self.size)
        )

    def T_world_device(self, T_world_upright: np.ndarray) -> np.ndarray:
        """Device poses whose upright RGB camera has the poses ``T_world_upright`` (..., 4, 4)."""
        return T_world_upright @ invert_pose(np.asarray(self.T_device_upright, dtype=np.float64))

    def in_view(self, points_upright: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stored-frame pixels (N, 2) of points (N, 3) in the upright camera frame, and whether each is seen."""
        R = self.T_upright_camera[:3, :3]
        uv = self.stored.project(np.asarray(points_upright, dtype=np.float64).reshape(-1, 3) @ R)  # R^T p
        return uv, np.isfinite(uv).all(axis=1) & self._seen(uv)

    @abstractmethod
    def _seen(self, uv: np.ndarray) -> np.ndarray:
        """Whether finite stored-frame pixels (N, 2) lie in the imaged area."""

    @abstractmethod
    def to_stored(self, render: np.ndarray) -> np.ndarray:
        """The stored frame (size x size x 3) from an upright pinhole render."""


@dataclass(frozen=True)
class PinholeEgoCamera(EgoCamera):
    """An upright pinhole camera (``fov_deg`` vertical): frames stored upright, model ``Pinhole``.

    This is the converter's ``auto`` reading of a pinhole calibration (frames upright, T_device_camera the
    upright camera); the device frame keeps the real Aria relation to it (``DEFAULT_T_DEVICE_UPRIGHT``).
    """

    MODEL = "Pinhole"

    @property
    def stored(self) -> PinholeCamera:
        return PinholeCamera.from_fov(self.size, self.size, self.fov_deg)

    @property
    def T_upright_camera(self) -> np.ndarray:
        return np.eye(4)

    @property
    def render_fovy_deg(self) -> float:
        return float(self.fov_deg)

    def _seen(self, uv: np.ndarray) -> np.ndarray:
        return np.all((uv >= -0.5) & (uv <= self.size - 0.5), axis=1)

    def to_stored(self, render: np.ndarray) -> np.ndarray:
        return render


@dataclass(frozen=True)
class FisheyeEgoCamera(EgoCamera):
    """Aria-like RGB: an equidistant Fisheye624 camera (image circle ``fov_deg`` across) stored rotated.

    ``T_device_camera`` is the sensor frame (``DEFAULT_T_DEVICE_RGB``), frames are stored turned like Aria's
    (upright view = ``np.rot90(frame, k=-1)``), so readers and the converter treat them exactly as a real
    VRS/RGB stream.
    """

    fov_deg: float = 110.0
    MODEL = FISHEYE624
    FOV_RANGE = (30.0, 140.0)

    @property
    def focal(self) -> float:
        """f of ``r = f * theta`` (px/rad): the image circle's radius is size / 2."""
        return (self.size / 2.0) / math.radians(self.fov_deg / 2.0)

    @property
    def stored(self) -> Fisheye624Camera:
        c = (self.size - 1) / 2.0
        return Fisheye624Camera(np.array([self.focal, c, c, *([0.0] * 12)]), self.size, self.size)

    @property
    def T_upright_camera(self) -> np.ndarray:
        return invert_pose(T_SENSOR_UPRIGHT)

    @property
    def render_fovy_deg(self) -> float:
        return float(self.fov_deg + 4.0)

    @property
    def render_size(self) -> int:
        """Pinhole render as dense at its centre as the fisheye (so the fisheye is not upsampled)."""
        n = 2.0 * self.focal * math.tan(math.radians(self.render_fovy_deg) / 2.0)
        return int(2 * math.ceil(n / 2.0))

    def _seen(self, uv: np.ndarray) -> np.ndarray:
        c = (self.size - 1) / 2.0
        return np.hypot(uv[:, 0] - c, uv[:, 1] - c) <= self.size / 2.0  # r = f theta <= f fov / 2

    def _maps(self) -> tuple[np.ndarray, np.ndarray]:
        """cv2.remap tables: where each stored pixel samples the render (outside the image circle: black)."""
        cache = self.__dict__.get("_map_cache")
        if cache is None:
            render = PinholeCamera.from_fov(self.render_size, self.render_size, self.render_fovy_deg)
            pix = remap_coordinates(render, self.stored, self.T_upright_camera[:3, :3])
            seen = self._seen(pixel_grid(self.size, self.size).reshape(-1, 2)).reshape(pix.shape[:2])
            outside = ~seen | ~np.isfinite(pix).all(axis=-1)
            pix = np.where(outside[..., None], -10.0, pix).astype(np.float32)
            cache = (np.ascontiguousarray(pix[..., 0]), np.ascontiguousarray(pix[..., 1]))
            object.__setattr__(self, "_map_cache", cache)
        return cache

    def to_stored(self, render: np.ndarray) -> np.ndarray:
        import cv2

        mx, my = self._maps()
        return cv2.remap(render, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


CAMERA_MODELS: dict[str, type[EgoCamera]] = {"pinhole": PinholeEgoCamera, "fisheye": FisheyeEgoCamera}


def make_camera(model: str, size: int = 224, fov_deg: float | None = None) -> EgoCamera:
    """``"pinhole"`` (default fov 90 deg, stored upright) or ``"fisheye"`` (Aria-like, 110 deg, stored rotated)."""
    if model not in CAMERA_MODELS:
        raise ValueError(f"unknown camera model {model!r}; choose one of {sorted(CAMERA_MODELS)}")
    cls = CAMERA_MODELS[model]
    return cls(size) if fov_deg is None else cls(size, float(fov_deg))
