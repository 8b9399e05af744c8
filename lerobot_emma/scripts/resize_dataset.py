"""``lerobot-emma-resize-dataset``: a copy of an EMMA dataset with its cameras at the training resolution.

The policy resizes every camera to ``--policy.image_size`` rows before its backbone; a dataset already at that
size, stored as images, spares ``lerobot-train`` the per-sample decoding of three videos
(:mod:`lerobot_emma.datasets.resize`). Example (the CPU preset's 64 px)::

    lerobot-emma-resize-dataset --root=data/cotrain --repo_id=local/cotrain --output=data/cotrain_64 --height=64
    lerobot-train --policy.type=emma --policy.preset=cpu --dataset.root=data/cotrain_64 ...
"""

import json
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser

from lerobot_emma.datasets.resize import resize_dataset
from lerobot_emma.datasets.writer import quiet_lerobot_logs
from lerobot_emma.scripts import console_entry


@dataclass
class ResizeDatasetConfig:
    """An EMMA LeRobotDataset -> the same dataset with every camera resized to ``height`` rows."""

    # Folder of the dataset to resize.
    root: Path | None = None
    # Repo id of --root (default: local/<folder name>).
    repo_id: str | None = None
    # Dataset folder to create (it must not exist, unless --overwrite=true).
    output: Path | None = None
    # Repo id of the output (default: local/<output folder name>).
    output_repo_id: str | None = None
    # Image height in pixels (the policy's --policy.image_size); the width keeps the aspect ratio.
    height: int = 64
    # Store cameras as videos (true) or as PNG frames inside the parquet files (false: fastest to train on).
    use_videos: bool = False
    # Episodes resized in parallel processes.
    num_workers: int = 1
    # Replace an existing output dataset (atomically).
    overwrite: bool = False

    def __post_init__(self) -> None:
        if self.root is None or self.output is None:
            raise ValueError("give the dataset to resize (--root) and the folder to write (--output)")
        if self.height < 16:
            raise ValueError(f"--height must be >= 16 pixels, got {self.height}")
        if self.num_workers < 1:
            raise ValueError(f"--num_workers must be >= 1, got {self.num_workers}")
        self.repo_id = self.repo_id or f"local/{Path(self.root).name}"
        self.output_repo_id = self.output_repo_id or f"local/{Path(self.output).name}"


@parser.wrap()
def main(cfg: ResizeDatasetConfig) -> dict:
    """Resize the dataset; returns the summary it prints."""
    with quiet_lerobot_logs():
        summary = resize_dataset(
            cfg.root,
            cfg.repo_id,
            cfg.output,
            cfg.output_repo_id,
            cfg.height,
            use_videos=cfg.use_videos,
            num_workers=cfg.num_workers,
            overwrite=cfg.overwrite,
        )
    summary.pop("episode_info", None)
    print(json.dumps(summary, indent=2))
    return summary


cli = console_entry(main)

if __name__ == "__main__":
    cli()
