"""A campaign's scenario axes: named levels of the plant whose every combination is a variant.

``axes:`` maps an axis to its levels, each level a set of overrides exactly as a variant is::

    axes:
      actuator:
        pade: {overrides: ["actuator.model=pade"]}
        transport: {overrides: ["actuator.model=transport"]}
      rotor:
        linear: {overrides: ["plant.model=linear"]}
        nonlinear: {overrides: ["plant.model=nonlinear", "controller.pitch_min=0.0"]}
    exclude:                       # combinations not run: every listed axis matches
      - {rotor: linear, wind: [mean_18, ramp_13_20]}

Every combination not excluded (a *cell*) becomes a variant named ``axis=level,axis=level``
whose overrides are its levels' in axis order, with ``axes: {axis: level}`` kept for the report.
A scenario runs on the cells when it says ``axes: true`` (as well as on its ``variants``, all the
plain variants by default, ``[]`` none); a target with ``cells: {axis: level | [levels]}`` is
checked on every matching cell (:mod:`hawt_analysis.targets`).
"""

from __future__ import annotations

import itertools
from typing import Any

from hawt_common.errors import HawtError


class AxesError(HawtError, ValueError):
    """The ``axes``/``exclude`` of a campaign file are not valid."""


def cell_name(levels: dict[str, str]) -> str:
    """The variant name of a cell: ``axis=level`` joined by commas, in axis order."""
    return ",".join(f"{a}={lv}" for a, lv in levels.items())


def matches(levels: dict[str, str], selector: dict[str, Any] | None) -> bool:
    """The cell ``levels`` matches ``selector`` ({axis: level or list of levels}; None or {}:
    every cell)."""
    for axis, want in (selector or {}).items():
        allowed = want if isinstance(want, list) else [want]
        if levels.get(axis) not in [str(x) for x in allowed]:
            return False
    return True


def _check(axes: Any, exclude: Any) -> None:
    if not isinstance(axes, dict) or not axes:
        raise AxesError("axes: expected a mapping of axis -> {level: {overrides: [...]}}")
    for axis, levels in axes.items():
        if not isinstance(levels, dict) or not levels:
            raise AxesError(f"axes.{axis}: expected a non-empty mapping of levels")
        for lv, spec in levels.items():
            if not isinstance(spec, dict) or not isinstance(spec.get("overrides", []), list):
                raise AxesError(f"axes.{axis}.{lv}: expected {{overrides: [...]}}")
    if not isinstance(exclude, list):
        raise AxesError("exclude: expected a list of {axis: level | [levels]}")
    check_selectors(axes, exclude, "exclude")


def check_selectors(axes: dict[str, Any], selectors: list[Any], where: str) -> None:
    """Every selector names known axes and levels."""
    for i, sel in enumerate(selectors):
        if not isinstance(sel, dict):
            raise AxesError(f"{where}[{i}]: expected a mapping of axis -> level(s)")
        for axis, want in sel.items():
            if axis not in axes:
                raise AxesError(
                    f"{where}[{i}]: unknown axis {axis!r}; expected one of {list(axes)}"
                )
            for lv in want if isinstance(want, list) else [want]:
                if str(lv) not in axes[axis]:
                    raise AxesError(
                        f"{where}[{i}].{axis}: unknown level {lv!r}; "
                        f"expected one of {list(axes[axis])}"
                    )


def expand(axes: Any, exclude: Any = None) -> dict[str, dict[str, Any]]:
    """The variants of the cells of ``axes`` (the product minus ``exclude``), by name."""
    exclude = [] if exclude is None else exclude
    _check(axes, exclude)
    out: dict[str, dict[str, Any]] = {}
    names = list(axes)
    for combo in itertools.product(*(list(axes[a]) for a in names)):
        levels = {a: str(lv) for a, lv in zip(names, combo)}
        if any(matches(levels, sel) for sel in exclude):
            continue
        overrides = [o for a, lv in zip(names, combo) for o in axes[a][lv].get("overrides", [])]
        out[cell_name(levels)] = {"overrides": overrides, "axes": levels}
    if not out:
        raise AxesError("axes: every combination is excluded")
    return out


def add_cells(data: dict[str, Any]) -> None:
    """Expand ``data['axes']`` (if any) into cell variants of ``data['variants']``; the cells'
    names in ``data['cells']``."""
    data["cells"] = []
    if data.get("axes") is None:
        return
    cells = expand(data["axes"], data.get("exclude"))
    sel = [tg.get("cells") or {} for tg in data.get("targets", []) if "cells" in tg]
    check_selectors(data["axes"], sel, "targets.cells")
    clash = sorted(set(cells) & set(data["variants"]))
    if clash:
        raise AxesError(f"variants: {clash} clash with the names of axis cells")
    data["variants"].update(cells)
    data["cells"] = list(cells)


def plain_variants(campaign: dict[str, Any]) -> list[str]:
    """The variants that are not axis cells."""
    return [k for k, v in campaign["variants"].items() if not (v or {}).get("axes")]
