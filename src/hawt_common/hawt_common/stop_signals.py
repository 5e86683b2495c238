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
import threading
from collections.abc import Callable
from typing import Any


class StopFlag:
    """Set by a signal handler (with the signal's name as reason); true once set."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.reason = ""

    def set(self, reason: str) -> None:
        """Raise the flag, recording why."""
        self.reason = reason
        self.event.set()

    def __bool__(self) -> bool:
        return self.event.is_set()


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
