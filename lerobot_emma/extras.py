"""Optional SDKs of the ``hardware`` and ``aria`` extras, imported only where that part of the plugin is used.

Importing :mod:`lerobot_emma` registers every EMMA type with LeRobot and must work on a plain
``pip install lerobot_policy_emma``: LeRobot only logs a plugin's import error, so one SDK imported at module
level would silently remove every EMMA type from its command lines. Code that needs an SDK calls
:func:`import_extra` when it is used (a driver's constructor, ``connect``), as LeRobot's motor buses call
``require_package``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

DISTRIBUTION = "lerobot_policy_emma"


def import_extra(module: str, package: str, extra: str, feature: str) -> ModuleType:
    """``module``, imported now; ImportError naming ``feature``, the missing ``package`` and the extra if absent."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(
            f"{feature} needs {package!r} (module {module!r}), which is not installed. "
            f"Install it with: pip install '{DISTRIBUTION}[{extra}]'"
        ) from e
