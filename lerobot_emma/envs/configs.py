"""LeRobot ``EnvConfig`` of the EMMA simulation: ``--env.type=emma --env.task=handover_wine``.

``features`` / ``features_map`` declare every observation the env emits and the schema feature LeRobot maps
it to (``lerobot.envs.utils.preprocess_observation`` turns ``pixels/<cam>`` into
``observation.images.<cam>``, ``agent_pos`` into ``observation.state`` and any other key ``k`` into
``observation.k``), plus the 16-D robot command as ``action``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION

from lerobot_emma import schema
from lerobot_emma.embodiment.rig import CAMERA_NAMES
from lerobot_emma.envs.tasks import TASKS

__all__ = ["GYM_NAMESPACE", "EmmaEnvConfig", "gym_id"]

GYM_NAMESPACE = "lerobot_emma"


def gym_id(task: str) -> str:
    """Gymnasium id of an EMMA task."""
    return f"{GYM_NAMESPACE}/{task}-v0"


def _vector_features() -> dict[str, int]:
    feats = schema.emma_features()
    return {
        "agent_pos": len(schema.JOINT_NAMES),
        **{k: len(feats[f"observation.{k}"]["names"]) for k in ("ee_pos", "waypoints", "camera_pose", "base_pose")},
        "embodiment": 1,
        "valid": len(schema.OBS_VALID_NAMES),
    }


def _default_features(image_size: int = schema.IMAGE_SHAPE[0]) -> dict[str, PolicyFeature]:
    out = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(len(schema.ROBOT_COMMAND_NAMES),))}
    for cam in CAMERA_NAMES:
        out[f"pixels/{cam}"] = PolicyFeature(type=FeatureType.VISUAL, shape=(image_size, image_size, 3))
    for key, dim in _vector_features().items():
        out[key] = PolicyFeature(type=FeatureType.STATE, shape=(dim,))
    return out


def _default_features_map() -> dict[str, str]:
    out = {ACTION: ACTION, "agent_pos": schema.OBS_STATE}
    for cam in CAMERA_NAMES:
        out[f"pixels/{cam}"] = f"observation.images.{cam}"
    for key in _vector_features():
        if key != "agent_pos":
            out[key] = f"observation.{key}"
    return out


@EnvConfig.register_subclass("emma")
@dataclass
class EmmaEnvConfig(EnvConfig):
    """The EMMA MuJoCo tasks; ``task`` is one of :data:`lerobot_emma.envs.tasks.TASKS` (``handover_wine``, ...)."""

    task: str | None = "handover_wine"
    fps: int = schema.FPS
    episode_length: int | None = None  # control steps; default: the task's 2-minute limit
    image_size: int = schema.IMAGE_SHAPE[0]
    static: bool = False  # the task's arm-only segments, one per seed (base still)
    render_mode: str = "rgb_array"
    features: dict[str, PolicyFeature] = field(default_factory=_default_features)
    features_map: dict[str, str] = field(default_factory=_default_features_map)

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ValueError(f"--env.task={self.task!r} is not an EMMA task; choose one of {sorted(TASKS)}")
        if self.image_size != schema.IMAGE_SHAPE[0]:
            for cam in CAMERA_NAMES:
                self.features[f"pixels/{cam}"] = PolicyFeature(
                    type=FeatureType.VISUAL, shape=(self.image_size, self.image_size, 3)
                )

    @property
    def package_name(self) -> str:
        return "lerobot_emma.envs"

    @property
    def gym_id(self) -> str:
        return gym_id(str(self.task))

    @property
    def max_episode_steps(self) -> int:
        if self.episode_length is not None:
            return self.episode_length
        return int(round(TASKS[str(self.task)].episode_seconds * self.fps))

    @property
    def gym_kwargs(self) -> dict:
        return {
            "static": self.static,
            "image_size": self.image_size,
            "render_mode": self.render_mode,
            "fps": self.fps,
            "max_episode_steps": self.max_episode_steps,
        }
