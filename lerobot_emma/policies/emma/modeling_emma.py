"""The EMMA policy (paper Sec. IV-B/IV-C): HPT-style stems, a shared transformer trunk, four heads.

Tokens (per sample, one fixed layout so mixed human/robot batches run as one tensor)::

    [ M action tokens | ego (shared stem) | wrist left | wrist right | proprio (per embodiment) | waypoints ]

Each stem is shallow: a feature extractor (torchvision ResNet for images, a per-dimension / per-waypoint
linear embedding for vectors) followed by cross-attention from learnable latent tokens (HPT), so every stem
emits a fixed number of tokens. Wrist stems run only on robot samples with valid wrist images; the robot and
human proprioception stems run only on their own samples, into the same token slots. Absent modalities are
masked out of the trunk's attention (``key_padding_mask``) and invalid vector values are zeroed with their
validity embedded, so filler never changes a sample's output. The trunk is a stack of pre-norm
self-attention blocks (decoder-only, no encoder/cross-attention); attention is bidirectional because the
action tokens come first and must see the observations. Heads read the first M output tokens; with
``transfer_inputs=shared`` the navigation and phase heads read them from a second pass of the same trunk over the
action, ego and waypoint tokens only (wrist and proprioception tokens left out), the ego tokens optionally from
the top of the image only (``transfer_ego_crop``: the bottom shows the body, the robot's or the human's).

Co-training loss per head, masked per sample and step: joints (L1, robot samples), end effectors (L1, human
samples), navigation (L1, samples with valid base targets: human, mobile robot), phase (BCE, valid phase).

Inference decodes, per sample, with its source statistics (the preprocessor provides them): P(navigation)
from the phase head, ``phase_control.modulate_navigation`` on the base pose chunk (a velocity chunk,
``navigation_target=velocity``, integrated into poses first) and
``phase_control.arm_hold_mask`` on the joints (``use_phase_modulation``), then (v, omega) from consecutive
base poses, clamped to the limits, giving the 16-D ``schema.ROBOT_COMMAND_NAMES`` command chunk. ``select_action``
executes ``n_action_steps`` of each chunk or, with ``temporal_ensemble_coeff``, re-plans every step and executes
ACT's temporal ensemble of every chunk's command for that step.
"""

from __future__ import annotations

import logging
import math
import weakref
from collections import deque
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
import torchvision
from lerobot.policies.act.modeling_act import ACTTemporalEnsembler
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn
from torchvision.models._utils import IntermediateLayerGetter
from torchvision.ops.misc import FrozenBatchNorm2d

from lerobot_emma import schema
from lerobot_emma.geometry import se2_relative
from lerobot_emma.images import horizontal_shift, random_shift, resize_to_height, yaw_shift_pixels
from lerobot_emma.lerobot_compat import use_column_queries
from lerobot_emma.phase_control import arm_hold_mask, arms_moving, chunk_at_rest, modulate_navigation

from .configuration_emma import EmmaConfig, EmmaSeparateConfig
from .processor_emma import DECODE_MEAN, DECODE_STD, RAW_STATE, WAYPOINT_MEAN, WAYPOINT_STD, clamp_robot_command
from .targets import (
    FLAG_PHASE,
    NAV_TARGET_SLICES,
    embodiment_index,
    head_masks,
    head_slices,
    observation_dim_masks,
    wrap_angle_torch,
)

logger = logging.getLogger(__name__)
_S = schema.ACTION_SLICES
HUMAN, ROBOT = int(schema.Embodiment.HUMAN), int(schema.Embodiment.ROBOT)
HEADS = ("joints", "ee", "nav", "phase")
#: Logged at ``reset`` after an episode in which non-finite inputs made samples hold (steps summed over samples).
HELD_LOG = "EMMA policy: the arms held and the base stopped on %d of the last episode's %d steps (non-finite input)"
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
V_WRIST = schema.OBS_VALID_NAMES.index("wrist_images")


# ------------------------------------------------------------------------------------------- modules
CONVNET_CHANNELS = (32, 64, 128, 256)


