"""Setup every test shares: headless MuJoCo, no Hugging Face Hub, the real Aria MPS sample, console scripts.

The environment is set here, before any test module imports MuJoCo or ``huggingface_hub`` (both read it once,
at import), and subprocesses inherit it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (osmesa also works where EGL is missing)
os.environ["HF_HUB_OFFLINE"] = "1"  # no test downloads or uploads anything

# The public Aria MPS sample, read-only, beside the repository (../shared/data); tests that need it skip without it.
MPS_SAMPLE = Path(__file__).resolve().parents[2] / "shared" / "data" / "aria_mps_sample"
# Console scripts (lerobot-train, lerobot-emma-*) are installed beside the interpreter running the tests.
SCRIPTS_DIR = Path(sys.executable).parent
# One OpenMP thread per subprocess: on a shared CI machine spinning OpenMP threads slow every job down.
SUBPROCESS_ENV = {"OMP_NUM_THREADS": "1", "TOKENIZERS_PARALLELISM": "false"}


@pytest.fixture(scope="session")
def optional_mps_sample() -> Path | None:
    """The real Aria MPS sample folder, or None where it is absent (for a test with a synthetic fallback)."""
    return MPS_SAMPLE if MPS_SAMPLE.is_dir() else None


@pytest.fixture(scope="session")
def mps_sample(optional_mps_sample: Path | None) -> Path:
    """The real Aria MPS sample folder; the test is skipped (saying where it looked) when it is not there."""
    if optional_mps_sample is None:
        pytest.skip(f"real Aria MPS sample not found at {MPS_SAMPLE} (expected beside the repo at ../shared/data)")
    return optional_mps_sample


@pytest.fixture(scope="session")
def console_script() -> Callable[[str], str]:
    """Path of an installed console script by name; the test fails naming the folder when it is missing."""

    def find(name: str) -> str:
        path = shutil.which(name, path=str(SCRIPTS_DIR))
        if path is None:
            pytest.fail(f"console script {name!r} not installed in {SCRIPTS_DIR} (pip install -e '.[test]')")
        return path

    return find


@pytest.fixture(scope="session")
def run_command(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., subprocess.CompletedProcess[str]]:
    """Run a command to completion offline and headless; the test fails with the tail of its output otherwise.

    Its LeRobot home (``HF_LEROBOT_HOME``: calibration files, default dataset roots) is a temporary folder, so
    no test writes into the user's cache; ``env`` adds or overrides variables.
    """
    home = tmp_path_factory.mktemp("lerobot_home")

    def run(
        cmd: Sequence[str], timeout: float, env: Mapping[str, str] | None = None
    ) -> subprocess.CompletedProcess[str]:
        full_env = {**os.environ, "HF_LEROBOT_HOME": str(home), **SUBPROCESS_ENV, **(env or {})}
        proc = subprocess.run(list(cmd), capture_output=True, text=True, timeout=timeout, env=full_env)
        assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
        return proc

    return run
