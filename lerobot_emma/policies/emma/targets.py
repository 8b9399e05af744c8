"""EMMA's training targets and masks: world-frame action chunks expressed in the frames at t, and validity.

Shared by the processor (which builds targets per batch) and the per-source statistics (which build them
over a whole dataset), so both see exactly the same numbers. Every index is looked up by its schema name.

Model chunk (shape (B, K, len(ACTION_NAMES)), the schema's layout): step k is executed at t+k. It holds the
joint target, base command and phase of frame t+k, and the state reached by it -- hand/gripper xyz in the
camera frame at t and the base pose (x, y, heading) in the base frame at t of frame t+k+1 (so navigation
step k is the pose at t+k+1, the convention of ``phase_control.modulate_navigation``). Its flags are the
dataset's validity flags times "not padded" (LeRobot's ``action_is_pad``).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from lerobot_emma import schema

SOURCES: tuple[str, ...] = tuple(e.name.lower() for e in schema.Embodiment)  # index = Embodiment value
NORMALIZED_OBS_KEYS: tuple[str, ...] = (schema.OBS_STATE, schema.OBS_EE_POS, schema.OBS_WAYPOINTS)
STATS_KEYS: tuple[str, ...] = (*NORMALIZED_OBS_KEYS, schema.ACTION)
ACTION_IS_PAD = "action_is_pad"

_S = schema.ACTION_SLICES
FLAG_JOINTS, FLAG_EE_LEFT, FLAG_EE_RIGHT, FLAG_BASE, FLAG_PHASE = (
    schema.ACTION_NAMES.index(name)
    for name in ("valid.joints", "valid.ee_left", "valid.ee_right", "valid.base", "valid.phase")
)
N_QUANTITIES = _S["phase"].start  # dims before the phase and the flags: the normalized quantities


def _quantity_flags() -> tuple[int, ...]:
    """For each normalized quantity dim of the action layout, the index of the flag that validates it."""
    flag_of = {"joint": FLAG_JOINTS, "base": FLAG_BASE}
    flags = []
    for name in schema.ACTION_NAMES[:N_QUANTITIES]:
        if name.startswith("ee_world."):
            side = name.removeprefix("ee_world.").split("_")[0]
            flags.append(schema.ACTION_NAMES.index(f"valid.ee_{side}"))
        else:
            flags.append(flag_of[name.split(".")[0]])
    return tuple(flags)


QUANTITY_FLAGS = _quantity_flags()
_V = {name: schema.OBS_VALID_NAMES.index(name) for name in schema.OBS_VALID_NAMES}


# ------------------------------------------------------------------------------------------ geometry
def wrap_angle_torch(angle: Tensor) -> Tensor:
    """Torch twin of ``geometry.wrap_angle``: wrap to [-pi, pi)."""
    wrapped = torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi
    return torch.where(wrapped >= math.pi, wrapped - 2.0 * math.pi, wrapped)


def quat_xyzw_to_matrix(quat: Tensor) -> Tensor:
    """(..., 4) scalar-last quaternions (normalized here, as scipy does) to (..., 3, 3) rotations."""
    q = quat / quat.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    x, y, z, w = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)  # fmt: skip


def express_action_chunk_torch(action: Tensor, camera_pose: Tensor, base_pose: Tensor) -> Tensor:
    """Batched torch twin of ``schema.express_action_chunk``, keeping the schema's action layout.

    ``action`` (..., K, len(ACTION_NAMES)) world-frame rows, ``camera_pose`` (..., 7), ``base_pose`` (..., 3)
    at t. Returns the same layout with ``ee_world`` in the camera frame at t and ``base_pose`` in the base
    frame at t (heading wrapped); every other dim is copied. Computed in float64, returned in input dtype.
    """
    if action.shape[-1] != len(schema.ACTION_NAMES) or action.ndim < 2:
        raise ValueError(
            f"action chunk must have shape (..., K, {len(schema.ACTION_NAMES)}), got {tuple(action.shape)}"
        )
    dtype = action.dtype
    a, cam, base = action.double(), camera_pose.double(), base_pose.double()
    out = a.clone()
    rot = quat_xyzw_to_matrix(cam[..., 3:7])  # R_world_camera (..., 3, 3)
    ee = a[..., _S["ee_world"]].reshape(*a.shape[:-1], 2, 3) - cam[..., None, None, :3]
    # p_camera = R^T (p_world - t): einsum over the rotation's rows.
    ee_cam = torch.einsum("...ji,...khj->...khi", rot, ee)
    out[..., _S["ee_world"]] = ee_cam.reshape(*a.shape[:-1], 6)
    poses = a[..., _S["base_pose"]]
    dx = poses[..., 0] - base[..., None, 0]
    dy = poses[..., 1] - base[..., None, 1]
    c, s = torch.cos(base[..., None, 2]), torch.sin(base[..., None, 2])
    out[..., _S["base_pose"]] = torch.stack(
        [c * dx + s * dy, -s * dx + c * dy, wrap_angle_torch(poses[..., 2] - base[..., None, 2])], dim=-1
    )
    return out.to(dtype)


# ------------------------------------------------------------------------------------------ targets
def build_targets(action: Tensor, camera_pose: Tensor, base_pose: Tensor, is_pad: Tensor | None = None) -> Tensor:
    """Model chunk (B, K, D) from K + 1 world-frame action frames (B, K + 1, D) at t (see module docstring).

    Step k takes joints, base command and phase from frame t+k and hands and base pose from frame t+k+1;
    each flag becomes "valid and not padded" for the frame its group comes from (navigation also needs the
    base pose at t to be valid).
    """
    if action.ndim != 3 or action.shape[-1] != len(schema.ACTION_NAMES) or action.shape[1] < 2:
        raise ValueError(
            f"action must be a (B, K + 1, {len(schema.ACTION_NAMES)}) chunk of world-frame rows, "
            f"got {tuple(action.shape)}"
        )
    expressed = express_action_chunk_torch(action, camera_pose, base_pose)
    keep = torch.ones(action.shape[:2], dtype=action.dtype, device=action.device)
    if is_pad is not None:
        if tuple(is_pad.shape) != tuple(action.shape[:2]):
            raise ValueError(f"{ACTION_IS_PAD} has shape {tuple(is_pad.shape)}, expected {tuple(action.shape[:2])}")
        keep = (~is_pad.bool()).to(action.dtype)
    now, nxt = expressed[:, :-1], expressed[:, 1:]
    keep_now, keep_next = keep[:, :-1], keep[:, 1:]
    out = now.clone()
    out[..., _S["ee_world"]] = nxt[..., _S["ee_world"]]
    out[..., _S["base_pose"]] = nxt[..., _S["base_pose"]]
    out[..., FLAG_JOINTS] = now[..., FLAG_JOINTS] * keep_now
    out[..., FLAG_EE_LEFT] = nxt[..., FLAG_EE_LEFT] * keep_next
    out[..., FLAG_EE_RIGHT] = nxt[..., FLAG_EE_RIGHT] * keep_next
    out[..., FLAG_BASE] = nxt[..., FLAG_BASE] * expressed[:, :1, FLAG_BASE] * keep_next
    out[..., FLAG_PHASE] = now[..., FLAG_PHASE] * keep_now
    return out


def action_dim_mask(targets: Tensor) -> Tensor:
    """(..., N_QUANTITIES) validity of each normalized quantity of a model chunk, from its flags."""
    return targets[..., list(QUANTITY_FLAGS)]


#: What the navigation head regresses (``EmmaConfig.navigation_target``): the chunk's future base poses in the base
#: frame at t (EMMA), or the base velocities (v, omega) applied at each step (the Mobile ALOHA baseline's action).
NAV_TARGET_SLICES: dict[str, slice] = {"poses": _S["base_pose"], "velocity": _S["base_command"]}


def head_slices(navigation_target: str = "poses") -> dict[str, slice]:
    """Each prediction head's dims of the model chunk."""
    if navigation_target not in NAV_TARGET_SLICES:
        raise ValueError(f"navigation_target must be one of {tuple(NAV_TARGET_SLICES)}, got {navigation_target!r}")
    return {
        "joints": _S["joints"],
        "ee": _S["ee_world"],
        "nav": NAV_TARGET_SLICES[navigation_target],
        "phase": _S["phase"],
    }


