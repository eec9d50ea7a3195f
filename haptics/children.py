"""Child processes that die with their parent, however the parent dies.

On Linux a child asks the kernel to send it a signal when its parent dies
(``prctl(PR_SET_PDEATHSIG)``): a process pool's workers (:mod:`haptics.experiments.sweep`) and
the board emulators a test or a script starts (:class:`~haptics.link.emulator_process.EmulatorProcess`)
never outlive a parent that was killed, even by SIGKILL, which leaves it no time to stop them.
Elsewhere the request is not made, and a child ends as its parent ends it.

The signal is sent when the *thread* that started the child ends: start children from a thread
that lives as long as they should.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import signal
import sys
from collections.abc import Callable

__all__ = ["die_with_parent", "dying_with_this_process"]

_PR_SET_PDEATHSIG = 1


@functools.cache
def _prctl() -> Callable[..., int] | None:
    """libc's ``prctl`` on Linux, ``None`` elsewhere (looked up once: not between fork and exec)."""
    name = ctypes.util.find_library("c") if sys.platform == "linux" else None
    return None if name is None else ctypes.CDLL(name, use_errno=True).prctl


def die_with_parent(parent: int, signum: int = signal.SIGKILL) -> None:
    """In a child process: be sent ``signum`` when the parent dies (Linux), and exit at once if
    ``parent`` (the parent's process id) died before the request took effect."""
    prctl = _prctl()
    if prctl is not None:
        prctl(_PR_SET_PDEATHSIG, signum)
    if os.getppid() != parent:
        os._exit(1)


def dying_with_this_process(signum: int = signal.SIGKILL) -> Callable[[], None]:
    """A ``preexec_fn`` for :class:`subprocess.Popen`: the child is sent ``signum`` when this
    process dies (libc is looked up here, in the parent, so that the child only calls it)."""
    _prctl()
    return functools.partial(die_with_parent, os.getpid(), signum)
