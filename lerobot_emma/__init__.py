"""EMMA (Scaling Mobile Manipulation via Egocentric Human Data) as a LeRobot plugin.

Importing this package registers every plugin class it provides with LeRobot (policy ``emma``, env
``emma``, robots ``emma`` and ``emma_sim``, teleoperator ``emma_expert``): each subpackage's
``__init__`` imports its registered config modules. No hardware SDK is imported here (see :mod:`.extras`).
"""

__version__ = "0.1.0"

import os

# Headless rendering unless the user chose a backend: MuJoCo reads MUJOCO_GL once, when it is first imported, and the
# registration imports below import it.
os.environ.setdefault("MUJOCO_GL", "egl")

from lerobot_emma import envs, policies, robots, teleoperators  # noqa: E402, F401  (registration side effects)
from lerobot_emma.lerobot_compat import quiet_decoder_fallback  # noqa: E402

quiet_decoder_fallback()
