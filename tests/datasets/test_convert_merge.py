"""Co-training: human + robot datasets merge with lerobot-edit-dataset and load as one; atomic output."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_emma import schema, testing
from lerobot_emma.datasets.human import HumanConvertConfig
from lerobot_emma.datasets.robot import RobotConvertConfig
from lerobot_emma.scripts import convert_human, convert_robot
from lerobot_emma.scripts.convert_human import ConvertHumanConfig
from lerobot_emma.scripts.convert_robot import ConvertRobotConfig


@pytest.mark.slow
def test_human_and_robot_merge_with_lerobot_edit_dataset(
    tmp_path: Path,
    optional_mps_sample: Path | None,
    console_script: Callable[[str], str],
    run_command: Callable[..., subprocess.CompletedProcess[str]],
) -> None:
    """Both converters' outputs merge through LeRobot's CLI; the result feeds a DataLoader with both embodiments."""
    if optional_mps_sample is not None:  # the real MPS sample with a video synthesized at its timestamps
        recording = testing.sample_recording(
            tmp_path / "rec", optional_mps_sample, fps=30, size=(96, 96), duration_s=3.0
        )
    else:
        recording = testing.rotating_head_recording(tmp_path / "rec", duration_s=2.0, image_size=(48, 48))
    human, robot, merged = tmp_path / "human", tmp_path / "robot", tmp_path / "merged"
    small = {"image_height": 32, "image_width": 32}
    convert_human.main(ConvertHumanConfig(recordings=str(recording), output=human, repo_id="local/human",
                                          convert=HumanConvertConfig(**small), quiet=True))  # fmt: skip
    hdf5 = testing.write_aloha_hdf5(tmp_path / "aloha" / "episode_0.hdf5", n=40, compressed=True)
    convert_robot.main(ConvertRobotConfig(episodes=hdf5, output=robot, repo_id="local/robot",
                                          convert=RobotConvertConfig(**small, resample=True), quiet=True))  # fmt: skip
    cmd = [console_script("lerobot-edit-dataset"), "--new_repo_id", "local/merged", "--new_root", str(merged),
           "--operation.type", "merge", "--operation.repo_ids", "['local/human', 'local/robot']",
           "--operation.roots", f"['{human}', '{robot}']"]  # fmt: skip
    run_command(cmd, timeout=300)

    ds = LeRobotDataset("local/merged", root=merged, delta_timestamps={"action": [k / 30 for k in range(8)]})
    sources = [LeRobotDataset(r, root=p) for r, p in (("local/human", human), ("local/robot", robot))]
    assert ds.num_episodes == 2 and len(ds) == sum(len(s) for s in sources)
    assert ds.meta.fps == schema.FPS and ds.meta.robot_type == schema.ROBOT_TYPE
    assert {k: v["shape"] for k, v in ds.meta.features.items()} == {
        k: v["shape"] for k, v in sources[0].meta.features.items()
    }
    loader = torch.utils.data.DataLoader(ds, batch_size=len(ds), shuffle=False)
    batch = next(iter(loader))
    embodiment = batch[schema.OBS_EMBODIMENT].reshape(-1)
    assert set(embodiment.tolist()) == {float(schema.Embodiment.HUMAN), float(schema.Embodiment.ROBOT)}
    assert batch["action"].shape == (len(ds), 8, len(schema.ACTION_NAMES))
    assert batch[schema.OBS_IMAGE_EGO].shape == (len(ds), 3, 32, 32)
    human_rows, robot_rows = embodiment == 0, embodiment == 1
    valid = batch[schema.OBS_VALID]
    assert torch.all(batch[schema.OBS_STATE][human_rows] == 0) and torch.all(valid[human_rows, 0] == 0)
    assert torch.all(valid[robot_rows, 0] == 1)
    flags = batch["action"][:, 0, schema.ACTION_SLICES["valid"]]
    assert torch.all(flags[human_rows, 0] == 0) and torch.all(flags[robot_rows, 3] == 0)  # joints / static nav
    # Per-episode statistics survive the merge, one row per source episode, for the per-source z-score.
    episodes = pd.concat(pd.read_parquet(p) for p in sorted((merged / "meta" / "episodes").rglob("*.parquet")))
    means = np.stack(episodes[f"stats/{schema.OBS_STATE}/mean"].to_numpy())
    assert means.shape == (2, len(schema.JOINT_NAMES)) and np.all(means[0] == 0) and np.any(means[1] != 0)


@pytest.mark.slow
def test_kill_minus_9_leaves_the_previous_dataset(tmp_path: Path) -> None:
    """A conversion killed mid-run leaves the previous dataset intact; the next run cleans up and succeeds."""
    inputs = tmp_path / "aloha"
    testing.write_aloha_hdf5(inputs / "episode_0.hdf5", n=20, compressed=False)
    out = tmp_path / "robot"
    small = RobotConvertConfig(image_height=32, image_width=32, resample=True)
    first = ConvertRobotConfig(episodes=inputs / "episode_0.hdf5", output=out, repo_id="local/robot", convert=small,
                               quiet=True)  # fmt: skip
    convert_robot.main(first)
    before = len(LeRobotDataset("local/robot", root=out))
    for i in range(1, 4):
        testing.write_aloha_hdf5(inputs / f"episode_{i}.hdf5", n=400, compressed=False, seed=i)
    cmd = [sys.executable, "-m", "lerobot_emma.scripts.convert_robot", f"--episodes={inputs}", f"--output={out}",
           "--overwrite=true", "--repo_id=local/robot", "--convert.image_height=32", "--convert.image_width=32",
           "--convert.resample=true", "--quiet=true"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    staging = []
    while time.time() < deadline and proc.poll() is None:
        staging = [
            p for p in tmp_path.glob(".robot.partial-*") if (p / "parts").is_dir() and any((p / "parts").iterdir())
        ]
        if staging:
            break
        time.sleep(0.05)
    assert staging and proc.poll() is None, "the conversion finished before it could be interrupted"
    time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert len(LeRobotDataset("local/robot", root=out)) == before  # the previous dataset, untouched
    assert staging[0].exists()  # the killed run's staging folder is left beside it, not at the output path
    convert_robot.main(replace(first, overwrite=True))
    assert not staging[0].exists() and len(LeRobotDataset("local/robot", root=out)) == before


def test_lerobot_emma_merge_checks_first_then_merges_with_lerobot(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Datasets at two rates: one line naming the odd one, nothing written; at one rate: LeRobot's merge, loadable."""
    from lerobot_emma.scripts import merge

    hdf5 = testing.write_aloha_hdf5(tmp_path / "aloha" / "episode_0.hdf5", n=20, compressed=False)
    small = RobotConvertConfig(image_height=32, image_width=32, resample=True)
    for name, config in (("a", small), ("b", small), ("at_50", replace(small, fps=50))):
        convert_robot.main(ConvertRobotConfig(episodes=hdf5, output=tmp_path / name, convert=config, quiet=True))

    def run(*roots: str) -> None:
        argv = [f"--roots=[{','.join(str(tmp_path / r) for r in roots)}]", f"--output={tmp_path / 'merged'}"]
        monkeypatch.setattr(sys, "argv", ["lerobot-emma-merge", *argv])
        merge.cli()

    with pytest.raises(SystemExit, match=rf"error: {tmp_path / 'at_50'}: fps 50, but {tmp_path / 'a'} has 30"):
        run("a", "at_50")
    assert not (tmp_path / "merged").exists()
    run("a", "b")
    merged = LeRobotDataset("local/merged", root=tmp_path / "merged")
    single = LeRobotDataset("local/a", root=tmp_path / "a")
    assert merged.num_episodes == 2 and len(merged) == 2 * len(single)
    np.testing.assert_array_equal(
        np.asarray(merged.hf_dataset[schema.ACTION][len(single) :]), np.asarray(single.hf_dataset[schema.ACTION])
    )
