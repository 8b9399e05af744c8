"""``lerobot-emma-convert-robot``: robot episodes -> one LeRobotDataset v3 in the EMMA schema.

Inputs: ALOHA / Mobile ALOHA act-plus-plus HDF5 episodes (``--episodes``: files, or folders of ``*.hdf5``), and/or
with ``--lerobot_root`` a dataset recorded by ``lerobot-record`` on the ``emma`` / ``emma_sim`` robot. Example::

    lerobot-emma-convert-robot --episodes=aloha_episodes --output=data/robot --convert.fps=30 --num_workers=2
"""

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs import parser

from lerobot_emma.datasets.cli import ConvertOutputConfig, run_conversion, setup_logging
from lerobot_emma.datasets.robot import (
    RobotConvertConfig,
    build_aloha_episode,
    build_lerobot_episode,
    lerobot_episode_count,
)
from lerobot_emma.datasets.writer import Job
from lerobot_emma.scripts import console_entry


@dataclass(kw_only=True)
class ConvertRobotConfig(ConvertOutputConfig):
    """Robot episodes (ALOHA HDF5, lerobot-record datasets of emma / emma_sim) -> one LeRobotDataset."""

    # HDF5 episode files or folders of *.hdf5: one path or a list ('[ep_0.hdf5,more_episodes]').
    episodes: list[Path] | Path = field(default_factory=list)
    # A dataset recorded by lerobot-record on emma / emma_sim.
    lerobot_root: Path | None = None
    # Repo id of --lerobot_root.
    lerobot_repo_id: str = "local/emma_record"
    # Episodes of --lerobot_root to convert (default: all), e.g. '[0,2,5]'.
    episode_indices: list[int] | None = None
    # How each episode is converted: --convert.fps, --convert.task, --convert.crop=none, --convert.joint_unit=deg,
    # --convert.gripper_unit, --convert.mobile=yes, --convert.source_fps (HDF5 rate, default ALOHA's 50),
    # --convert.resample=true (a source at another rate than --convert.fps, default 30), ...
    convert: RobotConvertConfig = field(default_factory=RobotConvertConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.episodes = [Path(self.episodes)] if isinstance(self.episodes, str | Path) else list(self.episodes)
        if not self.episodes and self.lerobot_root is None:
            raise ValueError("no input episodes: give --episodes (HDF5 files or folders) and/or --lerobot_root")
        if self.episode_indices is not None and self.lerobot_root is None:
            raise ValueError("--episode_indices selects episodes of --lerobot_root, which is not given")


def hdf5_files(paths: list[Path]) -> list[Path]:
    """Episode files from files and folders, sorted; a folder without episodes is an error."""
    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = sorted(path.glob("*.hdf5")) + sorted(path.glob("*.h5"))
            if not found:
                raise FileNotFoundError(f"{path}: no *.hdf5 episodes in this folder")
            files += found
        else:
            files.append(path)
    return files


@parser.wrap()
def main(cfg: ConvertRobotConfig) -> dict:
    """Convert the configured episodes into ``cfg.output``; returns the summary it prints."""
    setup_logging()
    convert = cfg.convert
    jobs = [Job(build_aloha_episode, (path, convert), str(path)) for path in hdf5_files(cfg.episodes)]
    if cfg.lerobot_root is not None:
        indices = cfg.episode_indices
        if indices is None:
            indices = range(lerobot_episode_count(cfg.lerobot_root))
        jobs += [
            Job(
                build_lerobot_episode,
                (cfg.lerobot_root, i, convert, cfg.lerobot_repo_id),
                f"{cfg.lerobot_root} episode {i}",
            )
            for i in indices
        ]
    if not jobs:
        raise ValueError(f"{cfg.lerobot_root}: the dataset has no episodes")
    return run_conversion(cfg, jobs, convert.fps, convert.image_shape)


cli = console_entry(main)

if __name__ == "__main__":
    cli()
