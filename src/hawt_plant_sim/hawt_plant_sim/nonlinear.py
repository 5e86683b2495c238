"""The nonlinear turbine: the rows of :func:`hawt_turbine.linear.physical_plant` on absolute values.

State (absolute, the order of :data:`hawt_turbine.linear.STATE_NAMES_PHYSICAL`): tower nodding
and naying displacements and speeds, shaft distortion and its speed, rotor speed Omega_r and
generator torque T_e. Inputs: the rotor-effective wind V_w and the applied pitch theta.

* aerodynamics (3.2)-(3.3): T_a = 1/2 rho pi R^3 V^2 Cq(lambda, theta), F_a = 1/2 rho pi R^2 V^2
  Ct(lambda, theta) from the rotor table, at V = V_w - xd_nd and lambda = Omega_r^a R / V with
  Omega_r^a = Omega_r - xd_ny / L_t (3.29);
* drive train (3.25)-(3.26): J_r Omega_r' = T_a - c_d gamma - k_d gamma', and gamma'' =
  Omega_r' - Omega_g' with J_g Omega_g' = c_d gamma + k_d gamma' - T_e, Omega_g = Omega_r -
  gamma' (3.27);
* generator (3.15)-(3.16): tau_g T_e' = T_ref - T_e with the constant-power law
  T_ref = P_nom / Omega_g - dT. The constant dT = (P_nom - P_a) / Omega_r reconciles (3.16) with
  the thesis operating point, whose aerodynamic power P_a (:func:`hawt_turbine.operating_point
  .rated_power`, 5.70 MW) is 5.0 % below P_nom: the slope at Omega_r is (3.31)'s
  -P_nom / Omega_g^2 and the steady states are the solver's. Full load only: the partial-load
  law K_opt Omega^2 (figure 3.1) needs a region-2.5 speed controller this project does not
  model, so a scenario below rated is refused when it is loaded (:mod:`hawt_plant_sim.schema`);
* tower (3.23)-(3.24) with the nacelle torque (3.28): m_t xdd_nd = F_a - c_t x_nd - k_t xd_nd,
  m_t xdd_ny = -c_t x_ny - k_t xd_ny + 1.5 / L_t (J_g Omega_r' + T_e).

The table enters as the interpolating bicubic splines of :class:`hawt_turbine.rotor_table
.RotorTable` (their B-spline coefficients, evaluated by de Boor's recursion in a numba kernel),
so the plant and the solver see one surface. The pitch and wind are held over each sample (ZOH,
as the linear plant) and the state is integrated by classic RK4 at ``plant.substep`` (default
Ts/10 = 0.01 s). The fastest modes are the drive train (10.9 rad/s, damping 0.026) and the
generator servo (10.8 rad/s): |lambda h| = 0.11, far inside RK4's stability limit (2.8), with a
per-step amplitude error ~(lambda h)^6/144 = 1e-8.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from hawt_common.errors import HawtError
from hawt_turbine.operating_point import full_load_equilibrium, rated_power
from hawt_turbine.parameters import TurbineParameters
from hawt_turbine.rotor_table import RotorTable, load_table

from hawt_plant_sim.plant import PlantBase
from hawt_plant_sim.wind import initial_mean_wind

jit = numba.njit(cache=True)

# constants vector of the kernel
(R, Q2, Q3, LT, JR, JG, CD, KD, JSUM, MT, CT, KT, TAUG, PNOM, DT, LAM0, LAM1, TH0, TH1) = range(19)
N_CONST = 19
NX = 8
X_ND, XD_ND, X_NY, XD_NY, GAM, GAM_D, OM, TE = range(NX)


class NonlinearPlantError(HawtError, ValueError):
    """The nonlinear plant left its rotor table, or cannot be built from the scenario."""


@jit
def _span(t: np.ndarray, n: int, x: float) -> int:
    """Knot span i (3 <= i < n) with t[i] <= x < t[i+1] (x = t[n]: n - 1)."""
    lo, hi = 3, n
    if x >= t[n]:
        return n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if x < t[mid]:
            hi = mid
        else:
            lo = mid
    return lo


@jit
def _basis(t: np.ndarray, i: int, x: float, out: np.ndarray) -> None:
    """The 4 cubic B-splines nonzero at x (span i), de Boor-Cox recursion."""
    left = np.empty(4)
    right = np.empty(4)
    out[0] = 1.0
    for j in range(1, 4):
        left[j] = x - t[i + 1 - j]
        right[j] = t[i + j] - x
        saved = 0.0
        for r in range(j):
            tmp = out[r] / (right[r + 1] + left[j - r])
            out[r] = saved + right[r + 1] * tmp
            saved = left[j - r] * tmp
        out[j] = saved


@jit
def _cq_ct(
    lam: float, th: float, tx: np.ndarray, ty: np.ndarray, cq: np.ndarray, ct: np.ndarray
) -> tuple[float, float]:
    """Cq and Ct of the bicubic splines (shared knots tx in TSR, ty in pitch) at (lam, th)."""
    nx, ny = len(tx) - 4, len(ty) - 4
    ix, iy = _span(tx, nx, lam), _span(ty, ny, th)
    bx, by = np.empty(4), np.empty(4)
    _basis(tx, ix, lam, bx)
    _basis(ty, iy, th, by)
    q = 0.0
    f = 0.0
    for a in range(4):
        for b in range(4):
            w = bx[a] * by[b]
            q += w * cq[ix - 3 + a, iy - 3 + b]
            f += w * ct[ix - 3 + a, iy - 3 + b]
    return q, f


@jit
def _rhs(
    x: np.ndarray,
    V: float,
    th: float,
    k: np.ndarray,
    tx: np.ndarray,
    ty: np.ndarray,
    cq: np.ndarray,
    ct: np.ndarray,
    dx: np.ndarray,
) -> bool:
    """dx = f(x, V, theta) (module doc); False if (lambda, theta) leaves the table's grid."""
    v = V - x[XD_ND]
    lam = (x[OM] - x[XD_NY] / k[LT]) * k[R] / v if v > 0.0 else -1.0
    if not (k[LAM0] <= lam <= k[LAM1] and k[TH0] <= th <= k[TH1]):
        return False
    q, f = _cq_ct(lam, th, tx, ty, cq, ct)
    T_a = k[Q3] * v * v * q
    F_a = k[Q2] * v * v * f
    shaft = k[CD] * x[GAM] + k[KD] * x[GAM_D]
    om_dot = (T_a - shaft) / k[JR]
    om_g = x[OM] - x[GAM_D]
    dx[X_ND] = x[XD_ND]
    dx[XD_ND] = (F_a - k[CT] * x[X_ND] - k[KT] * x[XD_ND]) / k[MT]
    dx[X_NY] = x[XD_NY]
    nacelle = k[JG] * om_dot + x[TE]
    dx[XD_NY] = (-k[CT] * x[X_NY] - k[KT] * x[XD_NY] + 1.5 / k[LT] * nacelle) / k[MT]
    dx[GAM] = x[GAM_D]
    dx[GAM_D] = T_a / k[JR] - shaft * k[JSUM] + x[TE] / k[JG]
    dx[OM] = om_dot
    dx[TE] = (k[PNOM] / om_g - k[DT] - x[TE]) / k[TAUG]
    return True


