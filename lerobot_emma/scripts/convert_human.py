"""``lerobot-emma-convert-human``: Aria recordings -> one LeRobotDataset v3 in the EMMA schema.

Each recording folder becomes one episode (layout: :mod:`lerobot_emma.aria.layout`; RGB from a VRS file through
projectaria-tools or from an exported ``rgb.mp4`` + ``rgb_timestamps.csv``). ``--recordings`` takes a folder, a
glob pattern (quoted, so that the converter expands it) or a list of them. Example::

    lerobot-emma-convert-human --recordings='recordings/rec_*' --output=data/human --convert.fps=30 \\
        --num_workers=2 --preview=preview.png
"""

import glob
from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs import parser

from lerobot_emma.datasets.cli import ConvertOutputConfig, run_conversion, setup_logging
from lerobot_emma.datasets.human import HumanConvertConfig, build_human_episode
from lerobot_emma.datasets.writer import Job
from lerobot_emma.scripts import console_entry


@dataclass(kw_only=True)
class ConvertHumanConfig(ConvertOutputConfig):
    """Aria recordings -> one LeRobotDataset in the EMMA schema."""

    # Aria recording folders, one episode each: a folder, a glob pattern ('data/human_raw/episode_*') or a list
    # of them ('[rec_a,rec_b]').
    recordings: list[str] | str
    # How each recording becomes an episode: --convert.fps (default 30, the robot converter's), --convert.resample
    # (an RGB stream at another rate), --convert.task,
    # --convert.image_height / image_width, --convert.retarget=false (the w/o retargeting ablation), ...
    convert: HumanConvertConfig = field(default_factory=HumanConvertConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.recordings = [self.recordings] if isinstance(self.recordings, str) else list(self.recordings)
        if not self.recordings:
            raise ValueError("--recordings: give at least one recording folder or glob pattern")


def recording_folders(entries: list[str]) -> list[Path]:
    """The recording folders named by ``entries`` (folders and glob patterns), sorted."""
    folders: list[Path] = []
    for entry in entries:
        if glob.has_magic(entry):
            matches = [Path(p) for p in glob.glob(entry) if Path(p).is_dir()]
            if not matches:
                raise FileNotFoundError(f"--recordings: no folder matches {entry!r}")
            folders += matches
        else:
            folders.append(Path(entry))
    return sorted(folders)


@parser.wrap()
def main(cfg: ConvertHumanConfig) -> dict:
    """Convert ``cfg.recordings`` into ``cfg.output``; returns the summary it prints."""
    setup_logging()
    convert = cfg.convert
    jobs = [Job(build_human_episode, (f, convert), str(f)) for f in recording_folders(cfg.recordings)]
    return run_conversion(cfg, jobs, convert.fps, convert.image_shape, fovy_deg=convert.fovy_deg)


cli = console_entry(main)

if __name__ == "__main__":
    cli()
