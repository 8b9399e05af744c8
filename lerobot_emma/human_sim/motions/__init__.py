"""One motion script per task the simulated person performs; importing this package registers them all.

To add a task: write ``<task>.py`` here with a :class:`lerobot_emma.human_sim.motion.MotionScript` subclass
decorated with ``@register_motion("<task>")`` (the task's name in :mod:`lerobot_emma.envs.tasks`, whose seeded
layout and scene it is performed in), and import it below.
"""

from lerobot_emma.human_sim.motions import grocery_shopping, handover_wine, push_chair, table_service  # noqa: F401