@jit
def _advance(
    x: np.ndarray,
    V: float,
    th: float,
    h: float,
    n: int,
    k: np.ndarray,
    tx: np.ndarray,
    ty: np.ndarray,
    cq: np.ndarray,
    ct: np.ndarray,
) -> bool:
    """``n`` classic RK4 steps of ``h`` with V and theta held (in place); False: off the table."""
    kk = np.empty((4, NX))
    y = np.empty(NX)
    for _ in range(n):
        ok = _rhs(x, V, th, k, tx, ty, cq, ct, kk[0])
        for s, a in ((1, 0.5), (2, 0.5), (3, 1.0)):
            for i in range(NX):
                y[i] = x[i] + a * h * kk[s - 1, i]
            ok &= _rhs(y, V, th, k, tx, ty, cq, ct, kk[s])
        if not ok:
            return False
        for i in range(NX):
            x[i] += (h / 6.0) * (kk[0, i] + 2.0 * kk[1, i] + 2.0 * kk[2, i] + kk[3, i])
    return True


class NonlinearModel:
    """The right-hand side f(x, V, theta) of one turbine on one rotor table (module doc)."""

    def __init__(
        self, p: TurbineParameters, table: RotorTable, power: float | None = None
    ) -> None:
        self.params, self.table = p, table
        self.power = rated_power(p) if power is None else power
        tx, ty, cq = table.spline("cq").tck
        tx2, ty2, ct = table.spline("ct").tck
        if not (np.array_equal(tx, tx2) and np.array_equal(ty, ty2)):
            raise NonlinearPlantError("expected the Cq and Ct splines to share their knots")
        self.tx, self.ty = np.ascontiguousarray(tx), np.ascontiguousarray(ty)
        shape = (len(tx) - 4, len(ty) - 4)
        self.cq, self.ct = cq.reshape(shape).copy(), ct.reshape(shape).copy()
        k = np.empty(N_CONST)
        k[[R, LT, JR, JG, CD, KD, MT, CT, KT, TAUG, PNOM]] = (
            p.R_b, p.L_t, p.J_r, p.J_g, p.c_d, p.k_d, p.m_t, p.c_t, p.k_t, p.tau_g, p.P_nom
        )
        k[Q2] = 0.5 * p.rho * math.pi * p.R_b**2
        k[Q3] = k[Q2] * p.R_b
        k[JSUM] = (p.J_r + p.J_g) / (p.J_r * p.J_g)
        k[DT] = (p.P_nom - self.power) / p.Omega_r
        k[[LAM0, LAM1, TH0, TH1]] = table.tsr[0], table.tsr[-1], table.pitch[0], table.pitch[-1]
        self.k = k

    def rhs(self, x: np.ndarray, V: float, theta: float) -> np.ndarray:
        """dx/dt at state ``x`` (absolute), wind ``V`` [m/s] and pitch ``theta`` [rad]."""
        dx = np.empty(NX)
        if not _rhs(np.asarray(x, float), V, theta, self.k, *self._tables(), dx):
            self.refuse(x, V, theta)
        return dx

    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.tx, self.ty, self.cq, self.ct

    def advance(self, x: np.ndarray, V: float, theta: float, h: float, n: int) -> None:
        """``n`` RK4 steps of ``h`` [s] in place, V and theta held."""
        x0 = x.copy()
        if not _advance(x, V, theta, h, n, self.k, *self._tables()):
            self.refuse(x0, V, theta)

    def refuse(self, x: np.ndarray, V: float, theta: float) -> None:
        """Raise :class:`NonlinearPlantError` for a state off the rotor table's grid."""
        t, p = self.table, self.params
        lam = (x[OM] - x[XD_NY] / p.L_t) * p.R_b / (V - x[XD_ND])
        raise NonlinearPlantError(
            f"rotor table {t.name}: expected TSR in [{t.tsr[0]:g}, {t.tsr[-1]:g}] and pitch in "
            f"[{math.degrees(t.pitch[0]):g}, {math.degrees(t.pitch[-1]):g}] deg, found TSR "
            f"{lam:.3f} at pitch {math.degrees(theta):.3f} deg (wind {V:.2f} m/s, rotor "
            f"{x[OM]:.4f} rad/s): the plant does not extrapolate the table"
        )

    def equilibrium(self, V: float) -> tuple[np.ndarray, float]:
        """(steady state x, steady pitch [rad]) at the constant wind ``V`` [m/s]."""
        p = self.params
        s = full_load_equilibrium(p, self.table, V, self.power)
        x = np.zeros(NX)
        x[OM] = p.Omega_r
        x[TE] = p.P_nom / p.Omega_r - self.k[DT]
        x[GAM] = x[TE] / p.c_d
        x[X_ND] = s.F_a / p.c_t
        x[X_NY] = 1.5 * x[TE] / (p.L_t * p.c_t)
        return x, s.theta


