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

#: Errors that report bad input (a missing or malformed file, an output that cannot be written, a bad value).
USER_ERRORS = (ValueError, FileNotFoundError, FileExistsError, NotADirectoryError, IsADirectoryError, PermissionError)
DEBUG_FLAG = "--debug"


def console_entry(main: Callable[[], object]) -> Callable[[], None]:
    """The console-script entry point of a wrapped ``main``: parses ``sys.argv``, discards the summary.

    Bad input (:data:`USER_ERRORS`, including a config whose ``__post_init__`` rejects a value, which draccus
    would show as a traceback) exits with a one-line ``error: ...`` message; ``--debug`` shows the traceback.
    """

    def entry() -> None:
        debug = DEBUG_FLAG in sys.argv[1:]
        if debug:
            sys.argv.remove(DEBUG_FLAG)
        try:
            main()
        except ParsingError as exc:
            if debug or isinstance(exc, DecodingError) or not isinstance(exc.__cause__, ValueError):
                raise
            sys.exit(f"error: {exc.__cause__}")
        except USER_ERRORS as exc:
            if debug:
                raise
            sys.exit(f"error: {exc} ({DEBUG_FLAG} shows the traceback)")

    return entry
