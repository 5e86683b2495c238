"""Closed-loop stability of a scenario's PI controller, checked before a run starts.

The discrete closed loop (4.21) of plant, Pade delay block and PI controller is stable when the
spectral radius of its state matrix is below 1. :func:`stability_cases` lists the gain/delay
pairs a scenario can reach: the nominal actuator, each configured fault (its faulty value; for an
incipient drift also the intermediate values), and both faults at once when both are active.
The pitch limits are ignored: they bound the command but do not stabilise an unstable loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from hawt_plant_sim.plant_error import plant_parameters
from hawt_turbine.linear import build_pieces

from hawt_controller.closed_loop import closed_loop_matrix

DRIFT_POINTS = 5  # intermediate values checked along an incipient drift


@dataclass(frozen=True)
class LoopCase:
    """One actuator condition and the spectral radius of its discrete closed loop."""

    label: str
    sigma: float
    delay: float
    radius: float

    @property
    def stable(self) -> bool:
        """True if every closed-loop eigenvalue lies strictly inside the unit circle."""
        return bool(np.isfinite(self.radius) and self.radius < 1.0)


def _fault_values(cfg: dict[str, Any], kind: str, nominal: float) -> list[float]:
    f = cfg["faults"][kind]
    if f["kind"] == "none":
        return []
    if f["kind"] == "incipient":
        return [float(v) for v in np.linspace(nominal, f["value"], DRIFT_POINTS + 2)[1:]]
    return [float(f["value"])]


def stability_cases(cfg: dict[str, Any]) -> list[tuple[str, float, float]]:
    """(label, sigma, delay [s]) of every actuator condition the scenario can reach."""
    T0 = cfg["actuator"]["delay"]
    gains = _fault_values(cfg, "gain", 1.0)
    delays = _fault_values(cfg, "delay", T0)
    cases = [("nominal", 1.0, T0)]
    cases += [("faults.gain", s, T0) for s in gains]
    cases += [("faults.delay", 1.0, d) for d in delays]
    if gains and delays:
        cases.append(("faults.gain + faults.delay", gains[-1], delays[-1]))
    return cases


def spectral_radius(A: np.ndarray) -> float:
    """Largest eigenvalue magnitude of A (inf if A is not finite or the solver fails)."""
    if not np.all(np.isfinite(A)):
        return float("inf")
    try:
        return float(np.max(np.abs(np.linalg.eigvals(A))))
    except np.linalg.LinAlgError:
        return float("inf")


def closed_loop_cases(cfg: dict[str, Any]) -> list[LoopCase]:
    """The spectral radius of the discrete closed loop for every case of the scenario."""
    c = cfg["controller"]
    # the loop that runs: the simulated plant (plant_error applied) with the controller
    pieces = build_pieces(plant_parameters(cfg), cfg["sample_time"], cfg["actuator"]["delay"])
    out = []
    for label, sigma, delay in stability_cases(cfg):
        A = closed_loop_matrix(pieces, c["K_PD"], c["tau_PD"], sigma, delay)
        out.append(LoopCase(label, sigma, delay, spectral_radius(A)))
    return out


def unstable_cases(cfg: dict[str, Any]) -> list[LoopCase]:
    """The cases of :func:`closed_loop_cases` whose closed loop is not stable."""
    return [case for case in closed_loop_cases(cfg) if not case.stable]
