"""A frame-grid PNG of one converted episode, read back through LeRobot's own loader.

Each tile is the decoded ego image of an evenly spaced frame with the hand / gripper positions of
``observation.ee_pos`` (camera frame at t) projected by the rectified pinhole model (left: green, right:
red), plus the frame index, phase label and embodiment: a converted episode whose dots sit on the hands
has its frames, rectification and time alignment right.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from lerobot_emma import schema
from lerobot_emma.aria.camera_models import PinholeCamera


def save_preview(
    root: str | Path,
    out: str | Path,
    repo_id: str = "local/emma",
    episode: int = 0,
    tiles: int = 8,
    fovy_deg: float = 90.0,
    columns: int = 4,
) -> Path:
    """Write a grid of ``tiles`` frames of ``episode`` to ``out`` (PNG); returns the path."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(repo_id, root=root, episodes=[episode])
    n = len(dataset)
    if n == 0:
        raise ValueError(f"{root}: episode {episode} has no frames")
    picks = np.unique(np.linspace(0, n - 1, min(tiles, n)).round().astype(int))
    images = []
    for i in picks:
        item = dataset[int(i)]
        image = (item[schema.OBS_IMAGE_EGO].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8).copy()
        h, w = image.shape[:2]
        camera = PinholeCamera.from_fov(w, h, fovy_deg)
        ee = item[schema.OBS_EE_POS].numpy().reshape(2, 3)
        valid = item[schema.OBS_VALID].numpy()[2:4] > 0.5
        for side, color in ((0, (0, 255, 0)), (1, (255, 0, 0))):
            if valid[side]:
                u, v = camera.project(ee[side])
                if np.isfinite(u) and np.isfinite(v) and -w < u < 2 * w and -h < v < 2 * h:
                    cv2.circle(image, (int(round(u)), int(round(v))), max(3, w // 40), color, 2)
        action = item[schema.ACTION].numpy()
        phase = int(action[schema.ACTION_SLICES["phase"]][0]) if action[schema.ACTION_SLICES["valid"]][4] else -1
        who = schema.Embodiment(int(item[schema.OBS_EMBODIMENT].item())).name.lower()
        label = f"{int(item['frame_index'])} {who} {['manip', 'nav'][phase] if phase >= 0 else '-'}"
        scale = max(0.3, w / 500)
        cv2.putText(image, label, (3, int(14 * scale / 0.45)), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 0), 1)
        images.append(image)
    columns = min(columns, len(images))
    rows = -(-len(images) // columns)
    h, w = images[0].shape[:2]
    grid = np.zeros((rows * h, columns * w, 3), dtype=np.uint8)
    for k, image in enumerate(images):
        r, c = divmod(k, columns)
        grid[r * h : (r + 1) * h, c * w : (c + 1) * w] = image
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR)):
        raise OSError(f"{out}: could not write the preview PNG")
    return out
