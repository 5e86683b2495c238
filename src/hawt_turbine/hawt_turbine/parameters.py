"""Physical parameters and operating point of the turbine (section 3.4): the thesis's values.

The scenario schema's ``turbine`` section (:mod:`hawt_turbine.schema`) takes its descriptions
(``doc``) from this dataclass, its values from ``turbine.preset`` (:mod:`hawt_turbine.presets`;
the default ``thesis_6mw`` holds these defaults, value for value), and
:mod:`hawt_turbine.linear` builds the linear model from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

# Physical validity, checked by the scenario schema: masses, lengths, stiffnesses, inertias,
# air density, speeds, power and time constants must be positive, dampings may be zero; the
# aerodynamic derivatives may take either sign and theta_p is checked against the pitch limits.
POSITIVE_FIELDS = (
    "m_t",
    "L_t",
    "R_b",
    "c_t",
    "c_d",
    "J_r",
    "J_g",
    "rho",
    "P_nom",
    "Omega_r",
    "Omega_g",
    "V_w",
    "Cq",
    "Ct",
    "tau_g",
)
NONNEGATIVE_FIELDS = ("k_t", "k_d")


def _p(default: float, doc: str) -> float:
    """A parameter with its description (the schema's ``doc`` of ``turbine.<name>``)."""
    return field(default=default, metadata={"doc": doc})  # type: ignore[no-any-return]


@dataclass(frozen=True)
class TurbineParameters:
    """Physical parameters and operating point (section 3.4, table of ECN values)."""

    # Erratum: section 3.4 prints m_t = 4.9e8 kg, which puts the tower mode at 0.064 rad/s and
    # contradicts the chapter 4 Bode plots (peak near 2 rad/s); 4.9e5 kg is the intended value.
    m_t: float = _p(4.9e5, "tower-top equivalent mass [kg]")
    L_t: float = _p(95.0, "tower height [m]")
    R_b: float = _p(64.5, "blade radius [m]")
    c_t: float = _p(2.0e6, "tower stiffness [N/m]")
    k_t: float = _p(1.0e3, "tower damping [N/(m/s)]")
    c_d: float = _p(3.3e8, "drive-train torsional stiffness [N m/rad]")
    k_d: float = _p(3.1e6, "drive-train torsional damping [N m/(rad/s)]")
    J_r: float = _p(2.6e7, "rotor inertia [kg m^2]")
    J_g: float = _p(2.9e6, "generator inertia, slow-shaft equivalent [kg m^2]")
    rho: float = _p(1.125, "air density [kg/m^3]")
    P_nom: float = _p(6.0e6, "nominal power [W]")
    Omega_r: float = _p(1.162, "operating-point rotor speed [rad/s]")
    Omega_g: float = _p(1.162, "operating-point generator speed, slow shaft [rad/s]")
    V_w: float = _p(
        14.53,
        "operating-point rotor-effective wind speed [m/s] (a preset with a computed design "
        "point, nrel_5mw, re-linearizes at it when given)",
    )
    theta_p: float = _p(0.136, "operating-point pitch angle [rad]")
    dCq_dtheta: float = _p(-0.290, "aerodynamic torque coefficient slope dCq/dtheta [1/rad]")
    dCq_dlambda: float = _p(-3.74e-3, "torque coefficient slope dCq/dlambda [-]")
    Cq: float = _p(4.9e-2, "operating-point aerodynamic torque coefficient Cq [-]")
    dCt_dtheta: float = _p(-2.1142, "thrust coefficient slope dCt/dtheta [1/rad]")
    dCt_dlambda: float = _p(-1.73e-3, "thrust coefficient slope dCt/dlambda [-]")
    Ct: float = _p(0.325, "operating-point thrust coefficient Ct [-]")
    tau_g: float = _p(0.1, "generator torque servo time constant [s]")

    @classmethod
    def from_mapping(cls, values: dict[str, float]) -> TurbineParameters:
        """Parameters from a mapping of field names to values; unknown names raise ValueError."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(
                f"unknown turbine parameter(s) {unknown}; expected some of {sorted(known)}"
            )
        return cls(**{k: float(v) for k, v in values.items()})

    @property
    def tip_speed_ratio(self) -> float:
        """lambda = Omega_r R_b / V_w at the operating point (3.4)."""
        return self.Omega_r * self.R_b / self.V_w


def turbine_parameters(cfg: dict[str, Any]) -> TurbineParameters:
    """The scenario's turbine parameters (its ``turbine`` section's numeric fields; the rotor
    table ``aero_table`` is :func:`hawt_turbine.rotor_table.load_table`'s)."""
    known = {f.name for f in fields(TurbineParameters)}
    return TurbineParameters.from_mapping({k: v for k, v in cfg["turbine"].items() if k in known})