def plant_table(cfg: dict[str, Any]) -> RotorTable:
    """The scenario's rotor table (``turbine.aero_table``)."""
    return load_table(cfg["turbine"]["aero_table"])


class NonlinearPlantCore(PlantBase):
    """The nonlinear plant with the interface of :class:`hawt_plant_sim.plant.PlantCore`:
    :meth:`rotor_speed`, then :meth:`complete` with the applied pitch of the same sample.

    It starts at the steady state of the initial mean wind (:func:`hawt_plant_sim.wind
    .initial_mean_wind`).
    """

    def __init__(self, cfg: dict[str, Any]) -> None:
        super().__init__(cfg)
        self.model = NonlinearModel(self.params, plant_table(cfg))
        self.x, self.theta0 = self.model.equilibrium(initial_mean_wind(cfg))
        self.n_sub = max(1, int(round(self.Ts / cfg["plant"]["substep"])))
        self.h = self.Ts / self.n_sub
        self._v = 0.0
        self._dx = np.empty(NX)

    def rotor_speed(self) -> float:
        """Measured absolute Omega_r(k) [rad/s]; draws the sample's measurement noise."""
        self._noise = self.rng.standard_normal(3) * self.noise_std
        self._v = float(self.wind[self.k])
        return float(self.x[OM] + self._noise[0])

    def complete(self, pitch_applied: float) -> tuple[float, float]:
        """Measured tower accelerations (nodding, naying) of sample k [m/s^2] with the applied
        pitch of sample k (feedthrough); advance to k+1 with the pitch held."""
        m, th = self.model, float(pitch_applied)
        if not _rhs(self.x, self._v, th, m.k, m.tx, m.ty, m.cq, m.ct, self._dx):
            m.refuse(self.x, self._v, th)
        nd = self._dx[XD_ND] + self._noise[1]
        ny = self._dx[XD_NY] + self._noise[2]
        m.advance(self.x, self._v, th, self.h, self.n_sub)
        self.k += 1
        return float(nd), float(ny)


