"""Camera calibration readers: MPS ``online_calibration.jsonl`` and our ``calibration.json`` fallback.

``online_calibration.jsonl`` (written by MPS SLAM next to the trajectory) holds one JSON object
per line, ~10 Hz: ``tracking_timestamp_us``, ``utc_timestamp_ns``, ``ImuCalibrations`` and
``CameraCalibrations``, a list of entries such as::

    {"Label": "camera-rgb", "SerialNumber": "...", "Calibrated": true,
     "T_Device_Camera": {"Translation": [x, y, z], "UnitQuaternion": [w, [x, y, z]]},
     "Projection": {"Name": "FisheyeRadTanThinPrism", "Params": [15 floats], "Description": ...}}

An optional top-level ``ImageSizes`` list ([width, height] per camera index, MPS >= 1.1) gives the
image size; without it ``image_size`` is None (the RGB sensor's full resolution is 2880x2880;
the principal point near (1440, 1440) in the sample matches that). Pre-June-2023 files store the
two calibration lists as JSON strings; both forms are read (as projectaria_tools does).

Frames: the Aria *device* frame is the ``camera-slam-left`` frame (its T_Device_Camera is the
identity). ``T_device_camera`` maps camera-frame points into the device frame; the camera looks
along its +z axis, so the optical axis in device coordinates is ``T_device_camera[:3, 2]``.

FisheyeRadTanThinPrism ("Fisheye624", projectaria_tools
``core/calibration/camera_projections/FisheyeRadTanThinPrism.h`` with numK=6, tangential, thin
prism, single focal length): 15 params ``[f, cx, cy, k0, k1, k2, k3, k4, k5, p0, p1, s0, s1, s2, s3]``.
With a=x/z, b=y/z, r=|(a,b)|, th=atan(r):
``(x_r, y_r) = th*(1 + k0 th^2 + k1 th^4 + ... + k5 th^12) * (a, b)/r``;
``u_d = (x_r, y_r) + tangential(p0, p1) + (s0 rd^2 + s1 rd^4, s2 rd^2 + s3 rd^4)`` with
``rd^2 = x_r^2 + y_r^2``, tangential ``= ((2x_r^2+rd^2) p0 + 2x_r y_r p1, (2y_r^2+rd^2) p1 + 2x_r y_r p0)``;
pixel ``= f * u_d + (cx, cy)``.

``calibration.json`` (our fallback for recordings without MPS online calibration, e.g. an
exported ``rgb.mp4``) is one JSON object::

    {"label": "camera-rgb",
     "T_device_camera": [[r00, r01, r02, tx], [r10, r11, r12, ty], [r20, r21, r22, tz], [0, 0, 0, 1]],
     "model": "Pinhole" | "FisheyeRadTanThinPrism",
     "params": [fx, fy, cx, cy]  (Pinhole)  or the 15 Fisheye624 params above,
     "image_size": [width, height]}

``T_device_camera`` is row-major 4x4, metres, same convention as MPS; ``image_size`` is required
(it must describe the exported frames, which may be downscaled from the sensor).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .mps import MPSFormatError

__all__ = [
    "FISHEYE624_PARAM_NAMES",
    "CameraCalibration",
    "calibration_from_projectaria",
    "read_calibration_json",
    "read_online_calibration",
    "rgb_calibration",
    "T_SENSOR_UPRIGHT",
    "stored_rotated",
    "upright_T_device_camera",
]

FISHEYE624_PARAM_NAMES: tuple[str, ...] = (
    "f", "cx", "cy", "k0", "k1", "k2", "k3", "k4", "k5", "p0", "p1", "s0", "s1", "s2", "s3",
)  # fmt: skip

# Parameter counts of the projection models projectaria_tools knows (and our Pinhole fallback).
MODEL_NUM_PARAMS: dict[str, int] = {
    "FisheyeRadTanThinPrism": 15,
    "KannalaBrandtK3": 8,
    "Linear": 4,
    "Spherical": 4,
    "Pinhole": 4,
}
_MODEL_ALIASES = {"fisheye624": "FisheyeRadTanThinPrism", "pinhole": "Pinhole", "linear": "Linear"}

RGB_LABEL = "camera-rgb"  # Aria's RGB camera: the one the converter rectifies
RIGID_TOL = 1e-4  # loose enough for hand-written 4x4 matrices with ~6 decimals
QUAT_NORM_TOL = 1e-3


@dataclass(frozen=True)
class CameraCalibration:
    """One camera: extrinsics T_device_camera (4x4), projection model name + params, image size."""

    label: str
    T_device_camera: np.ndarray  # (4,4) float64
    model: str
    params: np.ndarray  # (P,) float64
    image_size: tuple[int, int] | None = None  # (width, height)
    serial_number: str = ""

    @property
    def optical_axis_device(self) -> np.ndarray:
        """Camera +z (viewing direction) expressed in the device frame, unit vector."""
        return self.T_device_camera[:3, 2].copy()

    @property
    def focal_length(self) -> tuple[float, float]:
        """(fx, fy); equal for single-focal-length models like Fisheye624."""
        if self.model == "FisheyeRadTanThinPrism":
            return float(self.params[0]), float(self.params[0])
        return float(self.params[0]), float(self.params[1])

    @property
    def principal_point(self) -> tuple[float, float]:
        """(cx, cy) in pixels."""
        if self.model == "FisheyeRadTanThinPrism":
            return float(self.params[1]), float(self.params[2])
        return float(self.params[2]), float(self.params[3])


def _err(path: Path, problem: str) -> MPSFormatError:
    return MPSFormatError(f"{path}: {problem}")


def _check_rigid(path: Path, T: np.ndarray, where: str) -> np.ndarray:
    """Return T if it is a proper rigid transform (R^T R = I, det R = +1, last row 0 0 0 1)."""
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise _err(path, f"{where}: T_device_camera must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if (
        not np.allclose(R.T @ R, np.eye(3), atol=RIGID_TOL)
        or np.linalg.det(R) <= 0
        or not np.allclose(T[3], [0, 0, 0, 1], atol=RIGID_TOL)
    ):
        raise _err(path, f"{where}: T_device_camera is not a proper rigid transform")
    return T


def _quat_wxyz_to_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    q = np.array([w, x, y, z], dtype=np.float64)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _normalize_model(path: Path, name: Any, n_params: int, where: str) -> str:
    if not isinstance(name, str) or not name:
        raise _err(path, f"{where}: projection model name missing")
    model = _MODEL_ALIASES.get(name.lower(), name)
    expected = MODEL_NUM_PARAMS.get(model)
    if expected is not None and n_params != expected:
        raise _err(path, f"{where}: model {model} needs {expected} params, got {n_params}")
    return model


def _parse_mps_camera(path: Path, cam: dict[str, Any], image_size: Any, where: str) -> CameraCalibration:
    """One ``CameraCalibrations`` entry -> CameraCalibration (validates quaternion and params)."""
    try:
        label = str(cam["Label"])
        extr = cam["T_Device_Camera"]
        t = np.asarray(extr["Translation"], dtype=np.float64).reshape(3)
        w, xyz = extr["UnitQuaternion"]
        x, y, z = (float(v) for v in xyz)
        proj = cam["Projection"]
        params = np.asarray(proj["Params"], dtype=np.float64).reshape(-1)
        name = proj["Name"]
    except (KeyError, TypeError, ValueError) as exc:
        raise _err(path, f"{where}: malformed camera calibration entry ({exc!r})") from exc
    norm = float(np.linalg.norm([w, x, y, z]))
    if not np.isfinite(norm) or abs(norm - 1.0) > QUAT_NORM_TOL:
        raise _err(path, f"{where} ({label}): UnitQuaternion not unit-norm (norm={norm:.6g})")
    if not np.isfinite(params).all() or not np.isfinite(t).all():
        raise _err(path, f"{where} ({label}): NaN/inf in projection params or translation")
    T = np.eye(4)
    T[:3, :3] = _quat_wxyz_to_matrix(float(w), x, y, z)
    T[:3, 3] = t
    _check_rigid(path, T, f"{where} ({label})")
    size = None
    if image_size is not None:
        size = (int(image_size[0]), int(image_size[1]))
    return CameraCalibration(
        label=label,
        T_device_camera=T,
        model=_normalize_model(path, name, params.size, f"{where} ({label})"),
        params=params,
        image_size=size,
        serial_number=str(cam.get("SerialNumber", "")),
    )


def _fix_legacy_json(s: str) -> str:
    return s.replace("True", "true").replace("False", "false").replace("'", '"')


def read_online_calibration(path: str | Path, label: str = RGB_LABEL) -> list[tuple[int, CameraCalibration]]:
    """Read every record of ``online_calibration.jsonl`` for camera ``label`` as (tracking_us, calib).

    Raises if a line is not JSON, lacks the camera, or timestamps do not strictly increase.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found")
    lines = path.read_text(encoding="utf-8").splitlines()
    out: list[tuple[int, CameraCalibration]] = []
    labels_seen: set[str] = set()
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        where = f"line {i + 1}"
        try:
            doc = json.loads(line)
        except json.JSONDecodeError as exc:
            trunc = " (truncated last line?)" if i == len(lines) - 1 else ""
            raise _err(path, f"{where}: invalid JSON{trunc}: {exc.msg}") from exc
        if not isinstance(doc, dict) or "tracking_timestamp_us" not in doc or "CameraCalibrations" not in doc:
            raise _err(path, f"{where}: missing tracking_timestamp_us or CameraCalibrations")
        cams = doc["CameraCalibrations"]
        if isinstance(doc["tracking_timestamp_us"], str):  # pre-June-2023 format
            cams = json.loads(_fix_legacy_json(cams)) if isinstance(cams, str) else cams
        ts = int(doc["tracking_timestamp_us"])
        sizes = doc.get("ImageSizes")
        found = None
        for k, cam in enumerate(cams):
            labels_seen.add(str(cam.get("Label")))
            if cam.get("Label") == label:
                size = sizes[k] if sizes is not None and k < len(sizes) else None
                found = _parse_mps_camera(path, cam, size, where)
                break
        if found is None:
            raise _err(path, f"{where}: no camera with Label {label!r} (labels: {sorted(labels_seen)})")
        if out and ts <= out[-1][0]:
            kind = "duplicate" if ts == out[-1][0] else "non-increasing"
            raise _err(path, f"{where}: {kind} tracking_timestamp_us {ts} after {out[-1][0]}")
        out.append((ts, found))
    if not out:
        raise _err(path, "empty file: no calibration records")
    return out


