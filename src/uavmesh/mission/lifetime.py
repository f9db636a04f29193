"""Child processes that do not outlive the mission's process."""

from __future__ import annotations

import ctypes
import os
import signal

__all__ = ["die_with_parent"]

PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int | None = None) -> None:
    """In a child: get SIGTERM when the parent dies (Linux; elsewhere nothing), so a mission
    killed outright leaves no orphan holding its pipes open. Call it first thing in the child
    (``preexec_fn``, a pool's initializer); ``parent``, the PID it was started by, also catches
    a parent that died before the call."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        return
    if parent is not None and os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGTERM)
