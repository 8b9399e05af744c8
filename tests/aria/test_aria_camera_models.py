"""Camera models (pinhole, Fisheye624) against analytic geometry and projectaria-tools' own implementation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lerobot_emma.aria import rgb_calibration
from lerobot_emma.aria.calibration import CameraCalibration
from lerobot_emma.aria.camera_models import (
    Fisheye624Camera,
    PinholeCamera,
    camera_model,
    pixel_grid,
    remap_coordinates,
)


@pytest.fixture(scope="module")
def aria_rgb(mps_sample: Path) -> CameraCalibration:
    """The real RGB calibration of the public MPS sample (Fisheye624, full-resolution sensor)."""
    return rgb_calibration(mps_sample / "trajectory" / "online_calibration.jsonl")


def _projectaria(calibration: CameraCalibration, size: tuple[int, int]):
    """projectaria-tools' own CameraCalibration with the same model and params."""
    pa = pytest.importorskip("projectaria_tools.core.calibration")
    from projectaria_tools.core.sophus import SE3

    model = (
        pa.CameraModelType.FISHEYE624 if calibration.model == "FisheyeRadTanThinPrism" else pa.CameraModelType.LINEAR
    )
    return pa.CameraCalibration(calibration.label, model, calibration.params, SE3(), *size, None, math.pi, "")


def _points(n: int = 200) -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.column_stack([rng.uniform(-0.8, 0.8, (n, 2)), rng.uniform(0.6, 2.0, n)])


def test_pinhole_from_fov_is_analytic() -> None:
    cam = PinholeCamera.from_fov(224, 160, 90.0)
    np.testing.assert_allclose([cam.fx, cam.fy, cam.cx, cam.cy], [80.0, 80.0, 111.5, 79.5])
    # a ray 45 degrees up (the half field of view) meets the top edge of the top pixel row
    np.testing.assert_allclose(cam.project(np.array([0.0, -1.0, 1.0])), [111.5, -0.5])
    np.testing.assert_allclose(cam.project(np.array([2.0, 1.0, 4.0])), [111.5 + 40.0, 79.5 + 20.0])
    assert np.isnan(cam.project(np.array([0.0, 0.0, -1.0]))).all()  # behind the camera
    rays = cam.unproject(np.array([[111.5, 79.5], [191.5, 79.5]]))
    np.testing.assert_allclose(rays, [[0.0, 0.0, 1.0], [math.sqrt(0.5), 0.0, math.sqrt(0.5)]], atol=1e-12)


def test_pinhole_rescale_keeps_the_field_of_view() -> None:
    half = PinholeCamera.from_fov(448, 320, 70.0).rescaled(224, 160)
    full = PinholeCamera.from_fov(224, 160, 70.0)
    np.testing.assert_allclose([half.fx, half.fy, half.cx, half.cy], [full.fx, full.fy, full.cx, full.cy])
    with pytest.raises(ValueError, match="aspect ratio"):
        full.rescaled(224, 224)


def test_zero_distortion_fisheye_is_equidistant() -> None:
    """With k = p = s = 0, Fisheye624 is r = f * theta about the principal point, and unprojects back."""
    cam = Fisheye624Camera(np.array([100.0, 63.5, 63.5, *([0.0] * 12)]), 128, 128)
    points = _points()
    r = np.hypot(points[:, 0], points[:, 1])
    theta = np.arctan2(r, points[:, 2])
    expected = np.array([63.5, 63.5]) + 100.0 * theta[:, None] * points[:, :2] / r[:, None]
    np.testing.assert_allclose(cam.project(points), expected, atol=1e-9)
    unit = points / np.linalg.norm(points, axis=1, keepdims=True)
    np.testing.assert_allclose(cam.unproject(expected), unit, atol=1e-12)


def test_fisheye624_equals_projectaria_tools(aria_rgb: CameraCalibration) -> None:
    """Projection and unprojection of the real calibration equal projectaria-tools' (pixels to 1e-6)."""
    size = aria_rgb.image_size or (2880, 2880)
    native = _projectaria(aria_rgb, size)
    ours = camera_model(aria_rgb)
    points = _points()
    theirs = np.array([native.project_no_checks(p) for p in points])
    np.testing.assert_allclose(ours.project(points), theirs, atol=1e-6)
    pixels = np.random.default_rng(1).uniform(200, 2680, (200, 2))
    rays = np.array([native.unproject_no_checks(p) for p in pixels])
    np.testing.assert_allclose(ours.unproject(pixels), rays / np.linalg.norm(rays, axis=1, keepdims=True), atol=1e-9)
    np.testing.assert_allclose(ours.project(ours.unproject(pixels)), pixels, atol=1e-6)  # round trip


def test_rescale_equals_projectaria_tools(aria_rgb: CameraCalibration) -> None:
    size = aria_rgb.image_size or (2880, 2880)
    theirs = _projectaria(aria_rgb, size).rescale(np.array([704, 704]), 704 / size[0])
    ours = camera_model(aria_rgb, (704, 704))
    assert isinstance(ours, Fisheye624Camera) and (ours.width, ours.height) == (704, 704)
    np.testing.assert_allclose(ours.params, theirs.get_projection_params(), atol=1e-9)


def test_camera_model_of_a_calibration(aria_rgb: CameraCalibration) -> None:
    # the online calibration has no image size: the full-resolution Aria RGB sensor is inferred
    model = camera_model(aria_rgb)
    assert (model.width, model.height) == (2880, 2880)
    pinhole = CameraCalibration("cam", np.eye(4), "Linear", np.array([50.0, 50.0, 31.5, 23.5]), (64, 48))
    assert camera_model(pinhole) == PinholeCamera(50.0, 50.0, 31.5, 23.5, 64, 48)
    with pytest.raises(ValueError, match="'cam'.*aspect ratio"):
        camera_model(pinhole, (64, 64))
    with pytest.raises(ValueError, match="KannalaBrandtK3.*not supported"):
        camera_model(CameraCalibration("cam", np.eye(4), "KannalaBrandtK3", np.zeros(8), (64, 48)))


def test_remap_coordinates_follow_the_rotation() -> None:
    cam = PinholeCamera.from_fov(33, 33, 90.0)
    np.testing.assert_allclose(remap_coordinates(cam, cam), pixel_grid(33, 33), atol=1e-9)
    # a target camera turned 90 degrees about the optical axis: target pixel (u, v) sees source (32 - v, u)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    uv = remap_coordinates(cam, cam, R)
    grid = pixel_grid(33, 33)
    np.testing.assert_allclose(uv, np.stack([32 - grid[..., 1], grid[..., 0]], axis=-1), atol=1e-9)
