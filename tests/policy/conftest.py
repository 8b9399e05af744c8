"""Fixtures of the policy tests: one tiny human + robot dataset and one ``lerobot-train`` checkpoint of it."""

from __future__ import annotations

import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.policy.tiny import REPO_ID, build_tiny_dataset, train_flags


@pytest.fixture(autouse=True)
def one_torch_thread() -> Iterator[None]:
    """One intra-op thread: on a shared 2-core machine two OpenMP threads spin against other jobs (~20x slower)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict[str, np.ndarray]]]:
    """The tiny dataset's root and its episodes' arrays (human, robot), written once; tests only read it."""
    return build_tiny_dataset(tmp_path_factory.mktemp("emma_tiny") / "ds")


@pytest.fixture(scope="session")
def train_command(console_script: Callable[[str], str]) -> Callable[[Path, Path, int], list[str]]:
    """The stock ``lerobot-train --policy.type=emma`` command on a dataset root, test-sized, CPU, offline."""

    def command(root: Path, out: Path, steps: int) -> list[str]:
        return [
            console_script("lerobot-train"),
            "--policy.type=emma",
            f"--dataset.repo_id={REPO_ID}",
            f"--dataset.root={root}",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            f"--steps={steps}",
            "--batch_size=4",
            "--num_workers=0",
            "--log_freq=1",
            f"--save_freq={steps}",
            f"--output_dir={out}",
            *train_flags(),
        ]

    return command


@pytest.fixture(scope="session")
def trained_checkpoint(
    tiny_dataset: tuple[Path, list[dict[str, np.ndarray]]],
    train_command: Callable[[Path, Path, int], list[str]],
    run_command: Callable[..., subprocess.CompletedProcess[str]],
    tmp_path_factory: pytest.TempPathFactory,
) -> Path:
    """A checkpoint written by stock ``lerobot-train`` (3 steps) on the tiny human + robot dataset."""
    out = tmp_path_factory.mktemp("emma_run") / "run"
    proc = run_command(train_command(tiny_dataset[0], out, 3), timeout=300)
    log = proc.stdout + proc.stderr
    for term in ("joints_loss", "ee_loss", "nav_loss", "phase_loss"):  # per-head losses are logged
        assert f"{term}:" in log, term
    return out / "checkpoints" / "last" / "pretrained_model"
