"""SIGINT and SIGTERM as a stop request: a flag that the node loop, the launchers and the player
poll (no rclpy here, so the launchers need not import it).

Example:
    >>> import os, signal
    >>> flag, restore = catch_stop_signals()
    >>> os.kill(os.getpid(), signal.SIGTERM)
    >>> bool(flag), flag.reason
    (True, 'SIGTERM')
    >>> restore()
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from typing import Any


class StopFlag:
    """Set by a signal handler (with the signal's name as reason); true once set.

    Plain attributes, no lock: a Python signal handler runs in the main thread between two
    bytecodes, possibly inside another handler, and one that took a lock (a
    ``threading.Event``, as before) could wait for itself. A fault injector hung so for over
    20 min after the parent-death SIGTERM (gdb: nested handlers, the inner one waiting on the
    Event's lock that the outer one held)."""

    def __init__(self) -> None:
        self.raised = False
        self.reason = ""

    def set(self, reason: str) -> None:
        """Raise the flag, recording why (the first reason stays)."""
        if not self.raised:
            self.reason = reason
            self.raised = True

    def __bool__(self) -> bool:
        return self.raised


def install_signal_handlers(flag: StopFlag) -> None:
    """Make SIGINT and SIGTERM set ``flag`` instead of interrupting a callback."""

    def handler(signum: int, _frame: Any) -> None:
        flag.set(signal.Signals(signum).name)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def catch_stop_signals() -> tuple[StopFlag, Callable[[], None]]:
    """A :class:`StopFlag` that SIGINT and SIGTERM raise from now on, and the function that puts
    the previous handlers back (a launcher or player that returns to its caller)."""
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    flag = StopFlag()
    install_signal_handlers(flag)

    def restore() -> None:
        for s, h in previous.items():
            signal.signal(s, h)

    return flag, restore
