"""A child process that dies with its parent (Linux ``prctl(PR_SET_PDEATHSIG)``), declared once.

Used where a child must never outlive the process that started it, even when that one is killed with
SIGKILL and gets no chance to clean up (issue 13): ``serve``'s worker, the worker's capture process (it
would keep the camera device open) and the service's measurement processes. The signal is sent when the
*thread* that started the child exits, so children are started from long-lived threads only.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal

PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGKILL, parent_pid: int | None = None) -> None:
    """Ask the kernel to send ``sig`` to this process when its parent dies. Where there is no prctl (not
    Linux), nothing happens: the parent's own shutdown still stops the child.

    ``parent_pid``: the process that started this one. A spawned child asks only once its imports are done
    (1-3 s); a parent killed before that is already gone, no signal would ever come, and the child would
    wait for work forever. So where its parent is no longer ``parent_pid``, it exits at once."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, sig)
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)


def die_with_parent_gently() -> None:
    """``die_with_parent`` with SIGTERM, for a child that flushes its work when told to stop."""
    die_with_parent(signal.SIGTERM)
