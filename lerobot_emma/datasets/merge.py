"""Merging datasets: a pre-check that names the dataset and what differs, then LeRobot's own merge.

LeRobot's merge (``aggregate_datasets``, what ``lerobot-edit-dataset --operation.type=merge`` runs) requires one
fps, robot type and feature set; on a mismatch it raises with both feature dictionaries printed in full.
:func:`check_mergeable` says which dataset differs and how, in one line, before anything is written.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lerobot_emma.outputs import (
    LEROBOT_DATASET,
    check_output,
    lerobot_dataset_info,
    staging_for,
    swap_into_place,
)


def _feature_signature(feature: dict) -> tuple:
    """What a merge needs equal in a feature (LeRobot ignores the video encoder's details)."""
    return feature["dtype"], tuple(feature["shape"]), tuple(feature.get("names") or ())


def check_mergeable(roots: Sequence[Path]) -> None:
    """Refuse datasets that cannot be merged (fps, robot type, features), naming the first that differs."""
    if len(roots) < 2:
        raise ValueError(f"a merge needs at least 2 datasets, got {len(roots)}")
    first, reference = roots[0], lerobot_dataset_info(roots[0])
    for root in roots[1:]:
        info = lerobot_dataset_info(root)
        for key, what in (("fps", "fps"), ("robot_type", "robot type")):
            if info.get(key) != reference.get(key):
                hint = " (convert both at one --convert.fps; the converters' default is 30)" if key == "fps" else ""
                raise ValueError(f"{root}: {what} {info.get(key)!r}, but {first} has {reference.get(key)!r}{hint}")
        ours, theirs = reference["features"], info["features"]
        if set(ours) != set(theirs):
            missing, extra = sorted(set(ours) - set(theirs)), sorted(set(theirs) - set(ours))
            raise ValueError(f"{root}: features differ from {first}: missing {missing}, extra {extra}")
        for name in ours:
            if _feature_signature(ours[name]) != _feature_signature(theirs[name]):
                a, b = _feature_signature(theirs[name]), _feature_signature(ours[name])
                raise ValueError(
                    f"{root}: feature {name!r} is {a[0]} {list(a[1])}, but {first} has {b[0]} {list(b[1])}"
                    + (" (names differ)" if a[:2] == b[:2] else "")
                )


def merge_datasets(
    roots: Sequence[Path], repo_ids: Sequence[str], output: Path, repo_id: str, overwrite: bool = False
) -> dict:
    """Check, then merge ``roots`` into ``output`` with LeRobot's ``aggregate_datasets`` (staged, swapped in)."""
    from lerobot.datasets.aggregate import aggregate_datasets

    roots, output = [Path(r) for r in roots], Path(output).expanduser().resolve()
    check_mergeable(roots)
    check_output(output, LEROBOT_DATASET, overwrite)
    with staging_for(output) as staging:
        built = staging / "dataset"
        aggregate_datasets(list(repo_ids), repo_id, roots=roots, aggr_root=built)
        swap_into_place(built, output, staging)
    info = lerobot_dataset_info(output)
    return {"output": str(output), "episodes": info["total_episodes"], "frames": info["total_frames"]}
