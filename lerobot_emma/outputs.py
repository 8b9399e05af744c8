"""Output folders that are never lost: staging beside the output, a recoverable swap, ``--overwrite`` rules.

Every command that writes a folder (a dataset, a recording) builds it in a staging folder beside the output,
``.<name>.partial-<pid>-<id>``, and then swaps it into place (:func:`swap_into_place`):

1. the previous output, if any, is renamed to ``<staging>/previous``;
2. the new folder is renamed onto the output;
3. the staging folder is removed.

A process killed at any point leaves the output whole (old or new) or, between 1 and 2, the previous output in
``<staging>/previous``: the next command on the same output (:func:`new_staging_dir`) puts it back before it
removes the dead run's staging folder, so a kill never loses the previous output. ``--overwrite`` replaces only
what the command itself writes (:func:`check_replaceable`): a folder of notes is never deleted.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

STAGING_MARK = ".partial-"
PREVIOUS = "previous"

#: Marker file of each kind of output a command may replace with ``--overwrite``.
LEROBOT_DATASET = ("meta/info.json", "a LeRobot dataset")
ARIA_RECORDING = ("mps/slam/closed_loop_trajectory.csv", "an Aria recording folder")


def lerobot_dataset_info(root: Path) -> dict:
    """``meta/info.json`` of the LeRobot dataset at ``root`` (read locally: never looked up on the hub)."""
    path = Path(root) / LEROBOT_DATASET[0]
    if not path.is_file():
        raise FileNotFoundError(f"{root}: no LeRobot dataset there ({LEROBOT_DATASET[0]} is missing)")
    return json.loads(path.read_text())


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _staging_pid(path: Path) -> int | None:
    try:
        return int(path.name.rsplit("-", 2)[-2])
    except (ValueError, IndexError):
        return None


def recover_stale_staging(output: Path) -> None:
    """Finish what dead runs on ``output`` left: restore a previous output they had moved aside, drop the rest."""
    for path in sorted(output.parent.glob(f".{output.name}{STAGING_MARK}*")):
        pid = _staging_pid(path)
        if pid is None or _pid_alive(pid):
            continue
        previous = path / PREVIOUS
        if previous.exists() and not output.exists():
            previous.rename(output)
        shutil.rmtree(path, ignore_errors=True)


class OutputLocationError(ValueError):
    """An output that cannot be created where it was asked for (parent is a file, no permission, ...)."""


def new_staging_dir(output: Path) -> Path:
    """A new empty staging folder beside ``output``, after recovering what dead runs on ``output`` left."""
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        recover_stale_staging(output)
        staging = output.parent / f".{output.name}{STAGING_MARK}{os.getpid()}-{uuid.uuid4().hex[:8]}"
        staging.mkdir()
    except OSError as exc:
        blocker = next((p for p in output.parents if p.exists()), None)
        reason = (
            f"{blocker} is a file, not a folder"
            if blocker is not None and not blocker.is_dir()
            else f"{output.parent}: {exc.strerror or exc}"
        )
        raise OutputLocationError(f"{output}: cannot create the output there ({reason})") from None
    return staging


@contextmanager
def staging_for(output: Path) -> Iterator[Path]:
    """A new staging folder for ``output`` (:func:`new_staging_dir`) for the block, removed after it whatever happens;
    the block builds in it and ends with :func:`swap_into_place`."""
    staging = new_staging_dir(output)
    try:
        yield staging
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def swap_into_place(built: Path, output: Path, staging: Path) -> None:
    """Rename ``built`` (inside ``staging``) onto ``output``, keeping a previous output recoverable throughout."""
    previous = staging / PREVIOUS
    if output.exists():
        output.rename(previous)
    try:
        built.rename(output)
    except BaseException:
        if previous.exists() and not output.exists():
            previous.rename(output)
        raise


def check_output(output: Path, kind: tuple[str, str], overwrite: bool, option: str = "--overwrite=true") -> None:
    """Before writing ``output``: restore what a killed run moved aside, then refuse an existing output unless
    ``overwrite`` and it is the ``kind`` of folder the command writes (FileExistsError naming the option)."""
    recover_stale_staging(output)
    if output.exists() or output.is_symlink():
        if not overwrite:
            raise FileExistsError(f"{output}: output already exists (pass {option} to replace it)")
        check_replaceable(output, kind, option)


def check_replaceable(output: Path, kind: tuple[str, str], option: str = "--overwrite=true") -> None:
    """Refuse to replace ``output`` unless it is the ``kind`` of folder the command writes (its marker file)."""
    marker, what = kind
    if output.is_symlink() or not output.is_dir() or not (output / marker).is_file():
        found = "a file" if output.is_file() else "a link" if output.is_symlink() else f"a folder without {marker}"
        raise FileExistsError(
            f"{output}: exists and is {found}, not {what}: {option} replaces only {what}; "
            "move it away or choose another output"
        )
