"""Configuration of the EMMA policy (paper Sec. IV-B/IV-C), registered with LeRobot as ``--policy.type=emma``.

Architecture (HPT-style, every size a CLI flag): shallow *stems* turn each modality into a fixed number of
tokens by cross-attention from learnable latent tokens -- a shared ego-image stem (human and robot), wrist
image stems (robot only), one proprioception stem per embodiment and a waypoint-history stem -- a *trunk*
of pre-norm self-attention blocks over ``chunk_size`` learnable action tokens prepended to the stem tokens,
and four shallow MLP *heads* on the action tokens: robot joints (K x 14), human end effectors (K x 6), base
navigation (K x 3 future base poses, or K x 2 base velocities) and task phase (K logits). Head sizes come from
the schema, not from ``output_features`` (``lerobot-eval`` resets those to the env's 16-D command).

Normalization is EMMA's own per-source z-score (``processor_emma``), so ``normalization_mapping`` is
IDENTITY for every feature type: LeRobot's pooled dataset statistics would mix the two sources and the
filler of absent modalities. Images are scaled with fixed ImageNet statistics inside the model.

Mobile-ALOHA-style baseline (paper Sec. V): the same architecture trained on robot teleoperation data only, its
base action the velocity (v, omega) the robot measured (converted with ``--convert.base_velocity=odometry``; its
``valid.base`` frames train the navigation head) and no phase modulation::

    lerobot-train --policy.type=emma --policy.use_phase_modulation=false --policy.navigation_target=velocity \\
        --dataset.repo_id=<static + mobile robot teleop dataset> ...

The paper's "w/o phase identification" ablation is ``--policy.use_phase_modulation=false`` on EMMA's data; its
"separate navigation and manipulation models" ablation is ``--policy.type=emma_separate`` (:class:`EmmaSeparateConfig`).
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields

import torch
from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamWConfig, CosineDecayWithWarmupSchedulerConfig

from lerobot_emma import schema
from lerobot_emma.embodiment.base import MAX_ANGULAR_VELOCITY, MAX_LINEAR_VELOCITY
from lerobot_emma.phase_control import PHASE_SWITCHES

from .targets import NAV_TARGET_SLICES

# What the human-trained navigation and phase heads read (``EmmaConfig.transfer_inputs``).
TRANSFER_INPUTS = ("all", "shared")

# Observation keys the policy reads (every EMMA dataset and the env provide all of them).
REQUIRED_INPUTS: tuple[str, ...] = (
    *schema.IMAGE_KEYS,
    schema.OBS_STATE,
    schema.OBS_EE_POS,
    schema.OBS_WAYPOINTS,
    schema.OBS_CAMERA_POSE,
    schema.OBS_BASE_POSE,
    schema.OBS_EMBODIMENT,
    schema.OBS_VALID,
)


# ``--policy.preset=cpu``: the model and run-time settings that train at >= 100 samples/s on 2 CPU cores
# (``make bench``'s training row) on a dataset at the training resolution (``lerobot-emma-resize-dataset``).
PRESETS: dict[str, dict[str, object]] = {
    "cpu": {
        "vision_backbone": "convnet",
        "backbone_stages": 3,
        "image_size": 64,
        "dim_model": 128,
        "n_heads": 4,
        "n_layers": 2,
        "dim_feedforward": 512,
        "head_hidden_dim": 128,
        "dropout": 0.0,  # attention dropout forces PyTorch's slow attention path (a third of the update time)
        "n_action_steps": 10,
        "transfer_inputs": "shared",
        # The navigation and phase heads read the top 70% of the ego image, shifted by up to 12 px in training. Open
        # loop on mobile-expert robot episodes while the robot drives (P(nav) of the current step): 0.06 with neither
        # (run 12), 0.50 with the crop alone, 1.00 with both, at step 2000; the robot's deck and grippers fill the
        # bottom of its image, and its fixed camera pitch is the person's handover pitch (the horizon's row told the
        # phase: with the crop alone, the same robot images shifted 10 px down gave 0.98).
        "transfer_ego_crop": 0.7,
        "transfer_ego_shift": 12,
        # The history seen from a pose a few cm and degrees off. The person's head drifts while they pick (4 cm and
        # 0.15 rad from where they started, at their switch) and the held robot base does not: without it the
        # navigation head read that drift as "the pick is done, back away" and the robot's exact history as
        # "stay" (run 16, validation seed 5004: the person's history with the robot's image gave a 0.25-m back step,
        # the robot's history with the person's image none).
        "waypoint_jitter_m": 0.05,
        "waypoint_jitter_rad": 0.15,
        # The navigation pass sees the walking person's view turned by up to 0.3 rad, with the path turned to match:
        # in the human data whom they walk to is centred, so nothing taught the heads to steer toward them (run 18's
        # robot turned a fixed 1.4 rad and drove past the person standing 0.48 rad right of its heading). It reads
        # the central 44 of 64 columns (+-0.6 rad). Only samples labelled navigation at t: with the pick's views
        # turned too (run 19), the robot turned in place at its switch instead of backing away, then stood still.
        "transfer_ego_yaw_rad": 0.3,
        "phase_switch": "wait",  # the paper's ramp turned run 8's base toward later navigation waypoints in the reach
        # No random shift (image_shift stays 0): at 64 px the glass's whole 30-cm range spans 8 ego pixels, and a
        # 4-px shift moved its apparent place by up to 15 cm. Step 4000 of the same training with and without it, on
        # validation seeds 5000..5009: never within 17 cm of the glass with it, within 5 cm in 4 and 10 cm in 7 without.
        "optimizer_lr": 5e-4,  # a small model from random init: 1e-4 was still far from fitting after 6000 steps
        "optimizer_lr_backbone": 5e-4,
        # bf16 autocast in lerobot-train and lerobot-eval, where bf16 is native (`bf16_autocast_is_native`): AMX-bf16
        # CPUs run the convs 1.5-3x faster; an AVX2-only CPU emulates bf16 (3.0 s per training step vs 0.2 s in fp32).
        "use_amp": True,
    },
}


def bf16_autocast_is_native(device: str | None) -> bool:
    """Whether bf16 autocast runs natively on ``device``: CUDA, or a CPU with AMX or AVX-512 BF16 instructions."""
    if device is not None and device.startswith("cuda") or device is None and torch.cuda.is_available():
        return True
    if device not in (None, "cpu"):
        return False
    return torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported()


@PreTrainedConfig.register_subclass("emma")
@dataclass
class EmmaConfig(PreTrainedConfig):
    """EMMA policy configuration; defaults are the paper-scale model sized for 10 Hz CPU re-planning.

    Args (beyond LeRobot's ``PreTrainedConfig``):
        preset: name in :data:`PRESETS` (``cpu``); every field still at its default takes the preset's value,
            explicit flags that differ from the default win (with ``navigation_target=velocity`` its yaw pass stays
            off). Expanded at construction (saved as None).
        chunk_size: K = M, action steps predicted per call (M learnable action tokens).
        n_action_steps: steps executed from each chunk before re-planning (3 = 10 Hz at 30 fps).
        temporal_ensemble_coeff: ACT's temporal ensembling at inference (LeRobot's ``ACTTemporalEnsembler``):
            re-plan every step and execute the exponentially weighted mean (w_i = exp(-coeff * i), i = 0 the
            oldest) of every chunk's command for this step; None executes chunks as planned. Needs
            ``n_action_steps=1``.
        fps: control rate; converts consecutive predicted base poses into (v, omega) commands.
        navigation_target: what the navigation head regresses: ``poses``, the chunk's future base poses in the base
            frame at t (EMMA: a human's retargeted path is a pose track), or ``velocity``, the base velocity (v,
            omega) of each step (the Mobile ALOHA baseline's base action: the robot's measured velocity). Both
            execute as the same (v, omega) commands; ``transfer_ego_yaw_rad`` turns pose targets, so needs ``poses``.
        vision_backbone: torchvision ResNet name for the image stems, or ``convnet`` (a light strided-conv
            stem for CPU training, see ``modeling_emma.ConvNetBackbone``).
        pretrained_backbone_weights: path of a local torchvision state-dict file, or None (random init,
            GroupNorm instead of BatchNorm). Weights are never downloaded.
        backbone_stages: ResNet stages (or convnet blocks) kept (1-4); fewer gives shallower, faster stems.
        image_size: images are resized to this height (width keeps the aspect ratio) before the backbone;
            None keeps the dataset resolution.
        image_shift: training-time random-shift augmentation (:func:`lerobot_emma.images.random_shift`), in
            pixels of the resized image; 0 disables it. Never applied at inference.
        proprio_dropout: training-time probability of hiding a sample's proprioception tokens from the trunk,
            so that the actions cannot be read off the state alone (the "copycat" failure of behaviour
            cloning); 0 disables it. Never applied at inference.
        waypoint_jitter_m / waypoint_jitter_rad: training-time std of a random SE(2) offset (x and y in metres,
            heading in radians) of the pose the waypoint history is expressed at, one per sample
            (``modeling_emma.offset_waypoints``); 0 disables it. Never applied at inference.
        n_image_tokens / n_proprio_tokens / n_waypoint_tokens: latent tokens emitted by each stem.
        transfer_inputs: what the navigation and phase heads (trained on human data only) read: ``all`` (the
            paper) the trunk's pass over every token, ``shared`` a second pass of the same trunk over the
            tokens both embodiments have (ego image, waypoint history), so that on the robot they see inputs
            of the kind they were trained on instead of robot proprioception and wrist tokens they never saw.
        transfer_ego_crop: with ``transfer_inputs=shared``, the fraction of the ego image's height, from the top,
            that the navigation and phase heads read (the same ego backbone and stem on the crop). The bottom of
            the ego image shows the body -- the robot's deck and grippers, the human's hands -- so there an image
            tells the embodiment apart; 1.0 reads the whole image.
        transfer_ego_shift: training-time random vertical shift (pixels of the resized image, edges replicated) of
            what the navigation and phase heads read; 0 disables it. A person's head pitch changes with the phase
            (about 49 deg down at the table, 20 walking, 35 at the handover) while the robot's camera pitch is fixed,
            so unshifted human images teach the horizon's row as the phase. Never applied at inference.
        transfer_ego_yaw_rad: training-time random yaw (uniform in +-value; human samples labelled navigation at t) of
            the navigation pass: the ego image it reads moves sideways by the pixels that turn moves the image centre
            (a pinhole camera of ``ego_fov_deg``) and the navigation targets are re-expressed in the turned frame, while
            the waypoint history is not. A person walks with whom they walk to centred in view; this shows them off to
            the side, with the path that turns toward them, so the heads learn to steer by what they see. The
            navigation pass then reads the image's centre, the largest turn's shift in from each side, in training and
            at inference alike, so a turned view is all image (a replicated edge would tell the turn). 0 disables it.
        ego_fov_deg: horizontal field of view of the ego image (the sim's and the converter's rectified camera).
        dim_model, n_heads, dim_feedforward, n_layers, dropout: trunk (and stem attention) sizes.
        use_phase_modulation: phase-aware control at inference (paper IV-C); False is the ablation and the
            Mobile-ALOHA-style baseline.
        phase_switch: how the base leaves a predicted manipulation phase (``phase_control.modulate_navigation``):
            ``ramp`` (paper IV-C) moves toward the chunk's first navigation waypoint at once, ``wait`` holds still
            until that waypoint's step and follows the predicted motion from there.
        navigation_latch: once the current step is predicted navigation, every step of the following chunks counts
            as navigation (arms hold, the base follows the navigation head) until the navigation head's chunk
            comes to rest (``phase_control.chunk_at_rest``); the phase head then decides again. For a phase head
            that sees a navigation start but not a walk in progress (its robot labels end where walking begins).
        arm_settle_speed: the arms finish their motion before the base moves: a chunk whose arm targets move faster
            than this (rad/s, grippers in opening fraction/s; ``phase_control.arms_moving`` over the executed steps)
            counts as manipulation throughout (arms follow the joints head, the base holds); None: the phase head
            alone decides. For a phase head that predicts navigation while the arm is still lifting: its arms would
            hold mid-motion, out over the table, while the base turns (run 13, validation seed 5000).
        max_linear_velocity / max_angular_velocity: base command limits (m/s, rad/s), paper Eq. 1.
        max_linear_acceleration / max_angular_acceleration: rate limits (m/s^2, rad/s^2) on the emitted base
            command from one step to the next (from rest at ``reset``); None: no limit.
        *_loss_weight: weight of each head's loss term.
        human_sample_weight / robot_sample_weight: per-source weight of a sample in the loss (LeRobot's
            sampler is fixed; weighting the loss is sampling that source more often, in expectation).
        min_std: a source whose own data varies less than this in a dimension borrows the other source's
            statistics for it (e.g. the waypoints of static robot data); else the std is 1.
    """

    preset: str | None = None

    # Input / output structure.
    n_obs_steps: int = 1
    chunk_size: int = 50
    n_action_steps: int = 3
    temporal_ensemble_coeff: float | None = None
    fps: int = schema.FPS
    waypoint_history: int = schema.WAYPOINT_HISTORY
    navigation_target: str = "poses"

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    # Stems.
    vision_backbone: str = "resnet18"
    pretrained_backbone_weights: str | None = None
    backbone_stages: int = 4
    image_size: int | None = 112
    image_shift: int = 0
    proprio_dropout: float = 0.0
    waypoint_jitter_m: float = 0.0
    waypoint_jitter_rad: float = 0.0
    n_image_tokens: int = 16
    n_proprio_tokens: int = 8
    n_waypoint_tokens: int = 4
    transfer_inputs: str = "all"
    transfer_ego_crop: float = 1.0
    transfer_ego_shift: int = 0
    transfer_ego_yaw_rad: float = 0.0
    ego_fov_deg: float = 90.0

    # Trunk.
    dim_model: int = 256
    n_heads: int = 8
    dim_feedforward: int = 1024
    n_layers: int = 6
    dropout: float = 0.1
    head_hidden_dim: int = 256

    # Inference.
    use_phase_modulation: bool = True
    phase_switch: str = "ramp"
    navigation_latch: bool = False
    arm_settle_speed: float | None = None
    max_linear_velocity: float = MAX_LINEAR_VELOCITY
    max_angular_velocity: float = MAX_ANGULAR_VELOCITY
    max_linear_acceleration: float | None = None
    max_angular_acceleration: float | None = None

    # Loss.
    joints_loss_weight: float = 1.0
    ee_loss_weight: float = 1.0
    nav_loss_weight: float = 1.0
    phase_loss_weight: float = 1.0
    human_sample_weight: float = 1.0
    robot_sample_weight: float = 1.0
    min_std: float = 1e-3

    # Training presets.
    optimizer_lr: float = 1e-4
    optimizer_lr_backbone: float = 1e-4
    optimizer_weight_decay: float = 1e-4
    optimizer_grad_clip_norm: float = 10.0
    scheduler_warmup_steps: int = 1000
    scheduler_decay_steps: int = 100_000
    scheduler_decay_lr: float = 1e-6

    def __post_init__(self):
        if self.preset is not None:
            self._apply_preset(self.preset)
        super().__post_init__()
        if not (self.vision_backbone.startswith("resnet") or self.vision_backbone == "convnet"):
            raise ValueError(
                f"vision_backbone must be a torchvision ResNet (resnet18, ...) or 'convnet', got {self.vision_backbone}"
            )
        if self.n_obs_steps != 1:
            raise ValueError(f"EMMA uses the current observation only: n_obs_steps must be 1, got {self.n_obs_steps}")
        if not 1 <= self.n_action_steps <= self.chunk_size:
            raise ValueError(f"n_action_steps must be in [1, chunk_size={self.chunk_size}], got {self.n_action_steps}")
        if self.temporal_ensemble_coeff is not None and self.n_action_steps != 1:
            raise ValueError(
                "temporal_ensemble_coeff re-plans every step: it needs --policy.n_action_steps=1, "
                f"got {self.n_action_steps}"
            )
        if self.transfer_inputs not in TRANSFER_INPUTS:
            raise ValueError(f"transfer_inputs must be one of {TRANSFER_INPUTS}, got {self.transfer_inputs!r}")
        if not 0.0 < self.transfer_ego_crop <= 1.0:
            raise ValueError(f"transfer_ego_crop must be in (0, 1], got {self.transfer_ego_crop}")
        if self.transfer_ego_shift < 0:
            raise ValueError(f"transfer_ego_shift must be >= 0 pixels, got {self.transfer_ego_shift}")
        if not 0.0 < self.ego_fov_deg < 180.0:
            raise ValueError(f"ego_fov_deg must be in (0, 180), got {self.ego_fov_deg}")
        if not 0.0 <= self.transfer_ego_yaw_rad < math.radians(self.ego_fov_deg) / 2:
            raise ValueError(
                f"transfer_ego_yaw_rad must be in [0, ego_fov_deg / 2) = [0, {math.radians(self.ego_fov_deg) / 2:.3f}) "
                f"rad, got {self.transfer_ego_yaw_rad}"
            )
        if (
            self.transfer_ego_crop < 1.0 or self.transfer_ego_shift or self.transfer_ego_yaw_rad
        ) and self.transfer_inputs != "shared":
            raise ValueError(
                "transfer_ego_crop, transfer_ego_shift and transfer_ego_yaw_rad change the navigation and phase pass: "
                "they need transfer_inputs=shared"
            )
        if self.navigation_target not in NAV_TARGET_SLICES:
            raise ValueError(
                f"navigation_target must be one of {tuple(NAV_TARGET_SLICES)}, got {self.navigation_target!r}"
            )
        if self.navigation_target != "poses" and self.transfer_ego_yaw_rad:
            raise ValueError(
                "transfer_ego_yaw_rad re-expresses pose targets in a turned frame: it needs navigation_target=poses"
            )
        if self.phase_switch not in PHASE_SWITCHES:
            raise ValueError(f"phase_switch must be one of {PHASE_SWITCHES}, got {self.phase_switch!r}")
        if self.navigation_latch and not self.use_phase_modulation:
            raise ValueError("navigation_latch latches a predicted phase: it needs --policy.use_phase_modulation=true")
        if self.arm_settle_speed is not None and (self.arm_settle_speed <= 0 or not self.use_phase_modulation):
            raise ValueError(
                f"arm_settle_speed must be positive or None and needs --policy.use_phase_modulation=true, got "
                f"{self.arm_settle_speed}"
            )
        if self.dim_model % self.n_heads:
            raise ValueError(f"dim_model ({self.dim_model}) must be divisible by n_heads ({self.n_heads})")
        for name in ("n_image_tokens", "n_proprio_tokens", "n_waypoint_tokens", "n_layers", "fps", "waypoint_history"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 1 <= self.backbone_stages <= 4:
            raise ValueError(
                f"backbone_stages must be in 1..4 (ResNet layer1..4 / convnet blocks), got {self.backbone_stages}"
            )
        if self.image_shift < 0:
            raise ValueError(f"image_shift must be >= 0 pixels, got {self.image_shift}")
        if min(self.waypoint_jitter_m, self.waypoint_jitter_rad) < 0:
            raise ValueError(
                f"waypoint_jitter_m and waypoint_jitter_rad must be >= 0, got {self.waypoint_jitter_m}, "
                f"{self.waypoint_jitter_rad}"
            )
        if not 0.0 <= self.proprio_dropout < 1.0:
            raise ValueError(f"proprio_dropout must be in [0, 1), got {self.proprio_dropout}")
        if self.image_size is not None and self.image_size < 32:
            raise ValueError(f"image_size must be >= 32 pixels or None, got {self.image_size}")
        if self.max_linear_velocity <= 0 or self.max_angular_velocity <= 0:
            raise ValueError("max_linear_velocity and max_angular_velocity must be positive")
        for name in ("max_linear_acceleration", "max_angular_acceleration"):
            if getattr(self, name) is not None and getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive or None, got {getattr(self, name)}")
        if min(self.human_sample_weight, self.robot_sample_weight) < 0:
            raise ValueError("human_sample_weight and robot_sample_weight must be >= 0")

    def _apply_preset(self, name: str) -> None:
        if name not in PRESETS:
            raise ValueError(f"unknown EMMA preset {name!r}; choose one of {sorted(PRESETS)}")
        defaults = {f.name: f.default for f in fields(self) if f.default is not MISSING}
        for key, value in PRESETS[name].items():
            if key == "use_amp":
                value = value and bf16_autocast_is_native(self.device)
            if key == "transfer_ego_yaw_rad" and self.navigation_target != "poses":
                continue  # the yaw pass re-expresses future poses: a velocity head (Mobile ALOHA's) has none to turn
            if getattr(self, key) == defaults[key]:
                setattr(self, key, value)
        self.preset = None

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> CosineDecayWithWarmupSchedulerConfig:
        return CosineDecayWithWarmupSchedulerConfig(
            num_warmup_steps=self.scheduler_warmup_steps,
            num_decay_steps=self.scheduler_decay_steps,
            peak_lr=self.optimizer_lr,
            decay_lr=self.scheduler_decay_lr,
        )

    def validate_features(self) -> None:
        """Every EMMA observation key must be an input; ``action`` is the schema's (31) or the command (16)."""
        missing = [key for key in REQUIRED_INPUTS if key not in self.input_features]
        if missing:
            raise ValueError(
                f"EMMA policy inputs lack {missing}: train on a dataset with schema.emma_features() "
                f"(got input features {sorted(self.input_features)})"
            )
        for key in schema.IMAGE_KEYS:
            if self.input_features[key].type is not FeatureType.VISUAL:
                raise ValueError(f"{key} must be an image feature, got {self.input_features[key].type}")
        waypoints = tuple(self.input_features[schema.OBS_WAYPOINTS].shape)
        if waypoints != (3 * self.waypoint_history,):
            raise ValueError(
                f"{schema.OBS_WAYPOINTS} has shape {waypoints}, expected ({3 * self.waypoint_history},): set "
                f"--policy.waypoint_history to the dataset's waypoint history length"
            )
        action = self.output_features.get(schema.ACTION)
        allowed = (len(schema.ACTION_NAMES), len(schema.ROBOT_COMMAND_NAMES))
        if action is not None and tuple(action.shape) not in ((allowed[0],), (allowed[1],)):
            raise ValueError(
                f"action must have {allowed[0]} dims (schema.ACTION_NAMES, training) or {allowed[1]} "
                f"(schema.ROBOT_COMMAND_NAMES, env/robot), got shape {tuple(action.shape)}"
            )

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        # K + 1 frames: step k uses the joint target / phase of frame t+k and the pose reached after it
        # (base pose, hands) of frame t+k+1 -- see targets.build_targets.
        return list(range(self.chunk_size + 1))

    @property
    def reward_delta_indices(self) -> None:
        return None


@PreTrainedConfig.register_subclass("emma_separate")
@dataclass
class EmmaSeparateConfig(EmmaConfig):
    """Separate navigation and manipulation models (the paper's ablation of the unified policy), every field EMMA's.

    Two networks of EMMA's architecture, trained together by one ``lerobot-train --policy.type=emma_separate`` run
    on the same co-training data: the manipulation model on the joints loss only, the navigation model on the hand,
    navigation and phase losses. At run time the navigation model's phase head switches between them (phase
    modulation, so it cannot be turned off): in navigation the base follows the navigation model and the arms
    hold; in manipulation the arms follow the manipulation model and the base holds.
    """

    def __post_init__(self):
        super().__post_init__()
        if not self.use_phase_modulation:
            raise ValueError(
                "emma_separate switches between its two models on the predicted phase: use_phase_modulation must be "
                "true (the unified policy without phase switching is --policy.type=emma --policy.use_phase_modulation="
                "false)"
            )
