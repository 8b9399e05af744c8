"""Settings of the simulated person and of its recording."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot_emma.human_sim.camera import CAMERA_MODELS, EgoCamera, make_camera


@dataclass(frozen=True)
class HumanDemoConfig:
    """Simulated person and recording settings (defaults: the schema's 30 fps, 224x224 upright pinhole, 90 deg)."""

    fps: float = 30.0
    image_size: int = 224
    camera_model: str = "pinhole"  # "pinhole" (upright) or "fisheye" (Aria-like, stored rotated)
    fov_deg: float | None = None  # camera field of view; None: 90 (pinhole, vertical) / 110 (fisheye circle)
    eye_height: float = 1.6
    trajectory_hz: float = 1000.0
    walk_speed: float = 0.9  # mean forward walking speed (m/s)
    turn_rate: float = 1.6  # mean in-place turn rate (rad/s)
    hand_noise_m: float = 0.001
    # How much one recording's way of working differs from the next (real demonstrators neither stand on the same
    # spot nor back away the same distance every time); the defaults give every seed the same path near the table.
    # ``handover_wine`` only. Uniform half ranges of the standing place (each axis) and heading at the table:
    stance_jitter_m: float = 0.0
    stance_jitter_rad: float = 0.0
    back_step_m: tuple[float, float] = (0.4, 0.4)  # range of the back step's length after the pick
    device_start_us: int = 12_000_000  # device clock at the first sample
    utc_start_ns: int = 1_700_000_000_000_000_000
    render: bool = True

    def __post_init__(self) -> None:
        checks = {
            "fps": 1.0 <= self.fps <= 120.0,
            "image_size": isinstance(self.image_size, int) and 16 <= self.image_size <= 2048,
            "eye_height": 1.2 <= self.eye_height <= 2.0,
            "trajectory_hz": 100.0 <= self.trajectory_hz <= 2000.0 and self.trajectory_hz >= 2 * self.fps,
            "walk_speed": 0.2 <= self.walk_speed <= 1.6,
            "turn_rate": 0.3 <= self.turn_rate <= 3.0,
            "hand_noise_m": 0.0 <= self.hand_noise_m <= 0.05,
            "stance_jitter_m": 0.0 <= self.stance_jitter_m <= 0.1,
            "stance_jitter_rad": 0.0 <= self.stance_jitter_rad <= 0.5,
            "back_step_m": len(self.back_step_m) == 2 and 0.2 <= self.back_step_m[0] <= self.back_step_m[1] <= 1.0,
            "device_start_us": self.device_start_us >= 0,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"HumanDemoConfig.{name}: invalid value {getattr(self, name)!r}")
        if self.camera_model not in CAMERA_MODELS:
            raise ValueError(
                f"HumanDemoConfig.camera_model must be one of {sorted(CAMERA_MODELS)}, got {self.camera_model!r}"
            )
        _ = self.camera  # validates size and field of view

    @property
    def varies_work(self) -> bool:
        """Whether recordings vary the stance and back step (see :attr:`stance_jitter_m`)."""
        return bool(self.stance_jitter_m or self.stance_jitter_rad or self.back_step_m != (0.4, 0.4))

    @property
    def camera(self) -> EgoCamera:
        """The exported RGB camera."""
        return make_camera(self.camera_model, self.image_size, self.fov_deg)
