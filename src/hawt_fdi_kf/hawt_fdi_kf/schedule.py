"""The estimators' model scheduled on the operating point (``estimator_model.schedule``).

The thesis linearizes the rotor once, at 14.53 m/s; on a real rotor dQ/dtheta grows from 0.30x
of that at 12.5 m/s to 2.85x at 24 m/s, and a sigma-hat of the fixed model then reads the
rotor's sensitivity, not the actuator's gain. Scheduled, the model (3.19)-(3.20) is
re-linearized from the rotor table (``turbine.aero_table``) at the full-load steady state of
the operating wind V_s (:func:`hawt_turbine.operating_point.linearized_parameters`), found from
the measurements alone: the estimator's own absolute wind estimate, low-passed with time
constant ``schedule_time_constant`` (a running mean over the first samples, so that it starts
where the turbine is). The grid is ``schedule_step`` m/s from just above rated to the table's
end; a model is built when its grid point is first visited.

When V_s moves to another grid point, the model changes and the deviations are re-expressed
about the new operating point (deterministic shifts, the covariance is unchanged):

* the wind state by V_old - V_new, the command deviations (and the delay states, which hold
  past commands) by theta_old - theta_new;
* the tower's static deflection F_a / c_t (the only plant state whose full-load equilibrium
  moves: the torques, the shaft twist and the rotor speed are those of rated power).

Every model shares the design point's state scaling, so the states mean the same throughout.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from hawt_turbine.linear import X_ND
from hawt_turbine.operating_point import (
    OperatingPointError,
    full_load_equilibrium,
    linearized_at,
    rated_wind,
)
from hawt_turbine.parameters import TurbineParameters, turbine_parameters
from hawt_turbine.rotor_table import RotorTableError, load_table

from hawt_fdi_kf.augmented import AugmentedModel, pieces_for

RATED_MARGIN = 0.2  # the grid starts this far above rated [m/s]: full load only


@dataclass(frozen=True)
class OperatingPoint:
    """One grid point: wind [m/s], steady pitch [rad], its model and the tower's static
    deflection in the model's (scaled) coordinates."""

    V: float
    theta: float
    model: Any  # what Schedule.build made of the linearization
    x_nd: float


class Schedule:
    """Models on a wind grid, built on first use by ``build(params)`` from the linearization at
    the grid point (an :class:`AugmentedModel` for the KF, a model bank for an IMM)."""

    def __init__(self, cfg: dict[str, Any], build: Callable[[TurbineParameters], Any]) -> None:
        em = cfg["estimator_model"]
        self.cfg, self.build = cfg, build
        self.params: TurbineParameters = turbine_parameters(cfg)
        self.table = load_table(cfg["turbine"]["aero_table"])
        self.step = em["schedule_step"]
        self.alpha = min(1.0, cfg["sample_time"] / em["schedule_time_constant"])
        try:
            self.V_min = rated_wind(self.params, self.table) + RATED_MARGIN
        except OperatingPointError:
            self.V_min = self.params.V_w
        V_hi = self.params.R_b * self.params.Omega_r / float(self.table.tsr[0])
        self.n = max(1, int(math.floor((V_hi - self.V_min) / self.step)))
        T = pieces_for(cfg).plant_c.T
        self._scale_nd = 1.0 / T[X_ND, X_ND]  # physical -> scaled for x_nd
        self._points: dict[int, OperatingPoint] = {}

    def index(self, V: float) -> int:
        """The grid point nearest to ``V`` (clamped to the grid)."""
        j = int(round((V - self.V_min) / self.step))
        return min(max(j, 0), self.n)

    def point(self, j: int) -> OperatingPoint:
        """Grid point ``j`` (built and cached on first use). A wind with no full-load steady
        state on the table (the pitch beyond its grid) ends the grid below it."""
        j = min(j, self.n)
        pt = self._points.get(j)
        if pt is None:
            V = self.V_min + j * self.step
            try:
                s = full_load_equilibrium(self.params, self.table, V)
                p = linearized_at(self.params, s)
            except (OperatingPointError, RotorTableError):
                if j == 0:
                    raise
                self.n = j - 1
                return self.point(j - 1)
            pt = OperatingPoint(V, p.theta_p, self.build(p), s.F_a / p.c_t * self._scale_nd)
            self._points[j] = pt
        return pt


def delay_equilibrium(model: AugmentedModel, n_x: int = 8) -> np.ndarray:
    """The delay states' steady response to a unit command deviation (the Pade block's or the
    delay line's; they are not driven by the plant states): (I - A_dd)^-1 B_d, with the input
    column of the model (sigma_j B of a gain-bank mode; B of a sigma model, times sigma-hat)."""
    n = model.n_plant
    if n == n_x:
        return np.zeros(0)
    A_dd = model.A[n_x:n, n_x:n]
    B = model.Bu if model.has_sigma else model.B
    return np.linalg.solve(np.eye(n - n_x) - A_dd, B[n_x:n, 0])


class ScheduledState:
    """The operating point an estimator runs about, and the shift of its state when it moves."""

    def __init__(self, schedule: Schedule, V0: float) -> None:
        self.schedule = schedule
        self.j = schedule.index(V0)
        self.current = schedule.point(self.j)
        self.V_s = V0
        self.samples = 0
        self.switches = 0

    def reset(self, V0: float) -> OperatingPoint:
        """Back to the start (the running mean restarts)."""
        self.samples = 0
        self.V_s = V0
        self.j = self.schedule.index(V0)
        self.current = self.schedule.point(self.j)
        return self.current

    def observe(self, wind: float) -> OperatingPoint | None:
        """Low-pass the absolute wind estimate; the new grid point if V_s moved to one."""
        self.samples += 1
        a = max(self.schedule.alpha, 1.0 / self.samples)
        if wind == wind:
            self.V_s += a * (wind - self.V_s)
        j = self.schedule.index(self.V_s)
        if j == self.j:
            return None
        self.j, self.switches = j, self.switches + 1
        self.current = self.schedule.point(j)
        return self.current

def shift(
    x: np.ndarray, old: OperatingPoint, new: OperatingPoint, model: AugmentedModel, gain: float
) -> float:
    """Re-express the state deviations ``x`` of ``model`` (in place) about ``new`` (``gain``:
    sigma-hat for a sigma model, else 1); returns the command shift theta_old - theta_new to add
    to held command deviations."""
    du = old.theta - new.theta
    x[X_ND] += old.x_nd - new.x_nd
    eq = delay_equilibrium(model)
    x[8 : 8 + len(eq)] += eq * (du * gain)
    x[model.wind_index] += old.V - new.V
    return du