def check_nonlinear(cfg: dict[str, Any]) -> None:
    """Refuse (``ConfigError``) a scenario the nonlinear plant cannot run: a rotor table that
    cannot be read, a mean wind below rated or beyond the table, a controller pitch range
    beyond the table, or a ``plant_error`` of the linear model's dCq/dtheta."""
    from hawt_common.scenario_yaml import ConfigError
    from hawt_turbine.operating_point import OperatingPointError, full_load_pitch, rated_wind
    from hawt_turbine.rotor_table import RotorTableError

    from hawt_plant_sim.plant_error import plant_parameters
    from hawt_plant_sim.wind import profile_points

    try:
        table = plant_table(cfg)
    except RotorTableError as exc:
        raise ConfigError(f"turbine.aero_table: {exc}") from None
    if (cfg.get("plant_error") or {}).get("dCq_dtheta", 0.0) != 0.0:
        raise ConfigError(
            "plant_error.dCq_dtheta: expected 0 with plant.model nonlinear (the rotor table "
            f"gives dCq/dtheta), found {cfg['plant_error']['dCq_dtheta']!r}"
        )
    lo = math.degrees(table.pitch[0])
    c = cfg.get("controller") or {}
    if c.get("pitch_min", lo) < table.pitch[0]:
        raise ConfigError(
            f"controller.pitch_min: expected >= {lo:g} deg ({table.pitch[0]:.5f} rad, the lowest "
            f"pitch of rotor table {table.name}) with plant.model nonlinear, found "
            f"{math.degrees(c['pitch_min']):g} deg"
        )
    w = cfg["wind"]
    _, values = profile_points(w)
    where = "wind.mean_profile" if len(values) else "wind.mean"
    winds = values if len(values) else np.array([w["mean"]])
    p = plant_parameters(cfg)
    rated = rated_wind(p, table)
    if winds.min() < rated:
        raise ConfigError(
            f"{where}: expected a mean wind at or above rated ({rated:.3f} m/s for rotor table "
            f"{table.name}) with plant.model nonlinear (full load only), found "
            f"{winds.min():g} m/s"
        )
    try:
        full_load_pitch(p, table, float(winds.max()))
    except OperatingPointError as exc:
        raise ConfigError(f"{where}: {exc}") from None
