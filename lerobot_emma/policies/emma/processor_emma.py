"""EMMA's processor pipelines: per-source normalization, action chunks in the frames at t, the 16-D command.

Preprocessor (saved as ``policy_preprocessor.json`` + safetensors, so ``--policy.path`` works offline):

1. ``rename_observations_processor``, ``to_batch_processor``, ``device_processor``: LeRobot's stock steps
   (their registry names are the keys ``lerobot-eval`` / ``lerobot-train`` override).
2. ``emma_split_robot_state``: a live or recorded ``observation.state`` in the flat
   ``robot_observation.ROBOT_STATE_NAMES`` layout (``emma`` / ``emma_sim`` robots) is split into the schema's
   observation keys.
3. ``normalizer_processor``: LeRobot's normalizer with EMMA's all-IDENTITY mapping (a no-op kept so that
   LeRobot's fine-tuning overrides find their step); EMMA never uses pooled dataset statistics.
4. ``emma_source_normalizer`` (:class:`EmmaSourceNormalizerStep`): expresses the world-frame action chunk in
   the frames at t (:func:`.targets.build_targets`, the torch twin of ``schema.express_action_chunk``) and z-scores
   state, hand/gripper positions, waypoints and targets with the statistics of each sample's own source
   (``observation.embodiment``). Flags are never normalized.

Postprocessor: ``emma_robot_command`` (:class:`EmmaRobotCommandStep`) checks and clamps the 16-D
``schema.ROBOT_COMMAND_NAMES`` command the policy decodes (joint limits, |v| <= 1.6 m/s, |omega| <= 1.5
rad/s), LeRobot's ``unnormalizer_processor`` (IDENTITY, see 3.) and ``device_processor`` (to CPU).

The model chunk that step 4 builds is described in :mod:`.targets`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, PolicyAction, TransitionKey
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    NormalizerProcessorStep,
    PolicyProcessorPipeline,
    ProcessorStep,
    ProcessorStepRegistry,
    RenameObservationsProcessorStep,
    UnnormalizerProcessorStep,
)
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from lerobot.utils.constants import POLICY_POSTPROCESSOR_DEFAULT_NAME, POLICY_PREPROCESSOR_DEFAULT_NAME
from torch import Tensor

from lerobot_emma import robot_observation, schema
from lerobot_emma.embodiment.base import MAX_ANGULAR_VELOCITY, MAX_LINEAR_VELOCITY
from lerobot_emma.robot_command import COMMAND_LOWER, COMMAND_UPPER

from .configuration_emma import EmmaConfig
from .stats import compute_source_stats, resolve_source_stats
from .targets import (
    ACTION_IS_PAD,
    N_QUANTITIES,
    NORMALIZED_OBS_KEYS,
    SOURCES,
    STATS_KEYS,
    build_targets,
    embodiment_index,
)

logger = logging.getLogger(__name__)

# Complementary batch entries the policy decodes with (per sample, the sample's source statistics).
DECODE_MEAN = "emma.action_mean"
DECODE_STD = "emma.action_std"
RAW_STATE = "emma.state_raw"
# The waypoint history's statistics per sample: training augmentation perturbs the history in metres and radians.
WAYPOINT_MEAN = "emma.waypoints_mean"
WAYPOINT_STD = "emma.waypoints_std"


# ------------------------------------------------------------------------------------------ steps
@ProcessorStepRegistry.register(name="emma_split_robot_state")
@dataclass
class EmmaSplitRobotStateStep(ProcessorStep):
    """Split a flat ``observation.state`` in ``robot_observation.ROBOT_STATE_NAMES`` order into the schema's keys."""

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        obs = transition.get(TransitionKey.OBSERVATION)
        if not obs or schema.OBS_STATE not in obs:
            return transition
        state = obs[schema.OBS_STATE]
        if state.shape[-1] == len(schema.JOINT_NAMES):
            return transition
        if state.shape[-1] != len(robot_observation.ROBOT_STATE_NAMES):
            raise ValueError(
                f"{schema.OBS_STATE} has {state.shape[-1]} values: expected {len(schema.JOINT_NAMES)} joints "
                f"(EMMA dataset / env) or the robot's flat layout of {len(robot_observation.ROBOT_STATE_NAMES)} "
                "(robot_observation.ROBOT_STATE_NAMES)"
            )
        tensor = torch.as_tensor(state)
        parts = robot_observation.split_robot_state(tensor.detach().cpu().numpy())
        obs = dict(obs)
        for key, value in parts.items():
            obs[key] = torch.from_numpy(np.ascontiguousarray(value)).to(device=tensor.device, dtype=torch.float32)
        transition = transition.copy()
        transition[TransitionKey.OBSERVATION] = obs
        return transition

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@ProcessorStepRegistry.register(name="emma_source_normalizer")
@dataclass
class EmmaSourceNormalizerStep(ProcessorStep):
    """Per-source z-score of observations and model-frame targets (paper IV-A); flags pass through.

    ``stats[source][key] = {"mean": (D,), "std": (D,)}`` for ``source`` in :data:`SOURCES` and ``key`` in
    :data:`STATS_KEYS` (``action`` in the model chunk's layout), as resolved by
    :func:`lerobot_emma.policies.emma.stats.resolve_source_stats`. Without stats (before ``load_state_dict``)
    it is the identity.
    """

    chunk_size: int = 50
    stats: dict[str, dict[str, dict[str, Any]]] | None = None
    _tensors: dict[str, Tensor] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        self._tensors = {}
        if self.stats:
            flat = {}
            for source, per_key in self.stats.items():
                for key, st in per_key.items():
                    for name in ("mean", "std"):
                        flat[f"{source}.{key}.{name}"] = torch.as_tensor(np.asarray(st[name]), dtype=torch.float32)
            self.load_state_dict(flat)
        self.stats = None  # the tensors are the state; keep the JSON config small

    def _stacked(self, key: str, stat: str, device: torch.device, width: int) -> Tensor:
        """(n_sources, D) statistic for ``key`` on ``device`` (identity if no stats were loaded)."""
        names = [f"{source}.{key}.{stat}" for source in SOURCES]
        if not all(name in self._tensors for name in names):
            fill = 0.0 if stat == "mean" else 1.0
            return torch.full((len(SOURCES), width), fill, device=device)
        stacked = torch.stack([self._tensors[name] for name in names]).to(device)
        if stacked.shape[-1] != width:
            raise ValueError(f"emma_source_normalizer: {key} stats have {stacked.shape[-1]} dims, data has {width}")
        return stacked

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        obs = transition.get(TransitionKey.OBSERVATION)
        if not obs:
            return transition
        for key in (*NORMALIZED_OBS_KEYS, schema.OBS_EMBODIMENT):
            if key not in obs:
                raise KeyError(f"emma_source_normalizer: observation lacks {key!r} (have {sorted(obs)})")
        obs = dict(obs)
        emb = embodiment_index(obs[schema.OBS_EMBODIMENT])
        comp = dict(transition.get(TransitionKey.COMPLEMENTARY_DATA) or {})
        comp[RAW_STATE] = obs[schema.OBS_STATE].float()
        for key in NORMALIZED_OBS_KEYS:
            x = obs[key].float()
            mean = self._stacked(key, "mean", x.device, x.shape[-1])[emb]
            std = self._stacked(key, "std", x.device, x.shape[-1])[emb]
            obs[key] = (x - mean) / std
            if key == schema.OBS_WAYPOINTS:
                comp[WAYPOINT_MEAN], comp[WAYPOINT_STD] = mean, std
        width = len(schema.ACTION_NAMES)
        a_mean = self._stacked(schema.ACTION, "mean", emb.device, width)[emb]
        a_std = self._stacked(schema.ACTION, "std", emb.device, width)[emb]
        comp[DECODE_MEAN], comp[DECODE_STD] = a_mean, a_std
        transition = transition.copy()
        action = transition.get(TransitionKey.ACTION)
        if isinstance(action, Tensor) and action.ndim == 3:
            if action.shape[1] != self.chunk_size + 1:
                raise ValueError(
                    f"emma_source_normalizer: action chunk has {action.shape[1]} frames, expected chunk_size + 1 = "
                    f"{self.chunk_size + 1} (EmmaConfig.action_delta_indices)"
                )
            pad = comp.get(ACTION_IS_PAD)
            targets = build_targets(action.float(), obs[schema.OBS_CAMERA_POSE], obs[schema.OBS_BASE_POSE], pad)
            q = slice(0, N_QUANTITIES)
            targets[..., q] = (targets[..., q] - a_mean[:, None, q]) / a_std[:, None, q]
            transition[TransitionKey.ACTION] = targets
        transition[TransitionKey.OBSERVATION] = obs
        transition[TransitionKey.COMPLEMENTARY_DATA] = comp
        return transition

    def get_config(self) -> dict[str, Any]:
        return {"chunk_size": self.chunk_size}

    def state_dict(self) -> dict[str, Tensor]:
        return {name: tensor.cpu() for name, tensor in self._tensors.items()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        expected = {f"{s}.{k}.{n}" for s in SOURCES for k in STATS_KEYS for n in ("mean", "std")}
        missing = expected - set(state)
        if missing:
            raise KeyError(f"emma_source_normalizer: statistics lack {sorted(missing)}")
        for name in expected:
            tensor = torch.as_tensor(state[name], dtype=torch.float32)
            if name.endswith(".std") and not bool((tensor > 0).all()):
                raise ValueError(f"emma_source_normalizer: {name} must be positive, got {tensor.tolist()}")
            self._tensors[name] = tensor.clone()

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@ProcessorStepRegistry.register(name="emma_robot_command")
@dataclass
class EmmaRobotCommandStep(ProcessorStep):
    """Check and clamp the 16-D robot command: ViperX joint limits, gripper in [0, 1], base (v, omega) limits."""

    max_linear_velocity: float = MAX_LINEAR_VELOCITY
    max_angular_velocity: float = MAX_ANGULAR_VELOCITY

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        action = transition.get(TransitionKey.ACTION)
        if not isinstance(action, Tensor):
            raise ValueError(f"emma_robot_command expects a tensor action, got {type(action).__name__}")
        if action.shape[-1] != len(schema.ROBOT_COMMAND_NAMES):
            raise ValueError(
                f"emma_robot_command: action has {action.shape[-1]} dims, expected the "
                f"{len(schema.ROBOT_COMMAND_NAMES)}-D schema.ROBOT_COMMAND_NAMES command"
            )
        if not bool(torch.isfinite(action).all()):  # EmmaPolicy holds instead of emitting one; another policy may not
            columns = torch.nonzero(~torch.isfinite(action))[:, -1].tolist()
            dims = sorted({schema.ROBOT_COMMAND_NAMES[i] for i in columns})
            raise ValueError(f"emma_robot_command: the policy emitted non-finite {dims}: refusing to pass it on")
        transition = transition.copy()
        transition[TransitionKey.ACTION] = clamp_robot_command(
            action, self.max_linear_velocity, self.max_angular_velocity
        )
        return transition

    def get_config(self) -> dict[str, Any]:
        return {"max_linear_velocity": self.max_linear_velocity, "max_angular_velocity": self.max_angular_velocity}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def clamp_robot_command(
    command: Tensor, max_v: float = MAX_LINEAR_VELOCITY, max_omega: float = MAX_ANGULAR_VELOCITY
) -> Tensor:
    """Clamp (..., 16) commands: arm joints to the ViperX limits, grippers to [0, 1], base to |v|, |omega| limits.

    Bounds are rounded inwards to the command's dtype, so a float32 command read back as float64 stays within.
    """
    lower, upper = COMMAND_LOWER.copy(), COMMAND_UPPER.copy()
    lower[14:], upper[14:] = (-max_v, -max_omega), (max_v, max_omega)
    lo = torch.as_tensor(lower, dtype=command.dtype, device=command.device)
    hi = torch.as_tensor(upper, dtype=command.dtype, device=command.device)
    lo_exact = torch.as_tensor(lower, device=command.device)
    hi_exact = torch.as_tensor(upper, device=command.device)
    lo = torch.where(lo.double() < lo_exact, torch.nextafter(lo, torch.zeros_like(lo) + torch.inf), lo)
    hi = torch.where(hi.double() > hi_exact, torch.nextafter(hi, torch.zeros_like(hi) - torch.inf), hi)
    return torch.maximum(torch.minimum(command, hi), lo)


# ------------------------------------------------------------------------------------------ factory
def make_emma_pre_post_processors(
    config: EmmaConfig,
    dataset_stats: dict[str, dict[str, Tensor]] | None = None,
    dataset_meta: Any | None = None,
    source_stats: dict[str, dict[str, dict[str, Any]]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """EMMA's pre/post-processors; per-source statistics come from ``source_stats`` or the dataset's files.

    ``dataset_meta`` (or the ``_runtime_dataset_meta`` that ``make_policy`` attaches to the config) gives the
    dataset root, whose parquet data :func:`stats.compute_source_stats` reads. ``dataset_stats`` (LeRobot's
    pooled statistics) are only handed to the IDENTITY stock normalizer.
    """
    if source_stats is None:
        meta = dataset_meta or getattr(config, "_runtime_dataset_meta", None)
        if meta is not None:
            raw = compute_source_stats(meta.root, config.chunk_size)
            source_stats = resolve_source_stats(raw, config.min_std)
        else:
            logger.warning("EMMA processors built without dataset: per-source normalization is the identity")
    features = {**config.input_features, **config.output_features}
    input_steps: list[ProcessorStep] = [
        RenameObservationsProcessorStep(rename_map={}),
        AddBatchDimensionProcessorStep(),
        DeviceProcessorStep(device=config.device),
        EmmaSplitRobotStateStep(),
        NormalizerProcessorStep(features=features, norm_map=config.normalization_mapping, stats=dataset_stats),
        EmmaSourceNormalizerStep(chunk_size=config.chunk_size, stats=source_stats),
    ]
    output_steps: list[ProcessorStep] = [
        EmmaRobotCommandStep(config.max_linear_velocity, config.max_angular_velocity),
        UnnormalizerProcessorStep(features=config.output_features, norm_map=config.normalization_mapping, stats=None),
        DeviceProcessorStep(device="cpu"),
    ]
    return (
        PolicyProcessorPipeline[dict[str, Any], dict[str, Any]](
            steps=input_steps, name=POLICY_PREPROCESSOR_DEFAULT_NAME
        ),
        PolicyProcessorPipeline[PolicyAction, PolicyAction](
            steps=output_steps,
            name=POLICY_POSTPROCESSOR_DEFAULT_NAME,
            to_transition=policy_action_to_transition,
            to_output=transition_to_policy_action,
        ),
    )


# ``--policy.type=emma_separate``: the same pipelines (LeRobot looks the factory up by the policy type's name).
make_emma_separate_pre_post_processors = make_emma_pre_post_processors