class ConvNetBackbone(nn.Module):
    """Light CPU image stem: ``stages`` blocks of stride-2 3x3 conv + GroupNorm + GELU (random init).

    The CPU preset's backbone: at 64 px and 3 stages it costs ~1/20 of ResNet-18's first two stages and
    still gives an 8x8 feature map for the cross-attention stem. Returns ``{"feature_map": ...}`` like
    torchvision's ``IntermediateLayerGetter``.
    """

    def __init__(self, stages: int):
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 3
        for c_out in CONVNET_CHANNELS[:stages]:
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.GroupNorm(max(1, c_out // 16), c_out)]
            layers.append(nn.GELU())
            c_in = c_out
        self.body = nn.Sequential(*layers)

    def forward(self, x: Tensor) -> dict[str, Tensor]:
        return {"feature_map": self.body(x)}


def make_backbone(name: str, weights_path: str | None, stages: int = 4) -> tuple[nn.Module, int]:
    """An image feature extractor and its output channels.

    ``convnet``: :class:`ConvNetBackbone`. A torchvision ResNet name: the ResNet up to ``layer<stages>``
    (random init + GroupNorm, or a local weights file + frozen BatchNorm).
    """
    if name == "convnet":
        if weights_path is not None:
            raise ValueError("pretrained_backbone_weights applies to ResNet backbones, not to 'convnet'")
        return ConvNetBackbone(stages), CONVNET_CHANNELS[stages - 1]
    builder = getattr(torchvision.models, name, None)
    if builder is None:
        raise ValueError(f"torchvision has no model {name!r}")
    if weights_path is None:
        model = builder(weights=None, norm_layer=lambda c: nn.GroupNorm(max(1, c // 16), c))
    else:
        path = Path(weights_path).expanduser()
        if not path.is_file():
            raise FileNotFoundError(f"pretrained_backbone_weights: no file {path} (weights are never downloaded)")
        model = builder(weights=None, norm_layer=FrozenBatchNorm2d)
        state = torch.load(path, map_location="cpu", weights_only=True)
        try:
            model.load_state_dict(state.get("state_dict", state) if isinstance(state, dict) else state)
        except RuntimeError as err:
            raise ValueError(f"{path}: not a torchvision {name} state dict ({err})") from err
    channels = model.fc.in_features // 2 ** (4 - stages)
    return IntermediateLayerGetter(model, return_layers={f"layer{stages}": "feature_map"}), channels


def sincos_2d(h: int, w: int, dim: int, device: torch.device) -> Tensor:
    """(h*w, dim) fixed 2D sine-cosine position embedding (half the channels per image axis)."""
    quarter = dim // 4
    freq = torch.exp(-math.log(10000.0) * torch.arange(quarter, device=device) / max(quarter, 1))
    ys, xs = torch.meshgrid(torch.arange(h, device=device), torch.arange(w, device=device), indexing="ij")
    parts = []
    for coord in (ys.reshape(-1, 1).float(), xs.reshape(-1, 1).float()):
        parts += [torch.sin(coord * freq), torch.cos(coord * freq)]
    emb = torch.cat(parts, dim=-1)
    return F.pad(emb, (0, dim - emb.shape[-1]))


class CrossAttentionStem(nn.Module):
    """HPT stem head: ``n_tokens`` learnable latents attend once to a modality's feature tokens."""

    def __init__(self, dim: int, n_tokens: int, n_heads: int, dropout: float):
        super().__init__()
        self.latents = nn.Parameter(torch.randn(n_tokens, dim) * 0.02)
        self.norm_q, self.norm_kv, self.norm_ff = nn.LayerNorm(dim), nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.attn = nn.MultiheadAttention(dim, n_heads, dropout=dropout, batch_first=True)
        self.ff = nn.Sequential(nn.Linear(dim, 2 * dim), nn.GELU(), nn.Linear(2 * dim, dim))

    def forward(self, features: Tensor) -> Tensor:
        q = self.latents.expand(features.shape[0], -1, -1)
        kv = self.norm_kv(features)
        x = q + self.attn(self.norm_q(q), kv, kv, need_weights=False)[0]
        return x + self.ff(self.norm_ff(x))


class ImageStem(nn.Module):
    """Backbone feature map -> 1x1 projection + 2D position embedding -> cross-attention to latents."""

    def __init__(self, channels: int, config: EmmaConfig):
        super().__init__()
        self.proj = nn.Conv2d(channels, config.dim_model, kernel_size=1)
        self.stem = CrossAttentionStem(config.dim_model, config.n_image_tokens, config.n_heads, config.dropout)

    def forward(self, feature_map: Tensor) -> Tensor:
        x = self.proj(feature_map)
        b, d, h, w = x.shape
        tokens = x.flatten(2).transpose(1, 2) + sincos_2d(h, w, d, x.device)
        return self.stem(tokens)


class VectorStem(nn.Module):
    """Proprioception / waypoints: one token per item (value embedding + item and validity embeddings)."""

    def __init__(self, n_items: int, item_dim: int, n_tokens: int, config: EmmaConfig):
        super().__init__()
        self.n_items, self.item_dim = n_items, item_dim
        self.value = nn.Linear(item_dim, config.dim_model)
        self.item = nn.Parameter(torch.randn(n_items, config.dim_model) * 0.02)
        self.valid = nn.Parameter(torch.randn(n_items, config.dim_model) * 0.02)
        self.stem = CrossAttentionStem(config.dim_model, n_tokens, config.n_heads, config.dropout)

    def forward(self, values: Tensor, valid: Tensor) -> Tensor:
        """``values`` (B, n_items * item_dim) normalized, ``valid`` (B, n_items) in {0, 1}."""
        b = values.shape[0]
        v = valid.reshape(b, self.n_items, 1).to(values.dtype)
        x = values.reshape(b, self.n_items, self.item_dim) * v  # filler never enters
        return self.stem(self.value(x) + self.item + v * self.valid)


def offset_waypoints(waypoints: Tensor, mean: Tensor, std: Tensor, offset: Tensor) -> Tensor:
    """The normalized (B, 3 * K) poses (the waypoint history, or a base-pose chunk) as seen from the pose at
    ``offset`` (B, 3: x, y, heading) in the frame at t, per sample; ``mean`` and ``std`` (B, 3 * K) are the
    statistics they were normalized with.

    Every pose of a sample moves together, so the path keeps its shape and only its placement relative to "here"
    changes.
    """
    b = waypoints.shape[0]
    raw = (waypoints * std + mean).reshape(b, -1, 3)
    cos, sin = torch.cos(offset[:, 2:3]), torch.sin(offset[:, 2:3])
    dx, dy = raw[..., 0] - offset[:, 0:1], raw[..., 1] - offset[:, 1:2]
    moved = torch.stack(
        [cos * dx + sin * dy, -sin * dx + cos * dy, wrap_angle_torch(raw[..., 2] - offset[:, 2:3])], dim=-1
    )
    return (moved.reshape(b, -1) - mean) / std


def turn_nav_targets(targets: Tensor, mean: Tensor, std: Tensor, yaw: Tensor) -> Tensor:
    """The normalized model chunk ``targets`` (B, K, A) with its base poses re-expressed in the frame at t turned
    left by ``yaw`` (B,); ``mean`` and ``std`` (B, A) are the statistics it was normalized with."""
    b, k, _ = targets.shape
    cut = NAV_TARGET_SLICES["poses"]
    offset = torch.zeros(b, 3, device=targets.device, dtype=targets.dtype)
    offset[:, 2] = yaw
    poses = targets[..., cut].reshape(b, -1)
    turned = offset_waypoints(poses, mean[:, cut].repeat(1, k), std[:, cut].repeat(1, k), offset)
    out = targets.clone()
    out[..., cut] = turned.reshape(b, k, -1)
    return out


def navigation_poses(nav: Tensor, mean: Tensor, std: Tensor, navigation_target: str, fps: float) -> Tensor:
    """(B, K, 3) future base poses in the base frame at t from the navigation head's normalized output (B, K, 3 or
    2) and the samples' statistics ``mean``, ``std`` (B, A): poses as they are; velocities (v, omega) integrated
    from the origin, step k driving pose k-1 to pose k (explicit Euler: :func:`decode_commands` gives them back)."""
    cut = NAV_TARGET_SLICES[navigation_target]
    metric = nav * std[:, None, cut] + mean[:, None, cut]
    if navigation_target == "poses":
        return metric
    step, turn = metric[..., 0] / fps, metric[..., 1] / fps
    heading = torch.cumsum(turn, dim=1)
    before = heading - turn  # the heading each step starts from
    x, y = torch.cumsum(step * torch.cos(before), dim=1), torch.cumsum(step * torch.sin(before), dim=1)
    return torch.stack([x, y, heading], dim=-1)


def mlp_head(dim: int, hidden: int, out: int) -> nn.Sequential:
    """Shallow per-token MLP head."""
    return nn.Sequential(nn.Linear(dim, hidden), nn.GELU(), nn.Linear(hidden, out))


class EmmaModel(nn.Module):
    """Stems, trunk and heads; ``forward`` returns the raw (normalized) head outputs for the M action steps."""

    def __init__(self, config: EmmaConfig):
        super().__init__()
        self.config = config
        d = config.dim_model
        self.register_buffer("image_mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("image_std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        backbone = (config.vision_backbone, config.pretrained_backbone_weights, config.backbone_stages)
        self.ego_backbone, channels = make_backbone(*backbone)
        self.wrist_backbone, _ = make_backbone(*backbone)
        self.ego_stem = ImageStem(channels, config)
        self.wrist_left_stem = ImageStem(channels, config)
        self.wrist_right_stem = ImageStem(channels, config)
        n_joint, n_ee = len(schema.JOINT_NAMES), len(schema.EE_NAMES)
        self.robot_proprio_stem = VectorStem(n_joint + n_ee, 1, config.n_proprio_tokens, config)
        self.human_proprio_stem = VectorStem(n_ee, 1, config.n_proprio_tokens, config)
        self.waypoint_stem = VectorStem(config.waypoint_history, 3, config.n_waypoint_tokens, config)
        self.action_tokens = nn.Parameter(torch.randn(config.chunk_size, d) * 0.02)
        n_img, n_prop, n_wp = config.n_image_tokens, config.n_proprio_tokens, config.n_waypoint_tokens
        self.slots = (
            ("ego", n_img),
            ("wrist_left", n_img),
            ("wrist_right", n_img),
            ("proprio", n_prop),
            ("waypoints", n_wp),
        )
        self.slot_embed = nn.Parameter(torch.randn(len(self.slots), d) * 0.02)
        layer = nn.TransformerEncoderLayer(
            d,
            config.n_heads,
            config.dim_feedforward,
            config.dropout,
            activation="gelu",
            batch_first=True,
            norm_first=True,
        )
        self.trunk = nn.TransformerEncoder(layer, config.n_layers, norm=nn.LayerNorm(d), enable_nested_tensor=False)
        h = config.head_hidden_dim
        self.joints_head = mlp_head(d, h, n_joint)
        self.ee_head = mlp_head(d, h, n_ee)
        nav = NAV_TARGET_SLICES[config.navigation_target]
        self.nav_head = mlp_head(d, h, nav.stop - nav.start)
        self.phase_head = mlp_head(d, h, 1)

    def _images(self, x: Tensor) -> Tensor:
        if self.config.image_size is not None:
            x = resize_to_height(x, self.config.image_size)
        if self.training:
            x = random_shift(x, self.config.image_shift)
        return (x - self.image_mean) / self.image_std

    def forward(self, batch: dict[str, Tensor], transfer_yaw: Tensor | None = None) -> dict[str, Tensor]:
        """Head outputs; ``transfer_yaw`` (B,) turns the navigation pass's ego image (``transfer_ego_yaw_rad``)."""
        cfg = self.config
        ego = batch[schema.OBS_IMAGE_EGO]
        b, d, device = ego.shape[0], cfg.dim_model, ego.device
        emb = embodiment_index(batch[schema.OBS_EMBODIMENT]).to(device)
        valid = batch[schema.OBS_VALID].float().reshape(b, -1)
        masks = observation_dim_masks(valid, 3 * cfg.waypoint_history)

        ego = self._images(ego)
        ego_tokens = self.ego_stem(self.ego_backbone(ego)["feature_map"])
        dtype = ego_tokens.dtype

        # Wrist stems: robot samples with valid wrist images only.
        n_img = cfg.n_image_tokens
        wrist_rows = torch.nonzero((emb == ROBOT) & (valid[:, V_WRIST] > 0.5)).flatten()
        wrist_tokens = torch.zeros(b, 2 * n_img, d, device=device, dtype=dtype)
        if wrist_rows.numel():
            imgs = torch.cat(
                [batch[schema.OBS_IMAGE_WRIST_LEFT][wrist_rows], batch[schema.OBS_IMAGE_WRIST_RIGHT][wrist_rows]]
            )
            fmap = self.wrist_backbone(self._images(imgs))["feature_map"]
            n = wrist_rows.numel()
            computed = torch.cat([self.wrist_left_stem(fmap[:n]), self.wrist_right_stem(fmap[n:])], dim=1)
            wrist_tokens = wrist_tokens.index_put((wrist_rows,), computed)

        # Proprioception: one stem per embodiment, same token slots.
        state, ee = batch[schema.OBS_STATE].float(), batch[schema.OBS_EE_POS].float()
        proprio = torch.zeros(b, cfg.n_proprio_tokens, d, device=device, dtype=dtype)
        robot_rows = torch.nonzero(emb == ROBOT).flatten()
        human_rows = torch.nonzero(emb == HUMAN).flatten()
        if robot_rows.numel():
            values = torch.cat([state[robot_rows], ee[robot_rows]], dim=-1)
            ok = torch.cat([masks[schema.OBS_STATE][robot_rows], masks[schema.OBS_EE_POS][robot_rows]], dim=-1)
            proprio = proprio.index_put((robot_rows,), self.robot_proprio_stem(values, ok))
        if human_rows.numel():
            proprio = proprio.index_put(
                (human_rows,), self.human_proprio_stem(ee[human_rows], masks[schema.OBS_EE_POS][human_rows])
            )

        wp_valid = valid[:, schema.OBS_VALID_NAMES.index("waypoints")]
        waypoints = batch[schema.OBS_WAYPOINTS].float()
        if self.training and (cfg.waypoint_jitter_m or cfg.waypoint_jitter_rad):
            if WAYPOINT_MEAN not in batch:
                raise KeyError(f"waypoint jitter needs {WAYPOINT_MEAN!r}: run the EMMA preprocessor first")
            sigma = torch.tensor([cfg.waypoint_jitter_m, cfg.waypoint_jitter_m, cfg.waypoint_jitter_rad], device=device)
            offset = torch.randn(b, 3, device=device) * sigma
            waypoints = offset_waypoints(waypoints, batch[WAYPOINT_MEAN].float(), batch[WAYPOINT_STD].float(), offset)
        wp_tokens = self.waypoint_stem(waypoints, wp_valid[:, None].expand(b, cfg.waypoint_history))

        groups = (ego_tokens, wrist_tokens[:, :n_img], wrist_tokens[:, n_img:], proprio, wp_tokens)
        tokens = [self.action_tokens.expand(b, -1, -1)] + [g + self.slot_embed[i] for i, g in enumerate(groups)]
        ignore = torch.zeros(b, sum(t.shape[1] for t in tokens), dtype=torch.bool, device=device)
        start = cfg.chunk_size + n_img
        no_wrist = torch.ones(b, dtype=torch.bool, device=device)
        no_wrist[wrist_rows] = False
        ignore[:, start : start + 2 * n_img] = no_wrist[:, None]
        if self.training and cfg.proprio_dropout > 0:
            proprio_start = start + 2 * n_img
            hidden = torch.rand(b, device=device) < cfg.proprio_dropout
            ignore[:, proprio_start : proprio_start + cfg.n_proprio_tokens] |= hidden[:, None]
        ignore[:, -cfg.n_waypoint_tokens :] = (wp_valid < 0.5)[:, None]
        tokens = torch.cat(tokens, dim=1)
        out = self.trunk(tokens, src_key_padding_mask=ignore)[:, : cfg.chunk_size]
        transfer = out
        if cfg.transfer_inputs == "shared":
            # Navigation and phase transfer from human data: give them the tokens both embodiments have.
            keep = torch.cat(
                [torch.arange(start), torch.arange(tokens.shape[1] - cfg.n_waypoint_tokens, tokens.shape[1])]
            ).to(device)
            shared = tokens[:, keep]
            shift = cfg.transfer_ego_shift if self.training else 0
            if cfg.transfer_ego_crop < 1.0 or shift or cfg.transfer_ego_yaw_rad:
                top = ego[..., : max(1, round(ego.shape[-2] * cfg.transfer_ego_crop)), :]
                top = random_shift(top, shift, vertical_only=True)
                if cfg.transfer_ego_yaw_rad:  # the centre only, so that a turned view has no replicated edge
                    width = top.shape[-1]
                    if transfer_yaw is not None:
                        top = horizontal_shift(top, yaw_shift_pixels(transfer_yaw, width, cfg.ego_fov_deg))
                    margin = math.ceil(yaw_shift_pixels(torch.tensor(cfg.transfer_ego_yaw_rad), width, cfg.ego_fov_deg))
                    top = top[..., margin : width - margin]
                cropped = self.ego_stem(self.ego_backbone(top)["feature_map"]) + self.slot_embed[0]
                shared = torch.cat([shared[:, : cfg.chunk_size], cropped, shared[:, start:]], dim=1)
            transfer = self.trunk(shared, src_key_padding_mask=ignore[:, keep])[:, : cfg.chunk_size]
        return {
            "joints": self.joints_head(out),
            "ee": self.ee_head(out),
            "nav": self.nav_head(transfer),
            "phase": self.phase_head(transfer)[..., 0],
        }


# ------------------------------------------------------------------------------------------- policy
class HeldSteps:
    """Commands held because of a non-finite input since the episode began (summed over a batch's samples)."""

    def __init__(self) -> None:
        self.held = self.steps = 0

    def say_and_clear(self) -> None:
        """Log the count (:data:`HELD_LOG`) when any step held, and start counting again."""
        if self.held:
            logger.warning(HELD_LOG, self.held, self.steps)
        self.held = self.steps = 0


class EmmaPolicy(PreTrainedPolicy):
    """EMMA co-training policy; ``select_action`` emits the 16-D robot command (see module docstring)."""

    config_class = EmmaConfig
    name = "emma"

    def __init__(self, config: EmmaConfig, dataset_stats=None, dataset_meta=None, **kwargs):  # noqa: ANN001
        super().__init__(config)
        config.validate_features()
        # Chunk queries read only the ``action`` column instead of whole rows (images included): see
        # lerobot_compat.use_column_queries; values are unchanged.
        use_column_queries()
        self.config = config
        self.model = EmmaModel(config)
        self._held = HeldSteps()
        # Each reset says the previous episode's count; lerobot-eval never resets after its last episode, so that
        # one is said when the policy is collected or the process exits.
        weakref.finalize(self, self._held.say_and_clear)
        self.reset()

    def get_optim_params(self) -> list[dict]:
        backbone = [p for n, p in self.named_parameters() if "_backbone." in n and p.requires_grad]
        rest = [p for n, p in self.named_parameters() if "_backbone." not in n and p.requires_grad]
        return [{"params": rest}, {"params": backbone, "lr": self.config.optimizer_lr_backbone}]

    def reset(self) -> None:
        """Start an episode; says how many steps of the previous one held because of a non-finite input."""
        self._held.say_and_clear()
        self._action_queue: deque[Tensor] = deque([], maxlen=self.config.n_action_steps)
        if self.config.temporal_ensemble_coeff is not None:
            self._ensembler = ACTTemporalEnsembler(self.config.temporal_ensemble_coeff, self.config.chunk_size)
        self._last_command: Tensor | None = None  # (B, 16), the last command select_action emitted
        self._warned: set[str] = set()
        self._planned_holds = 0  # samples of the last planned chunk that hold (non-finite input)
        self._navigating: np.ndarray | None = None  # (B,) navigation latched (config.navigation_latch)

    def head_outputs(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The raw (normalized) output of every head for a preprocessed batch."""
        return self.model(batch)

    # ------------------------------------------------------------------ training
    def per_head_losses(self, batch: dict[str, Tensor]) -> tuple[dict[str, Tensor], dict[str, Tensor], Tensor]:
        """Per-sample head losses (B,) and activity (B,) of each head, plus the embodiment index (B,)."""
        targets = batch[schema.ACTION]
        if targets.ndim != 3 or targets.shape[1] != self.config.chunk_size:
            raise ValueError(
                f"action must be the preprocessed (B, {self.config.chunk_size}, {len(schema.ACTION_NAMES)}) model "
                f"chunk (run the EMMA preprocessor), got {tuple(targets.shape)}"
            )
        emb = embodiment_index(batch[schema.OBS_EMBODIMENT]).to(targets.device)
        if self.training and self.config.transfer_ego_yaw_rad:
            yaw = (torch.rand(emb.shape[0], device=targets.device) * 2 - 1) * self.config.transfer_ego_yaw_rad
            navigating = targets[:, 0, _S["phase"].start] * targets[:, 0, FLAG_PHASE] > 0.5
            yaw = torch.where((emb == HUMAN) & navigating, yaw, torch.zeros_like(yaw))
            pred = self.model(batch, transfer_yaw=yaw)
            targets = turn_nav_targets(targets, batch[DECODE_MEAN].float(), batch[DECODE_STD].float(), yaw)
        else:
            pred = self.head_outputs(batch)
        masks = head_masks(targets, emb, self.config.navigation_target)
        cuts = head_slices(self.config.navigation_target)
        errors = {head: (pred[head] - targets[..., cuts[head]]).abs() for head in ("joints", "ee", "nav")}
        errors["phase"] = F.binary_cross_entropy_with_logits(
            pred["phase"], targets[..., _S["phase"]][..., 0], reduction="none"
        )[..., None]
        losses, active = {}, {}
        for head, err in errors.items():
            mask = masks[head]
            count = mask.sum(dim=(1, 2))
            losses[head] = (err * mask).sum(dim=(1, 2)) / count.clamp_min(1.0)
            active[head] = (count > 0).to(err.dtype)
        return losses, active, emb

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        """Masked co-training loss; ``reduction="none"`` gives per-sample losses (LeRobot sample weighting)."""
        losses, active, emb = self.per_head_losses(batch)
        cfg = self.config
        weight = torch.where(emb == ROBOT, cfg.robot_sample_weight, cfg.human_sample_weight).to(losses["nav"].dtype)
        lam = {
            "joints": cfg.joints_loss_weight,
            "ee": cfg.ee_loss_weight,
            "nav": cfg.nav_loss_weight,
            "phase": cfg.phase_loss_weight,
        }
        info: dict[str, float] = {"n_human": int((emb == HUMAN).sum()), "n_robot": int((emb == ROBOT).sum())}
        if reduction == "none":
            per_sample = sum(lam[h] * losses[h] * active[h] for h in HEADS) * weight
            for h in HEADS:
                info[f"{h}_loss"] = float((losses[h] * active[h]).detach().sum() / active[h].sum().clamp_min(1.0))
            return per_sample, info
        if reduction != "mean":
            raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}")
        total = losses["nav"].new_zeros(())
        for h in HEADS:
            w = weight * active[h]
            head_loss = (w * losses[h]).sum() / w.sum().clamp_min(1e-8)
            total = total + lam[h] * head_loss
            info[f"{h}_loss"] = float(head_loss.detach())
        return total, info

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        """(B, chunk_size, 16) robot commands: joint targets + base (v, omega), phase-modulated and clamped."""
        self.eval()
        for key in (DECODE_MEAN, DECODE_STD, RAW_STATE):
            if key not in batch:
                raise KeyError(f"batch lacks {key!r}: run the EMMA preprocessor (policy_preprocessor) first")
        batch, broken = self._finite_inputs(batch)
        pred = self.head_outputs(batch)
        mean, std = batch[DECODE_MEAN].float(), batch[DECODE_STD].float()
        joints = pred["joints"] * std[:, None, _S["joints"]] + mean[:, None, _S["joints"]]
        nav = navigation_poses(pred["nav"], mean, std, self.config.navigation_target, self.config.fps)
        p_nav = torch.sigmoid(pred["phase"]).double().cpu().numpy()
        nav = nav.double().cpu().numpy()
        if self.config.navigation_latch:
            p_nav = self._latch_navigation(p_nav, nav)
        q = joints.double().cpu().numpy()
        reference = self._hold_reference(batch[RAW_STATE]).double().cpu().numpy()
        if self.config.arm_settle_speed is not None:
            steps = self.config.n_action_steps
            p_nav[arms_moving(q, reference, steps, self.config.fps, self.config.arm_settle_speed)] = 0.0
        commands = decode_commands(
            q,
            nav,
            p_nav,
            reference,
            fps=self.config.fps,
            use_phase_modulation=self.config.use_phase_modulation,
            phase_switch=self.config.phase_switch,
        )
        out = torch.from_numpy(commands).to(device=joints.device, dtype=torch.float32)
        self._planned_holds = int(broken.sum())
        if broken.any():  # hold the arms, stop the base
            out[broken, :, :14] = self._hold_joints(batch[RAW_STATE].float(), broken)[:, None]
            out[broken, :, 14:] = 0.0
        return clamp_robot_command(out, self.config.max_linear_velocity, self.config.max_angular_velocity)

    def _latch_navigation(self, p_nav: np.ndarray, nav: np.ndarray) -> np.ndarray:
        """``navigation_latch``: P(nav) (B, K) with every step navigation for a sample latched in navigation, whose
        base chunk ``nav`` (B, K, 3) has not come to rest; a current step predicted navigation latches the next."""
        latched = self._navigating if self._navigating is not None else np.zeros(len(p_nav), dtype=bool)
        moving = ~chunk_at_rest(nav)
        walking = latched & moving
        self._navigating = (walking | (p_nav[:, 0] > 0.5)) & moving
        out = p_nav.copy()
        out[walking] = 1.0
        return out

    def _finite_inputs(self, batch: dict[str, Tensor]) -> tuple[dict[str, Tensor], Tensor]:
        """``batch`` with non-finite values zeroed, and (B,) True where such a value sat in a *valid* input.

        Non-finite filler of an invalid dim is harmless (the stems never read it); a non-finite valid input makes
        that sample hold its arms and stop its base (:meth:`predict_action_chunk`), with one warning per key.
        """
        b = batch[schema.OBS_STATE].shape[0]
        valid = batch[schema.OBS_VALID].float().reshape(b, -1)
        masks = observation_dim_masks(torch.nan_to_num(valid), 3 * self.config.waypoint_history)
        out, broken = dict(batch), torch.zeros(b, dtype=torch.bool, device=valid.device)
        for key, mask in masks.items():
            x = batch[key].float()
            finite = torch.isfinite(x)
            bad = (~finite & (mask > 0.5)).any(dim=-1)
            if bad.any() and key not in self._warned:
                self._warned.add(key)
                logger.warning("EMMA policy: %s is not finite; the arms hold and the base stops until it is", key)
            broken |= bad
            out[key] = torch.where(finite, x, torch.zeros_like(x))
        return out, broken

    def _hold_reference(self, state: Tensor) -> Tensor:
        """(B, 14) targets an arm holds at a navigation step that starts a chunk: the last command's (a gripper closed
        on an object keeps squeezing it; its measured opening would let go), the measured joints before any."""
        if self._last_command is None or self._last_command.shape[0] != state.shape[0]:
            return state
        return self._last_command[:, :14].to(state.dtype)

    def _hold_joints(self, state: Tensor, rows: Tensor) -> Tensor:
        """Joint targets that hold the arms of ``rows``: the measured joints, else the last command's targets."""
        hold = state[rows]
        unknown = ~torch.isfinite(hold).all(dim=-1)
        if unknown.any():
            if self._last_command is None or self._last_command.shape[0] != state.shape[0]:
                raise ValueError(
                    f"{schema.OBS_STATE} is not finite and the policy has sent no command to hold: cannot hold the arms"
                )
            hold[unknown] = self._last_command[rows][unknown, :14].to(hold.dtype)
        return hold

    @torch.no_grad()
    def _limit_base_acceleration(self, command: Tensor) -> Tensor:
        """(B, 16) ``command`` with its base (v, omega) moved at most acceleration / fps from the last one emitted."""
        limits = (self.config.max_linear_acceleration, self.config.max_angular_acceleration)
        if limits == (None, None):
            return command
        last = self._last_command
        previous = torch.zeros_like(command[:, 14:]) if last is None or last.shape != command.shape else last[:, 14:]
        out = command.clone()
        for i, limit in enumerate(limits):
            if limit is not None:
                step = limit / self.config.fps
                out[:, 14 + i] = previous[:, i] + (command[:, 14 + i] - previous[:, i]).clamp(-step, step)
        return out

    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        """Next 16-D command; re-plans every ``n_action_steps`` steps (every step with temporal ensembling)."""
        self.eval()
        if self.config.temporal_ensemble_coeff is not None:
            self._action_queue.append(self._ensembler.update(self.predict_action_chunk(batch)))
        elif len(self._action_queue) == 0:
            chunk = self.predict_action_chunk(batch)[:, : self.config.n_action_steps]
            self._action_queue.extend(chunk.transpose(0, 1))
        self._last_command = self._limit_base_acceleration(self._action_queue.popleft())
        self._held.held += self._planned_holds
        self._held.steps += self._last_command.shape[0]
        return self._last_command


class EmmaSeparatePolicy(EmmaPolicy):
    """Separate navigation and manipulation models switched on the predicted phase (:class:`EmmaSeparateConfig`).

    ``model`` is the manipulation model (its joints head is used), ``navigation_model`` the navigation model (hands,
    navigation and phase heads); losses, decoding and phase modulation are EMMA's, so each model trains only on the
    heads it is used for and the switch happens in :func:`decode_commands`.
    """

    config_class = EmmaSeparateConfig
    name = "emma_separate"

    def __init__(self, config: EmmaSeparateConfig, dataset_stats=None, dataset_meta=None, **kwargs):  # noqa: ANN001
        super().__init__(config, dataset_stats, dataset_meta, **kwargs)
        self.navigation_model = EmmaModel(config)

    def head_outputs(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        navigation = self.navigation_model(batch)
        return {"joints": self.model(batch)["joints"], **{head: navigation[head] for head in ("ee", "nav", "phase")}}


def decode_commands(
    joints: np.ndarray,
    nav: np.ndarray,
    p_nav: np.ndarray,
    state: np.ndarray,
    fps: float,
    use_phase_modulation: bool = True,
    phase_switch: str = "ramp",
) -> np.ndarray:
    """(B, K, 16) commands from metric head outputs: joints (B, K, 14), base poses (B, K, 3), P(nav) (B, K).

    With modulation, the pose chunk goes through ``phase_control.modulate_navigation`` (with ``phase_switch``) and
    the arms hold their last pose (the previous step's target, ``state`` at the first step: the policy passes the
    last command's targets)
    wherever ``phase_control.arm_hold_mask`` is set. The base command of step k drives pose k-1 to pose k (pose -1
    is the current pose, the origin): v = forward displacement * fps, omega = wrapped heading change * fps.
    Limits are applied by the caller (:func:`processor_emma.clamp_robot_command`).
    """
    b, k = nav.shape[:2]
    out = np.zeros((b, k, len(schema.ROBOT_COMMAND_NAMES)))
    for i in range(b):
        poses, q = nav[i].copy(), joints[i].copy()
        if use_phase_modulation:
            poses = modulate_navigation(poses, p_nav[i], phase_switch)
            hold = arm_hold_mask(p_nav[i])
            for step in np.flatnonzero(hold):
                q[step] = q[step - 1] if step > 0 else state[i]
        prev = np.vstack([np.zeros((1, 3)), poses[:-1]])
        rel = se2_relative(prev, poses)
        out[i, :, :14] = q
        out[i, :, 14] = rel[:, 0] * fps
        out[i, :, 15] = rel[:, 2] * fps
    return out