def read_calibration_json(path: str | Path) -> CameraCalibration:
    """Read our single-camera ``calibration.json`` fallback (format in the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise _err(path, f"invalid JSON: {exc.msg} (line {exc.lineno})") from exc
    missing = [k for k in ("T_device_camera", "model", "params", "image_size") if k not in doc]
    if missing:
        raise _err(path, f"missing key(s): {', '.join(missing)}")
    try:
        T = np.asarray(doc["T_device_camera"], dtype=np.float64)
        params = np.asarray(doc["params"], dtype=np.float64).reshape(-1)
        w, h = (int(v) for v in doc["image_size"])
    except (TypeError, ValueError) as exc:
        raise _err(path, f"malformed value ({exc})") from exc
    if not np.isfinite(params).all():
        raise _err(path, "NaN/inf in params")
    if w <= 0 or h <= 0:
        raise _err(path, f"image_size must be positive, got {[w, h]}")
    label = str(doc.get("label", RGB_LABEL))
    if label != RGB_LABEL:
        raise _err(path, f"label {label!r} is not the RGB camera ({RGB_LABEL!r}): the converter needs its calibration")
    return CameraCalibration(
        label=label,
        T_device_camera=_check_rigid(path, T, "T_device_camera"),
        model=_normalize_model(path, doc["model"], params.size, "model"),
        params=params,
        image_size=(w, h),
    )


# projectaria-tools ``CameraModelType`` names -> the model names of MPS files.
PROJECTARIA_MODELS = {
    "FISHEYE624": "FisheyeRadTanThinPrism",
    "KANNALA_BRANDT_K3": "KannalaBrandtK3",
    "LINEAR": "Linear",
    "SPHERICAL": "Spherical",
}


def calibration_from_projectaria(calib: Any) -> CameraCalibration:
    """Our :class:`CameraCalibration` from a projectaria-tools ``CameraCalibration`` (VRS or device calibration)."""
    model = calib.get_model_name()
    name = PROJECTARIA_MODELS.get(getattr(model, "name", str(model)).split(".")[-1])
    if name is None:
        raise ValueError(f"Aria camera {calib.get_label()!r}: unsupported projection model {model}")
    width, height = (int(v) for v in calib.get_image_size())
    return CameraCalibration(
        label=str(calib.get_label()),
        T_device_camera=np.asarray(calib.get_transform_device_camera().to_matrix(), dtype=np.float64),
        model=name,
        params=np.asarray(calib.get_projection_params(), dtype=np.float64),
        image_size=(width, height),
        serial_number=str(calib.get_serial_number()),
    )


def rgb_calibration(path: str | Path, label: str = RGB_LABEL) -> CameraCalibration:
    """One calibration for the recording: the middle (median-time) online record, or calibration.json.

    Dispatches on the suffix: ``.jsonl`` -> :func:`read_online_calibration`, ``.json`` -> fallback.
    """
    path = Path(path)
    if path.suffix == ".json":
        return read_calibration_json(path)
    records = read_online_calibration(path, label=label)
    return records[len(records) // 2][1]


# Aria stores RGB frames rotated: the sensor's +x axis points down the wearer's face. The upright view
# (what projectaria_tools' ``rotate_upright`` shows) is the sensor frame turned -90 degrees about its
# optical axis: upright x = -sensor y, upright y = sensor x, upright z = sensor z.
T_SENSOR_UPRIGHT = np.array([[0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def stored_rotated(calibration: CameraCalibration, upright: str = "auto") -> bool:
    """Whether stored frames need the upright rotation: ``auto`` = yes for the Aria fisheye sensor, else no.

    Aria's RGB sensor (Fisheye624) stores frames rotated by 90 degrees; a ``Pinhole`` calibration (e.g. the
    simulated person's) describes frames that are already upright.
    """
    if upright not in ("auto", "rotate", "none"):
        raise ValueError(f"upright must be 'auto', 'rotate' or 'none', got {upright!r}")
    return upright == "rotate" or (upright == "auto" and calibration.model == "FisheyeRadTanThinPrism")


def upright_T_device_camera(calibration: CameraCalibration, upright: str = "auto") -> np.ndarray:
    """T_device_camera of the upright ego camera: the frame the EMMA schema calls "camera"."""
    if stored_rotated(calibration, upright):
        return calibration.T_device_camera @ T_SENSOR_UPRIGHT
    return calibration.T_device_camera.copy()
