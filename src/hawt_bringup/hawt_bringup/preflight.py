"""Checks that need more than the schema, run before anything of a run is created.

:func:`load_scenario` validates every field against the schema. Some errors only show when the
model is built or a file is opened; :func:`preflight` runs those checks before the launcher
creates a bag directory or starts a node, so a bad scenario leaves nothing behind.
"""

from __future__ import annotations

from typing import Any


class PreflightError(ValueError):
    """The scenario passed the schema but cannot run; the message names the field."""


def preflight(cfg: dict[str, Any]) -> None:
    """Raise :class:`PreflightError` if the validated scenario ``cfg`` cannot run."""
