"""The schema section ``turbine``: the parameters shared by the plant and the estimators.

A turbine is data: ``turbine.preset`` names one (:mod:`hawt_turbine.presets`: ``thesis_6mw``,
the default, or ``nrel_5mw``) and every other field defaults to null, "the preset's value". The
section check fills them (:func:`hawt_turbine.presets.resolve_turbine`), so after validation
each field holds a number and a ``turbine.<field>`` override applies on top of the preset. The
schema reference shows the ``thesis_6mw`` value of each field in its meaning.

The controller section's check, which reads ``turbine.theta_p`` and runs before this one
(sections are checked in name order), resolves the preset first (:func:`resolve`).
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from hawt_common.fields import Field, Section, choice
from hawt_common.scenario_yaml import ConfigError

from hawt_turbine.parameters import NONNEGATIVE_FIELDS, POSITIVE_FIELDS, TurbineParameters
from hawt_turbine.presets import DEFAULT_PRESET, PRESETS, PresetError, resolve_turbine


def _turbine_field(name: str, default: float, doc: str) -> Field:
    """A nullable number (null: the preset's), checked when given."""
    if name in POSITIVE_FIELDS:
        check, expect = (lambda v: v > 0), "a positive number or null (the preset's)"
    elif name in NONNEGATIVE_FIELDS:
        check, expect = (lambda v: v >= 0), "a number >= 0 or null (the preset's)"
    else:
        check, expect = None, "a number or null (the preset's)"
    return Field(
        (int, float),
        None,
        check,
        expect,
        True,
        f"{doc}; null: the preset's ({default:g} in {DEFAULT_PRESET})",
    )


def resolve(cfg: dict[str, Any]) -> dict[str, Any]:
    """Fill the scenario's null ``turbine`` fields from ``turbine.preset`` (in place,
    idempotent) and return the section; ConfigError naming ``turbine.aero_table`` if the table
    cannot be read, ``turbine.preset`` if its design point has no steady state."""
    from hawt_turbine.rotor_table import RotorTableError, load_table

    try:
        turbine = resolve_turbine(cfg["turbine"])
        load_table(turbine["aero_table"])
    except PresetError as exc:
        raise ConfigError(f"turbine.preset: {exc}") from None
    except RotorTableError as exc:
        raise ConfigError(f"turbine.aero_table: {exc}") from None
    return turbine


def _check_turbine(cfg: dict[str, Any]) -> None:
    """The preset resolved; ``aero_table`` is a preset or a readable rotor table."""
    resolve(cfg)


# theta_p is checked against the pitch limits by the controller's section
TURBINE = Section(
    {
        "preset": choice(
            DEFAULT_PRESET,
            PRESETS,
            "the turbine (hawt_turbine.presets/*.yaml): thesis_6mw, the thesis's 6 MW "
            "(section 3.4), or nrel_5mw, the NREL 5-MW reference (Jonkman et al. 2009, with "
            "ROSCO's pitch gain schedule); the null fields below take its values, its design "
            "point from its rotor table",
        ),
        **{
            f.name: _turbine_field(f.name, f.default, f.metadata["doc"])
            for f in fields(TurbineParameters)
        },
        # not a TurbineParameters float: the rotor surface of the nonlinear plant and of the
        # operating-point solver (hawt_turbine.operating_point)
        "aero_table": Field(
            str,
            None,
            lambda v: bool(v),
            "a preset (thesis_6mw, nrel_5mw), a rotor table file path or null",
            True,
            doc="rotor table Cp/Ct/Cq(TSR, pitch) in ROSCO's Cp_Ct_Cq format "
            "(hawt_turbine.rotor_table): a preset thesis_6mw | nrel_5mw or a file path; "
            "null: the preset's",
        ),
    },
    _check_turbine,
    doc="physical parameters and operating point of the turbine (section 3.4, "
    "hawt_turbine.parameters), from turbine.preset with per-field overrides; the plant and "
    "the estimators' models",
)
