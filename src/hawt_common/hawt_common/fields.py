"""The field machinery of the scenario schema: a :class:`Field` per scalar, a :class:`Section` per
package.

Each package declares its own section next to the code that reads it, as a :class:`Section`
registered in the entry-point group :data:`SCHEMA_GROUP` under the section's name (the
estimators' section is assembled from the estimator registry, :mod:`hawt_fdi_common.registry`).
:mod:`hawt_common.config` reads the group once, validates scenarios against the result and runs
each section's cross-field check.

A field that moved keeps its old key in its section's dict as a :class:`Moved` naming the new
path (relative to that dict): scenario files and ``--set`` overrides that use the old path are
mapped to the new one, so no old path silently does something else.

Example:
    >>> f = positive(2.0, "a length [m]")
    >>> f.check(1.5), f.check(0.0), f.expect
    (True, False, 'a positive number')
    >>> sec = {"hold": positive(0.5, "[s]"), "threshold": {"raise": unit_interval(0.8, "[-]")},
    ...        **moved({"threshold_raise": "threshold.raise"})}
    >>> [path for path, _ in leaves(sec)], moved_paths(sec, "kf.")
    (['hold', 'threshold.raise'], {'kf.threshold_raise': 'kf.threshold.raise'})
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

SCHEMA_GROUP = "hawt.schema"


@dataclass(frozen=True)
class Field:
    """One scalar field of the schema: type, default, an optional check with its description, and
    what the field means (the schema reference table prints ``doc``)."""

    kind: type | tuple[type, ...]
    default: Any
    check: Callable[[Any], bool] | None = None
    expect: str = ""
    nullable: bool = False
    doc: str = ""


@dataclass(frozen=True)
class Section:
    """A top-level section of the schema: its fields (nested dicts are sub-sections) and an
    optional check of the whole validated scenario that raises ``ConfigError`` naming the field
    (for rules across fields)."""

    fields: dict[str, Any]
    check: Callable[[dict[str, Any]], None] | None = None
    doc: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def number(
    default: float | None,
    check: Callable[[float], bool] | None = None,
    expect: str = "",
    nullable: bool = False,
    doc: str = "",
) -> Field:
    """A real number (ints accepted and stored as float)."""
    return Field((int, float), default, check, expect, nullable, doc)


def positive(default: float, doc: str = "") -> Field:
    """A number > 0."""
    return number(default, lambda v: v > 0, "a positive number", doc=doc)


def nonnegative(default: float, doc: str = "") -> Field:
    """A number >= 0."""
    return number(default, lambda v: v >= 0, "a number >= 0", doc=doc)


def choice(default: str, options: tuple[str, ...], doc: str = "") -> Field:
    """One of ``options``."""
    return Field(str, default, lambda v: v in options, f"one of {list(options)}", doc=doc)


def unit_interval(default: float, doc: str = "") -> Field:
    """A number in the open interval (0, 1)."""
    return number(default, lambda v: 0.0 < v < 1.0, "a number in (0, 1)", doc=doc)


@dataclass(frozen=True)
class Moved:
    """The old key of a field that moved: ``to`` is its new path, dotted, relative to the dict
    that holds the old key (``"cusum_h": Moved("cusum.h")``)."""

    to: str


def moved(table: dict[str, str]) -> dict[str, Moved]:
    """A section's table of moved fields, old key -> new relative path, as dict entries."""
    return {old: Moved(new) for old, new in table.items()}


def leaves(fields: dict[str, Any], prefix: str = "") -> Iterator[tuple[str, Field]]:
    """Every field of ``fields`` (sub-sections walked, moved keys skipped) with its dotted
    path."""
    for key, spec in fields.items():
        if isinstance(spec, dict):
            yield from leaves(spec, f"{prefix}{key}.")
        elif isinstance(spec, Field):
            yield f"{prefix}{key}", spec


def moved_paths(fields: dict[str, Any], prefix: str = "") -> dict[str, str]:
    """Every moved key of ``fields``: old dotted path -> new dotted path."""
    out: dict[str, str] = {}
    for key, spec in fields.items():
        if isinstance(spec, dict):
            out.update(moved_paths(spec, f"{prefix}{key}."))
        elif isinstance(spec, Moved):
            out[f"{prefix}{key}"] = f"{prefix}{spec.to}"
    return out
