"""The one base class of the errors a user can cause and fix.

Every subsystem has one error class for the problems of its input (a scenario, a bag, an
argument, a campaign, a model...), and each derives from :class:`HawtError` beside its other
bases (``ValueError``, ``RuntimeError``), so that ``except ValueError`` keeps working. The
``hawt`` command catches :class:`HawtError` and prints ``hawt <verb>: <message>`` in one line
with exit status 2; the message says what was expected and what was found.
"""

from __future__ import annotations


class HawtError(Exception):
    """A user error: its message is printed in one line (``hawt`` exits with status 2)."""
