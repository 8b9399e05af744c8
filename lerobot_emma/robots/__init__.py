"""LeRobot ``Robot`` drivers of the EMMA robot: ``emma`` (hardware), ``emma_sim`` (MuJoCo), the TRACER base.

Importing this package registers ``--robot.type=emma`` and ``--robot.type=emma_sim``. The robot's
description (ViperX table, rig geometry, base limits) is in :mod:`lerobot_emma.embodiment`, below every user;
drivers may import ``schema``, ``embodiment`` and ``envs``; ``schema``, ``embodiment``, ``datasets``,
``envs`` and ``policies`` never import ``robots`` (``tests/package/test_imports.py`` checks the import graph).
"""

from lerobot_emma.robots import emma, emma_sim  # noqa: F401  (registers --robot.type=emma / emma_sim)
