"""A LeRobot ``Camera`` for Project Aria glasses streaming live RGB (``--robot.cameras.ego.type=aria``).

Uses the Project Aria Client SDK (``aria.sdk``, PyPI ``projectaria_client_sdk``; an optional extra, imported
only in ``connect``) the way its ``streaming_subscribe`` / undistortion samples do: ``DeviceClient.connect``,
``StreamingManager`` with a streaming profile and ephemeral certificates, the device's factory calibration
from ``sensors_calibration()``, and a ``StreamingClient`` observer receiving ``on_image_received`` for the RGB
camera. Frames are resampled into the schema's upright pinhole ego camera by the same
:class:`lerobot_emma.aria.rectify.Rectifier` that rectifies the human recordings (FISHEYE624 model, upright
rotation, ``fov_deg`` vertical field of view), so robot and human ego images share one camera model. Any
other LeRobot camera can stand in for the ego view (e.g. an OpenCV capture of the glasses' video).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from lerobot.cameras.camera import Camera
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from lerobot_emma import schema
from lerobot_emma.aria.calibration import CameraCalibration, calibration_from_projectaria
from lerobot_emma.aria.camera_models import PinholeCamera
from lerobot_emma.extras import import_extra
from lerobot_emma.robots.emma.config_aria_camera import AriaCameraConfig

if TYPE_CHECKING:
    from lerobot_emma.aria.rectify import Rectifier

logger = logging.getLogger(__name__)

SDK_HINT = (
    "The 'aria' camera needs the Project Aria Client SDK: `pip install projectaria_client_sdk` (Linux x86_64 or "
    "macOS), then pair the glasses with `aria auth pair` and check them with `aria-doctor`. Without it, give the "
    "ego view another LeRobot camera, e.g. --robot.cameras='{ego: {type: opencv, index_or_path: 0, fps: 30, "
    "width: 640, height: 480}, ...}'."
)


def import_aria_sdk() -> Any:
    """``aria.sdk``, or ImportError with the installation hint."""
    try:
        import aria.sdk as aria  # type: ignore[import-not-found]
    except ImportError as e:
        raise ImportError(f"{SDK_HINT} ({e})") from e
    return aria


def make_rectifier(
    calibration: CameraCalibration, frame: np.ndarray, config: AriaCameraConfig, size: tuple[int, int] | None = None
) -> Rectifier:
    """The schema's ego rectification for frames shaped like ``frame`` (target ``size`` = (width, height))."""
    from lerobot_emma.aria.rectify import Rectifier  # cv2: imported with the first frame

    width, height = size or (config.width, config.height)
    if width is None or height is None:
        width = height = schema.IMAGE_SHAPE[0]
    target = PinholeCamera.from_fov(int(width), int(height), config.fov_deg)
    upright = "auto" if config.rotate_upright else "none"
    return Rectifier(calibration, (frame.shape[1], frame.shape[0]), target, upright=upright)


