"""``lerobot-emma-record-sim``: ``lerobot-record``'s ``emma_sim`` dataset, as fast as the simulation runs.

Takes ``lerobot-record``'s ``--robot.*``, ``--teleop.*`` and ``--dataset.*`` flags for ``--robot.type=emma_sim``
and ``--teleop.type=emma_expert`` (its display, sound and resume flags do not apply) plus ``--num_workers``, and
writes the same dataset without pacing to the control rate; see :mod:`lerobot_emma.recording.sim_recorder`.
``lerobot-record`` stays the path for hardware.

Example (50 static handover episodes of 20 s, seeds 0..49)::

    lerobot-emma-record-sim --robot.type=emma_sim --robot.task=handover_wine --robot.static=true \\
        --teleop.type=emma_expert --teleop.mode=static --dataset.repo_id=local/robot_raw \\
        --dataset.root=data/robot_raw --dataset.num_episodes=50 --dataset.single_task="Hand over the glass" \\
        --dataset.episode_time_s=20 --dataset.push_to_hub=false --num_workers=2
"""

import logging
from dataclasses import asdict
from pprint import pformat

from lerobot.configs import parser
from lerobot.utils.utils import init_logging

from lerobot_emma.recording.sim_recorder import RecordingSummary, SimRecordConfig, record_sim
from lerobot_emma.scripts import console_entry


@parser.wrap()
def main(cfg: SimRecordConfig) -> RecordingSummary:
    """Record the configured episodes and log how much faster than real time it went."""
    init_logging()
    logging.info(pformat(asdict(cfg)))
    summary = record_sim(cfg)
    logging.info(
        "recorded %d episodes (%d frames, %.0f s at %d fps) into %s in %.1f s: %.1fx real time; "
        "the expert completed %d of them",
        summary.episodes,
        summary.frames,
        summary.frames / summary.fps,
        summary.fps,
        summary.root,
        summary.wall_s,
        summary.realtime_factor,
        summary.successes,
    )
    return summary


cli = console_entry(main)


if __name__ == "__main__":
    cli()
