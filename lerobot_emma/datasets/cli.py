"""What ``lerobot-emma-convert-human`` and ``lerobot-emma-convert-robot`` share: output options and the run."""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from lerobot_emma.datasets.writer import (
    Job,
    WriteOptions,
    convert_jobs,
    push_to_hub,
    quiet_lerobot_logs,
)


@dataclass(kw_only=True)
class ConvertOutputConfig:
    """Where and how a converter writes its LeRobotDataset."""

    # Dataset folder to create (it must not exist, unless --overwrite=true).
    output: Path
    # Dataset repo id; none: local/<output folder name>.
    repo_id: str | None = None
    # Episodes converted in parallel processes.
    num_workers: int = 1
    # Replace an existing output dataset (atomically: an interrupted run keeps the previous one).
    overwrite: bool = False
    # Video codec, any of LeRobot's: h264, libsvtav1 (lerobot-record's default), hevc, ...
    vcodec: str = "h264"
    # Lossless video (H.264 4:4:4, crf 0, whatever --vcodec says): the frames decode as they were, e.g. for training
    # at a low resolution, where lossy chroma subsampling visibly changes the image.
    lossless: bool = False
    # false: LeRobot's default path (a PNG per frame, encoded at episode end) instead of streaming encoding.
    streaming: bool = True
    # Write a frame grid PNG of episode 0 here (a bare file name, e.g. preview.png, goes inside the output).
    preview: Path | None = None
    # Upload the dataset with LeRobotDataset.push_to_hub.
    push_to_hub: bool = False
    # Create the hub repository as private.
    private: bool = False
    # No progress bars.
    quiet: bool = False

    def __post_init__(self) -> None:
        self.output = Path(self.output)
        if self.num_workers < 1:
            raise ValueError(f"--num_workers must be >= 1, got {self.num_workers}")
        if self.private and not self.push_to_hub:
            raise ValueError("--private=true only applies with --push_to_hub=true")
        if self.repo_id is None:
            self.repo_id = f"local/{self.output.name}"

    def preview_path(self) -> Path | None:
        """Where the preview PNG goes: ``preview`` itself, or inside the output for a bare file name."""
        if self.preview is None:
            return None
        png = Path(self.preview)
        return png if png.is_absolute() or png.parent != Path(".") else self.output / png


def run_conversion(
    cfg: ConvertOutputConfig, jobs: Sequence[Job], fps: int, image_shape: tuple[int, int, int], fovy_deg: float = 90.0
) -> dict:
    """Convert, optionally preview and push, print the summary (bad input: ``ConversionError`` or ``ValueError``)."""
    options = WriteOptions(
        fps=fps, image_shape=image_shape, vcodec=cfg.vcodec, streaming=cfg.streaming, lossless=cfg.lossless
    )
    with quiet_lerobot_logs():
        summary = convert_jobs(jobs, cfg.output, cfg.repo_id, options, cfg.num_workers, cfg.overwrite, not cfg.quiet)
    png = cfg.preview_path()
    if png is not None:
        from lerobot_emma.datasets.preview import save_preview

        summary["preview"] = str(save_preview(cfg.output, png, cfg.repo_id, fovy_deg=fovy_deg))
    if cfg.push_to_hub:
        push_to_hub(cfg.output, cfg.repo_id, private=cfg.private)
        summary["pushed"] = cfg.repo_id
    if len(jobs) > 20:
        summary.pop("episode_info", None)
    print(json.dumps(summary, indent=1, default=str))
    return summary


def setup_logging() -> None:
    """Warnings and errors only: the progress bars show the rest."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
