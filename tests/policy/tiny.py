"""Test-sized EMMA: a tiny human + robot LeRobot dataset and the policy sizes that fit it.

The policy tests build the dataset once (the ``tiny_dataset`` fixture); ``lerobot-train`` gets the same sizes as
``--policy.*`` flags (:func:`train_flags`) that :func:`tiny_config` gives in process.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from lerobot.datasets import LeRobotDataset

from lerobot_emma import robot_observation, schema
from lerobot_emma.embodiment import rig
from lerobot_emma.geometry import ground_project, pose_to_position_quat
from lerobot_emma.policies.emma.configuration_emma import EmmaConfig
from lerobot_emma.waypoints import waypoint_history

REPO_ID = "test/emma_tiny"
N_FRAMES = 40  # per episode: the human episode is frames [0, N_FRAMES), the robot's [N_FRAMES, 2 N_FRAMES)
IMAGE_SHAPE = (64, 64, 3)
S = schema.ACTION_SLICES
# Small sizes (the default config is the paper-scale one), shared by in-process configs and lerobot-train.
POLICY_SIZES: dict[str, Any] = {
    "chunk_size": 8,
    "n_action_steps": 4,
    "dim_model": 64,
    "n_heads": 4,
    "dim_feedforward": 128,
    "n_layers": 2,
    "head_hidden_dim": 64,
    "image_size": 32,
    "backbone_stages": 2,
    "n_image_tokens": 4,
    "n_proprio_tokens": 4,
    "n_waypoint_tokens": 2,
}


def tiny_config(**overrides: Any) -> EmmaConfig:
    """A test-sized EMMA on CPU without dropout; ``overrides`` change any field."""
    return EmmaConfig(**{"device": "cpu", "dropout": 0.0, **POLICY_SIZES, **overrides})


def train_flags() -> list[str]:
    """The test sizes as ``lerobot-train`` flags."""
    return [f"--policy.{name}={value}" for name, value in POLICY_SIZES.items()]


def human_arrays(n: int) -> dict[str, np.ndarray]:
    """A human walking an arc (retargeted base = ground-projected camera), right hand lost half-way."""
    t = np.arange(n) / schema.FPS
    base = np.stack([0.8 * t, 0.2 * np.sin(t), 0.3 * t], 1)
    rig_geom = rig.RigGeometry()
    T_wc = np.stack([rig.world_T_base(b) @ rig.base_T_camera(rig_geom) for b in base])
    pos, quat = pose_to_position_quat(T_wc)
    palms_cam = np.stack([[[-0.2, 0.3, 0.5 + 0.1 * np.sin(3 * ti)], [0.2, 0.3 + 0.05 * ti, 0.6]] for ti in t])
    palms_world = np.einsum("nij,nkj->nki", T_wc[:, :3, :3], palms_cam) + T_wc[:, None, :3, 3]
    tracked = np.ones((n, 2))
    tracked[n // 2 :, 1] = 0
    act = np.zeros((n, len(schema.ACTION_NAMES)))
    act[:, S["ee_world"]] = (palms_world * tracked[:, :, None]).reshape(n, 6)
    act[:, S["base_pose"]] = base
    act[:, S["base_command"]] = [0.8, 0.3]
    act[:, S["phase"]] = (np.arange(n) >= n // 3)[:, None]
    act[:, S["valid"]] = np.stack([np.zeros(n), tracked[:, 0], tracked[:, 1], np.ones(n), np.ones(n)], 1)
    return {
        schema.OBS_STATE: np.zeros((n, 14)),
        schema.OBS_EE_POS: (palms_cam * tracked[:, :, None]).reshape(n, 6),
        schema.OBS_WAYPOINTS: waypoint_history(ground_project(T_wc)).reshape(n, -1),
        schema.OBS_CAMERA_POSE: np.concatenate([pos, quat], 1),
        schema.OBS_BASE_POSE: base,
        schema.OBS_EMBODIMENT: np.zeros((n, 1)),
        schema.OBS_VALID: np.stack([np.zeros(n), np.zeros(n), tracked[:, 0], tracked[:, 1], np.ones(n)], 1),
        schema.ACTION: act,
    }


def robot_arrays(n: int) -> dict[str, np.ndarray]:
    """A static robot moving its arms (rig observations), navigation and phase invalid."""
    builder = robot_observation.RobotObservationBuilder()
    t = np.arange(n + 1) / schema.FPS
    joints = np.zeros((n + 1, 14))
    joints[:, 1], joints[:, 8] = 0.3 * np.sin(2 * t), -0.2 * np.sin(2 * t)
    joints[:, 6] = joints[:, 13] = 0.5 + 0.4 * np.sin(t)
    base = np.array([1.0, -0.5, 0.4])
    obs = [builder(joints[i], base) for i in range(n)]
    arrays = {k: np.stack([o[k] for o in obs]).astype(np.float64) for k in obs[0]}
    act = np.zeros((n, len(schema.ACTION_NAMES)))
    act[:, S["joints"]] = joints[1:]
    w = rig.world_T_base(base)
    grippers = np.einsum("ij,nkj->nki", w[:3, :3], rig.grippers_in_base(joints[1:], rig.RigGeometry())) + w[:3, 3]
    act[:, S["ee_world"]] = grippers.reshape(n, 6)
    act[:, S["valid"]] = [1, 1, 1, 0, 0]
    arrays[schema.ACTION] = act
    return arrays


def image(i: int, emb: int) -> np.ndarray:
    """A textured frame, different for every frame index and embodiment."""
    yy, xx = np.mgrid[: IMAGE_SHAPE[0], : IMAGE_SHAPE[1]]
    return np.stack([(xx * (1 + c) + yy * (2 + emb) + 6 * i + 60 * c) % 256 for c in range(3)], -1).astype(np.uint8)


def build_tiny_dataset(
    root: Path, n: int = N_FRAMES, use_videos: bool = False
) -> tuple[Path, list[dict[str, np.ndarray]]]:
    """One human and one robot episode written with LeRobot (PNG images in parquet, or videos)."""
    features = schema.emma_features(IMAGE_SHAPE, use_videos=use_videos)
    ds = LeRobotDataset.create(
        REPO_ID, fps=schema.FPS, features=features, root=root, robot_type=schema.ROBOT_TYPE, use_videos=use_videos
    )
    episodes = [human_arrays(n), robot_arrays(n)]
    for emb, arrays in enumerate(episodes):
        for i in range(n):
            frame = {k: v[i].astype(np.float32) for k, v in arrays.items()}
            frame[schema.OBS_IMAGE_EGO] = image(i, emb)
            wrist = image(i + 7, emb) if emb else np.zeros(IMAGE_SHAPE, np.uint8)
            frame[schema.OBS_IMAGE_WRIST_LEFT] = frame[schema.OBS_IMAGE_WRIST_RIGHT] = wrist
            frame["task"] = "handover wine"
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()
    return root, episodes
