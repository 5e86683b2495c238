"""The schema section ``turbine``: the parameters shared by the plant and the estimators."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from hawt_common.fields import Field, Section, nonnegative, number, positive
from hawt_common.scenario_yaml import ConfigError

from hawt_turbine.parameters import NONNEGATIVE_FIELDS, POSITIVE_FIELDS, TurbineParameters


def _turbine_field(name: str, default: float, doc: str) -> Field:
    if name in POSITIVE_FIELDS:
        return positive(default, doc)
    return nonnegative(default, doc) if name in NONNEGATIVE_FIELDS else number(default, doc=doc)


def _check_turbine(cfg: dict[str, Any]) -> None:
    """``aero_table`` is a preset or a readable rotor table (hawt_turbine.rotor_table)."""
    from hawt_turbine.rotor_table import RotorTableError, load_table

    try:
        load_table(cfg["turbine"]["aero_table"])
    except RotorTableError as exc:
        raise ConfigError(f"turbine.aero_table: {exc}") from None


# theta_p is checked against the pitch limits by the controller's section
TURBINE = Section(
    {
        **{
            f.name: _turbine_field(f.name, f.default, f.metadata["doc"])
            for f in fields(TurbineParameters)
        },
        # not a TurbineParameters float: the rotor surface of the nonlinear plant and of the
        # operating-point solver (hawt_turbine.operating_point)
        "aero_table": Field(
            str,
            "thesis_6mw",
            lambda v: bool(v),
            "a preset (thesis_6mw, nrel_5mw) or a rotor table file path",
            doc="rotor table Cp/Ct/Cq(TSR, pitch) in ROSCO's Cp_Ct_Cq format "
            "(hawt_turbine.rotor_table): a preset thesis_6mw | nrel_5mw or a file path",
        ),
    },
    _check_turbine,
    doc="physical parameters and operating point of the turbine (section 3.4, "
    "hawt_turbine.parameters); the plant and the estimators' models",
)
