"""Child processes that never outlive the command that started them.

``mntf launch``, ``record``, ``bundle``, ... start node processes and workers. When the
command ends by Ctrl-C it stops them itself; SIGTERM (what systemd and docker send) and SIGHUP
are turned into the same KeyboardInterrupt (:func:`interrupt_on_termination`). A SIGKILL
cannot be caught: each child asks the kernel for a signal when its parent dies
(``prctl(PR_SET_PDEATHSIG)``, Linux) and checks, right after, that the parent is still the one
that started it, in case it died before the request.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Callable
from types import FrameType

_PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGTERM, parent: int | None = None) -> None:
    """In a child: receive ``sig`` when the parent process dies (no-op off Linux)."""
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    if parent is not None and os.getppid() != parent:
        os.kill(os.getpid(), sig)


def child_preexec(sig: int = signal.SIGTERM) -> Callable[[], None]:
    """A ``preexec_fn`` for subprocess.Popen: the child dies with the calling process."""
    parent = os.getpid()
    return lambda: die_with_parent(sig, parent)


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


def interrupt_on_termination() -> None:
    """SIGTERM and SIGHUP raise KeyboardInterrupt in the main thread, like Ctrl-C."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _raise_interrupt)
