"""``lerobot-emma-merge``: LeRobot's dataset merge after a pre-check that names what differs. Example::

lerobot-emma-merge --roots='[data/human,data/robot]' --output=data/cotrain --repo_id=local/cotrain
"""

import json
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser

from lerobot_emma.datasets.merge import merge_datasets
from lerobot_emma.datasets.writer import quiet_lerobot_logs
from lerobot_emma.scripts import console_entry


@dataclass
class MergeConfig:
    """Datasets to merge (one fps, robot type and feature set) and where the merged one goes."""

    # Dataset folders, in episode order: '[data/human,data/robot]'.
    roots: list[Path]
    # Folder of the merged dataset (it must not exist, unless --overwrite=true).
    output: Path
    # Repo ids of --roots; none: local/<folder name> each.
    repo_ids: list[str] | None = None
    # Repo id of the merged dataset; none: local/<output folder name>.
    repo_id: str | None = None
    # Replace an existing merged dataset (only a LeRobot dataset).
    overwrite: bool = False

    def __post_init__(self) -> None:
        self.roots, self.output = [Path(r) for r in self.roots], Path(self.output)
        if self.repo_ids is None:
            self.repo_ids = [f"local/{root.name}" for root in self.roots]
        if len(self.repo_ids) != len(self.roots):
            raise ValueError(f"--repo_ids has {len(self.repo_ids)} entries for {len(self.roots)} --roots")
        self.repo_id = self.repo_id or f"local/{self.output.name}"


@parser.wrap()
def main(cfg: MergeConfig) -> dict:
    """Merge the datasets; returns the summary it prints."""
    with quiet_lerobot_logs():
        summary = merge_datasets(cfg.roots, cfg.repo_ids, cfg.output, cfg.repo_id, cfg.overwrite)
    print(json.dumps(summary, indent=1))
    return summary


cli = console_entry(main)

if __name__ == "__main__":
    cli()