#: Heads supervised by one embodiment only (joint targets are the robot's, hand targets the human's); the other
#: heads by every sample with a valid target.
HEAD_EMBODIMENT: dict[str, int] = {"joints": int(schema.Embodiment.ROBOT), "ee": int(schema.Embodiment.HUMAN)}


def head_masks(targets: Tensor, embodiment: Tensor, navigation_target: str = "poses") -> dict[str, Tensor]:
    """(B, K, head dims) 1 where a head is supervised: its target is valid and the sample's embodiment trains it.

    ``embodiment`` is :func:`embodiment_index` (B,). The loss and the open-loop errors use these same masks.
    """
    dims = action_dim_mask(targets)
    masks = {head: dims[..., s] for head, s in head_slices(navigation_target).items() if head != "phase"}
    masks["phase"] = targets[..., FLAG_PHASE : FLAG_PHASE + 1]
    for head, source in HEAD_EMBODIMENT.items():
        masks[head] = masks[head] * (embodiment == source).to(targets.dtype)[:, None, None]
    return masks


def observation_dim_masks(valid: Tensor, n_waypoint_values: int) -> dict[str, Tensor]:
    """Per-dim validity (..., D) of the normalized observation keys from ``observation.valid`` (..., 5)."""
    lead = valid.shape[:-1]

    def flag(name: str, width: int) -> Tensor:
        return valid[..., _V[name] : _V[name] + 1].expand(*lead, width)

    return {
        schema.OBS_STATE: flag("state", len(schema.JOINT_NAMES)),
        schema.OBS_EE_POS: torch.cat([flag("ee_left", 3), flag("ee_right", 3)], -1),
        schema.OBS_WAYPOINTS: flag("waypoints", n_waypoint_values),
    }


def embodiment_index(embodiment: Tensor) -> Tensor:
    """``observation.embodiment`` as (B,) long, whether LeRobot delivered it as (B,) or (B, 1)."""
    if embodiment.ndim == 0:
        embodiment = embodiment.reshape(1)
    emb = embodiment.reshape(embodiment.shape[0], -1)[:, 0]
    idx = torch.round(emb).long()
    if not bool(((idx >= 0) & (idx < len(SOURCES))).all()) or not bool(torch.isfinite(emb).all()):
        raise ValueError(
            f"{schema.OBS_EMBODIMENT} must hold Embodiment values {[int(e) for e in schema.Embodiment]}, "
            f"got {emb.tolist()}"
        )
    return idx
