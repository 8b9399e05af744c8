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
# pytest-xdist runs one worker per core: one OpenMP thread each, for its own torch and the processes it starts
# (a thread per core in every worker oversubscribes the cores; CI took longer with two workers than with one).
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ["OMP_NUM_THREADS"] = os.environ["MKL_NUM_THREADS"] = "1"

# The public Aria MPS sample, read-only, beside the repository (../shared/data); tests that need it skip without it.
MPS_SAMPLE = Path(__file__).resolve().parents[2] / "shared" / "data" / "aria_mps_sample"
# Console scripts (lerobot-train, lerobot-emma-*) are installed beside the interpreter running the tests.
SCRIPTS_DIR = Path(sys.executable).parent
# A slow test's weight in pytest-xdist's start (``pytest.mark.slow(seconds=...)`` gives its measured duration).
DEFAULT_SLOW_SECONDS = 30.0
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
        try:
            proc = subprocess.run(list(cmd), capture_output=True, text=True, timeout=timeout, env=full_env)
        except subprocess.TimeoutExpired as err:  # the tail says where it stood, not only that it ran out of time
            out, errs = (_text(stream) for stream in (err.stdout, err.stderr))
            pytest.fail(f"{' '.join(cmd)} ran past {timeout} s:\n{out[-3000:]}\n{errs[-5000:]}")
        assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
        return proc

    return run


def _text(stream: bytes | str | None) -> str:
    """A timed-out subprocess's captured output as text (``TimeoutExpired`` keeps it as bytes)."""
    if stream is None:
        return ""
    return stream.decode(errors="replace") if isinstance(stream, bytes) else stream


def _slow_seconds(item: pytest.Item) -> float:
    marker = item.get_closest_marker("slow")
    return 0.0 if marker is None else float(marker.kwargs.get("seconds", DEFAULT_SLOW_SECONDS))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Start every pytest-xdist worker with an equal share of the slow tests.

    ``--dist=worksteal`` first gives each worker an equal contiguous share of the collection, and an idle worker
    steals from the end of another's queue. In collection order the demo tests all fell into one share (that worker
    ran them one after another while the other idled), so the slow tests go to the heads of the shares, longest
    first onto the least loaded one; the other tests keep their order.
    """
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    if workers < 2:
        return
    slow = sorted((item for item in items if _slow_seconds(item) > 0), key=_slow_seconds, reverse=True)
    rest = iter([item for item in items if _slow_seconds(item) == 0])
    heads: list[list[pytest.Item]] = [[] for _ in range(workers)]
    load = [0.0] * workers
    for item in slow:
        share = load.index(min(load))
        heads[share].append(item)
        load[share] += _slow_seconds(item)
    ordered, left = [], len(items)
    for share, head in enumerate(heads):
        size = left // (workers - share)  # worksteal's cut: the pending tests split evenly over the idle workers
        ordered += head + [next(rest) for _ in range(max(0, size - len(head)))]
        left -= max(size, len(head))
    ordered += list(rest)
    items[:] = ordered
