"""The schema section ``turbine``: the parameters shared by the plant and the estimators."""

from __future__ import annotations

from dataclasses import fields

from hawt_common.fields import Field, Section, nonnegative, number, positive

from hawt_turbine.parameters import NONNEGATIVE_FIELDS, POSITIVE_FIELDS, TurbineParameters


def _turbine_field(name: str, default: float, doc: str) -> Field:
    if name in POSITIVE_FIELDS:
        return positive(default, doc)
    return nonnegative(default, doc) if name in NONNEGATIVE_FIELDS else number(default, doc=doc)


# theta_p is checked against the pitch limits by the controller's section
TURBINE = Section(
    {
        f.name: _turbine_field(f.name, f.default, f.metadata["doc"])
        for f in fields(TurbineParameters)
    },
    doc="physical parameters and operating point of the turbine (section 3.4, "
    "hawt_turbine.parameters); the plant and the estimators' models",
)
