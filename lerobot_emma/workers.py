"""Worker processes of the converters and the sim recorder: how work is split, and that workers die with us."""

from __future__ import annotations

import os
import threading
import time


def split_consecutive(n: int, parts: int) -> list[range]:
    """``range(n)`` in ``min(n, parts)`` consecutive, non-empty runs whose lengths differ by at most one."""
    parts = max(1, min(n, parts))
    bounds = [i * n // parts for i in range(parts + 1)]
    return [range(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def exit_with_parent(parent_pid: int, interval_s: float = 0.2) -> threading.Thread:
    """In a worker: exit at once (``os._exit``) when ``parent_pid`` is gone, e.g. killed with SIGKILL.

    A worker of a killed command would otherwise finish its episode and keep writing into the staging folder
    that the next run removes. The worker also exits when its own parent changes (a forkserver's workers are the
    server's children, and the server exits with the command; a dead but unreaped command still answers
    ``kill(pid, 0)``).
    """
    own_parent = os.getppid()

    def gone() -> bool:
        if os.getppid() != own_parent:
            return True
        try:
            os.kill(parent_pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            pass
        return False

    def watch() -> None:
        while not gone():
            time.sleep(interval_s)
        os._exit(1)

    thread = threading.Thread(target=watch, name="exit-with-parent", daemon=True)
    thread.start()
    return thread