class AriaCamera(Camera):
    """Latest rectified, upright RGB frame of streaming Aria glasses (see module docstring)."""

    def __init__(self, config: AriaCameraConfig) -> None:
        super().__init__(config)
        self.config = config
        self._lock = threading.Lock()
        self._new_frame = threading.Event()
        self._raw: np.ndarray | None = None
        self._stamp = 0.0
        self._device_client: Any = None
        self._device: Any = None
        self._manager: Any = None
        self._client: Any = None
        self.calibration: CameraCalibration | None = None
        self._rectifier: Rectifier | None = None
        self._aria: Any = None

    def __str__(self) -> str:
        return f"AriaCamera({self.config.interface}{' ' + self.config.device_ip if self.config.device_ip else ''})"

    @property
    def is_connected(self) -> bool:
        return self._client is not None

    @staticmethod
    def find_cameras() -> list[dict[str, Any]]:
        """The glasses reachable over USB (empty when the SDK is not installed or none is paired)."""
        try:
            aria = import_aria_sdk()
            client = aria.DeviceClient()
            device = client.connect()
        except Exception:  # noqa: BLE001 - discovery must not raise
            return []
        info = {"type": "aria", "id": getattr(device.info, "serial", "aria"), "name": "Project Aria glasses"}
        client.disconnect(device)
        return [info]

    # observer callback, called by the SDK's thread
    def on_image_received(self, image: np.ndarray, record: Any) -> None:
        if self._aria is None or record.camera_id != self._aria.CameraId.Rgb:
            return
        with self._lock:
            self._raw, self._stamp = image, time.monotonic()
        self._new_frame.set()

    def connect(self, warmup: bool = True) -> None:
        """Connect to the glasses, start RGB streaming, subscribe; wait for a first frame if ``warmup``."""
        if self.is_connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        aria = self._aria = import_aria_sdk()
        pa_calibration = import_extra(
            "projectaria_tools.core.calibration", "projectaria-tools", "aria", "The Aria camera"
        )
        cfg = self.config
        client_config = aria.DeviceClientConfig()
        if cfg.device_ip:
            client_config.ip_v4_address = cfg.device_ip
        self._device_client = aria.DeviceClient()
        self._device_client.set_client_config(client_config)
        try:
            self._device = self._device_client.connect()
        except Exception as e:
            raise ConnectionError(f"{self}: cannot connect to the Aria glasses ({e}); run `aria-doctor`") from e
        try:
            self._manager = self._device.streaming_manager
            streaming_config = aria.StreamingConfig()
            streaming_config.profile_name = cfg.profile_name
            if cfg.interface == "usb":
                streaming_config.streaming_interface = aria.StreamingInterface.Usb
            streaming_config.security_options.use_ephemeral_certs = True
            self._manager.streaming_config = streaming_config
            self._manager.start_streaming()

            calib = pa_calibration.device_calibration_from_json_string(self._manager.sensors_calibration())
            self.calibration = calibration_from_projectaria(calib.get_camera_calib("camera-rgb"))

            self._client = self._manager.streaming_client
            sub = self._client.subscription_config
            sub.subscriber_data_type = aria.StreamingDataType.Rgb
            sub.message_queue_size[aria.StreamingDataType.Rgb] = 1
            options = aria.StreamingSecurityOptions()
            options.use_ephemeral_certs = True
            sub.security_options = options
            self._client.subscription_config = sub
            self._client.set_streaming_client_observer(self)
            self._client.subscribe()
        except Exception:
            self.disconnect()
            raise
        if warmup:
            try:
                self.async_read(timeout_ms=cfg.timeout_s * 1000)
            except TimeoutError as e:
                self.disconnect()
                raise ConnectionError(f"{self}: no RGB frame within {cfg.timeout_s} s of subscribing") from e
        logger.info("%s connected", self)

    def _process(self, raw: np.ndarray) -> np.ndarray:
        """Rectify one streamed frame (the rectifier is built for the first frame's size)."""
        if self.calibration is None:
            raise RuntimeError(f"{self}: no RGB calibration (connect first)")
        if self._rectifier is None or self._rectifier.source_size != (raw.shape[1], raw.shape[0]):
            self._rectifier = make_rectifier(self.calibration, raw, self.config)
        return self._rectifier(np.ascontiguousarray(raw))

    def read(self) -> np.ndarray:
        """Wait for the next frame (up to ``timeout_s``) and return it rectified and upright."""
        return self.async_read(timeout_ms=self.config.timeout_s * 1000)

    def async_read(self, timeout_ms: float = 200) -> np.ndarray:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self} is not connected")
        if not self._new_frame.wait(timeout_ms / 1000):
            raise TimeoutError(f"{self}: no new RGB frame within {timeout_ms} ms")
        with self._lock:
            raw = self._raw
            self._new_frame.clear()
        assert raw is not None
        return self._process(raw)

    def read_latest(self, max_age_ms: int = 500) -> np.ndarray:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self} is not connected")
        with self._lock:
            raw, stamp = self._raw, self._stamp
        if raw is None:
            raise RuntimeError(f"{self} has not received a frame yet")
        age_ms = (time.monotonic() - stamp) * 1000
        if age_ms > max_age_ms:
            raise TimeoutError(f"{self}: latest RGB frame is {age_ms:.0f} ms old (> {max_age_ms} ms)")
        return self._process(raw)

    def disconnect(self) -> None:
        """Unsubscribe, stop streaming and release the glasses (each step attempted)."""
        if self._client is None and self._device is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        for step in (
            lambda: self._client.unsubscribe() if self._client is not None else None,
            lambda: self._manager.stop_streaming() if self._manager is not None else None,
            lambda: self._device_client.disconnect(self._device) if self._device is not None else None,
        ):
            try:
                step()
            except Exception as e:  # noqa: BLE001 - keep releasing
                logger.warning("%s: error while disconnecting: %s", self, e)
        self._client = self._manager = self._device = None
        self._new_frame.clear()
