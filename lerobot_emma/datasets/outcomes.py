"""How each episode of a sim recording ended: ``meta/episode_outcomes.json``, written by the sim recorder.

A JSON list, in episode order, of :func:`lerobot_emma.recording.sim_recorder.episode_outcome` dicts (success,
stages reached, failure, frames, ``done_frame``); the demo keeps the successful demonstrations by it and the robot
converter takes static phase labels from it.
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["OUTCOMES_FILE", "read_outcomes"]

OUTCOMES_FILE = "meta/episode_outcomes.json"


def read_outcomes(root: Path) -> list[dict]:
    """The per-episode outcomes a sim recording wrote (:data:`OUTCOMES_FILE`), with an error naming a missing file."""
    path = Path(root) / OUTCOMES_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no episode outcomes (was {root} recorded by lerobot-emma-record-sim?)")
    return json.loads(path.read_text())
