"""Command-line entry points of lerobot-emma.

Each script has one dataclass config (defaults, validation in ``__post_init__``, ``--help`` from its field
comments) and a ``main(cfg)`` wrapped by LeRobot's ``lerobot.configs.parser.wrap``, so options are given as
LeRobot's CLIs take them: ``--episodes=4``, ``--nested.field=value``, lists as ``--names='[a,b]'``, booleans
as ``--overwrite=true``, or a YAML/JSON file with ``--config_path``. ``main(cfg)`` also runs a config object
directly and returns a summary for library use. Scripts with a wrapped ``main`` must not use
``from __future__ import annotations``: ``parser.wrap`` takes the config class from ``main``'s annotation.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from draccus.utils import DecodingError, ParsingError


def console_entry(main: Callable[[], object]) -> Callable[[], None]:
    """The console-script entry point of a wrapped ``main``: parses ``sys.argv``, discards the summary.

    A config whose ``__post_init__`` rejects a value exits with that one-line message (draccus would show a
    traceback), as a malformed option does.
    """

    def entry() -> None:
        try:
            main()
        except ParsingError as exc:
            if isinstance(exc, DecodingError) or not isinstance(exc.__cause__, ValueError):
                raise
            sys.exit(f"error: {exc.__cause__}")

    return entry
