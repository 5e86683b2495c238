"""The ``clock`` section of the schema: the simulation time of sample 0 (docs/farm.md).

``clock.start`` is 0 (1970, the default), ``"now"`` (resolved once by the launcher, whole
seconds: :func:`hawt_bringup.farm_config.resolve_clock_start`) or an ISO 8601 date
(``"2026-01-01T00:00:00Z"``; no zone: UTC). The section lives here, not in the launcher, because
the plant (the clock master) and the fault injector stamp their samples with
:func:`clock_start_ns` and do not depend on hawt_bringup.

Example:
    >>> clock_start_ns({"clock": {"start": "1970-01-01T00:00:01Z"}})
    1000000000
"""

from __future__ import annotations

import datetime as _dt
import time
from typing import Any

from hawt_common.fields import Field, Section


def now_start_ns() -> int:
    """The current time in whole seconds [ns since 1970] (``clock.start: now``)."""
    return int(time.time()) * 1_000_000_000


def start_ns(value: Any, now_ok: bool = False) -> int | None:
    """Nanoseconds since 1970 of a ``clock.start`` value (None: not a date)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return 0 if value == 0 else None
    if value == "now":
        return now_start_ns() if now_ok else None
    if isinstance(value, str):
        try:
            value = _dt.datetime.fromisoformat(value.replace("Z", "+00:00"))
        except ValueError:
            return None
    if isinstance(value, _dt.date) and not isinstance(value, _dt.datetime):
        value = _dt.datetime(value.year, value.month, value.day)
    if not isinstance(value, _dt.datetime):
        return None
    if value.tzinfo is None:
        value = value.replace(tzinfo=_dt.UTC)
    delta = value - _dt.datetime(1970, 1, 1, tzinfo=_dt.UTC)
    ns = (delta.days * 86400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000
    return ns if 0 <= ns < 2**62 else None


def clock_start_ns(cfg: dict[str, Any]) -> int:
    """The simulation time of sample 0 [ns since 1970]; ``now`` should be resolved first
    (:func:`hawt_bringup.farm_config.resolve_clock_start`), else it is the current time of each
    caller."""
    ns = start_ns(cfg["clock"]["start"], now_ok=True)
    return 0 if ns is None else ns


def _start_ok(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return value == 0
    return isinstance(value, (str, _dt.date)) and start_ns(value, now_ok=True) is not None


def _start_text(value: Any) -> Any:
    """A date of ``clock.start`` as ISO text (so the scenario stays plain YAML/JSON data)."""
    if isinstance(value, _dt.date) and not isinstance(value, _dt.datetime):
        return value.isoformat()
    if isinstance(value, _dt.datetime):
        if value.tzinfo is None:
            value = value.replace(tzinfo=_dt.UTC)
        return value.isoformat().replace("+00:00", "Z")
    return value


def _check_clock(cfg: dict[str, Any]) -> None:
    """Not a check: a YAML date of ``clock.start`` becomes ISO text."""
    cfg["clock"]["start"] = _start_text(cfg["clock"]["start"])


CLOCK = Section(
    {
        "start": Field(
            (int, str, _dt.date),
            0,
            _start_ok,
            "0, 'now' or an ISO 8601 date like '2026-01-01T00:00:00Z'",
            doc="simulation time of sample 0: 0 (1970), 'now' (whole seconds, resolved once by "
            "the launcher) or an ISO 8601 date (no zone: UTC)",
        ),
    },
    _check_clock,
    "the simulation clock of a run or a farm (hawt_common.clock)",
)
