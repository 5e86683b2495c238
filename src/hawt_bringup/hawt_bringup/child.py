"""The entry of every supervised node process: die with the launcher, then run the node module.

``python -m hawt_bringup.child MODULE ARGS...`` (started by :mod:`hawt_bringup.supervisor`)
asks the Linux kernel for a signal when its parent dies (``prctl(PR_SET_PDEATHSIG)``, the
signal named by ``HAWT_PDEATHSIG``, default SIGTERM, so the node drains and a recorder closes its
bag), exits at once if the parent is already gone (``HAWT_PARENT_PID``), arms a watchdog that
ends the process ``HAWT_ORPHAN_GRACE`` s (default 15) after the parent is gone if its own
shutdown has not (one clean-clone run showed a fault injector alive 30 s after kill -9 of its
launcher, refusing the next graph on the domain), and then runs
``MODULE`` as ``__main__`` in this same process (``runpy``: the node's pid is this pid). A node
that refuses to start (another node publishes on its topics) exits with ``REFUSED_EXIT`` after
one line naming the namespace and the other node; the supervisor does not restart it. Done
here rather than in a ``preexec_fn``, which is unsafe in a parent with threads (the launcher
drains node output in threads).
"""

from __future__ import annotations

import ctypes
import faulthandler
import os
import runpy
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1
ORPHAN_GRACE_S = 15.0  # s an orphaned node may take to drain and close before it is ended


def set_parent_death_signal(sig: int) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies; False off Linux."""
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0


def exit_when_orphaned(parent: int, grace: float, poll: float = 0.5) -> threading.Thread:
    """A daemon thread that ends this process (``os._exit(1)``) ``grace`` s after its parent
    ``parent`` is gone: the parent-death signal has started the node's own shutdown by then, and
    a shutdown that hangs must not leave an orphan publishing into the next graph."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll)
        time.sleep(grace)
        try:  # (the launcher that read our stderr is gone: the pipe may be broken)
            print(f"{sys.argv[0]}: still running {grace:g} s after the launcher died: exiting",
                  file=sys.stderr, flush=True)  # fmt: skip
            faulthandler.dump_traceback(sys.stderr)  # where its shutdown hung
        except (OSError, ValueError):
            pass
        os._exit(1)

    thread = threading.Thread(target=watch, name="orphan-watchdog", daemon=True)
    thread.start()
    return thread


def main(argv: list[str] | None = None) -> None:
    """Arm the parent-death signal, check the parent, run the module named by ``argv[0]``."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print("usage: python -m hawt_bringup.child MODULE [ARGS...]", file=sys.stderr)
        raise SystemExit(2)
    sig = signal.Signals[os.environ.get("HAWT_PDEATHSIG", "SIGTERM")]
    set_parent_death_signal(sig)
    parent = os.environ.get("HAWT_PARENT_PID")
    if parent is not None and os.getppid() != int(parent):
        os._exit(1)  # the launcher died before prctl took effect
    grace = float(os.environ.get("HAWT_ORPHAN_GRACE", ORPHAN_GRACE_S))
    exit_when_orphaned(int(parent) if parent is not None else os.getppid(), grace)
    sys.argv = [argv[0], *argv[1:]]
    from hawt_common.node_base import REFUSED_EXIT, DuplicateNamespaceError

    try:
        runpy.run_module(argv[0], run_name="__main__", alter_sys=True)
    except DuplicateNamespaceError as exc:  # one line, and an exit code the launcher knows
        print(f"{argv[0]}: refused to start: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(REFUSED_EXIT) from None


if __name__ == "__main__":
    main()
