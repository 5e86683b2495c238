"""The nonlinear plant below and near rated (hawt_plant_sim.nonlinear's generator law): the
regions of the torque law, its continuity across the hand-over, the partial-load steady states
and turbulent closed-loop runs around rated."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_plant_sim.nonlinear import (
    KOPT,
    OM25,
    OMSYNC,
    OMT,
    Q3,
    R3HI,
    R3LO,
    SLOPE,
    NonlinearModel,
    NonlinearPlantError,
    TorqueLaw,
    plant_model_of,
)
from hawt_plant_sim.plant import make_plant, pitch_trim
from hawt_plant_sim.schema import PLANT
from hawt_turbine.operating_point import k_opt, partial_load_equilibrium, rated_power
from hawt_turbine.parameters import TurbineParameters
from hawt_turbine.rotor_table import load_table

P = TurbineParameters()
TABLE = load_table("thesis_6mw")
MODEL = NonlinearModel(P, TABLE)
T3_CONST = (P.P_nom - rated_power(P)) / P.Omega_r  # dT of the constant-power law
NL = ["plant.model=nonlinear", "controller.pitch_min=0"]
QUIET = [*NL, "noise.enabled=false", "wind.turbulence_intensity=0", "faults.gain.kind=none"]
HAND = math.radians(1.0)


def t3(om: float) -> float:
    return P.P_nom / om - T3_CONST


def test_defaults_are_the_schemas() -> None:
    law, fields = TorqueLaw(), PLANT.fields
    assert fields["torque_rated_speed"].default == law.rated_speed
    assert fields["torque_slip"].default == law.slip
    assert fields["torque_handover"].default == law.handover
    assert fields["torque_region3_floor"].default == law.region3_floor
    cfg = load_scenario(None, [*NL, "wind.mean=13"])
    assert TorqueLaw.from_config(cfg) == TorqueLaw(0.0)


def test_regions_at_fine_pitch() -> None:
    """K_opt Omega^2 up to Omega_t, the ramp to Omega_25 = 0.99 Omega_r meeting the rated torque
    there, constant power above; the ramp has the 10 % slip."""
    k = MODEL.k
    assert k[KOPT] == k_opt(P, TABLE)[0]
    assert k[OM25] == pytest.approx(0.99 * P.Omega_r, rel=1e-15)
    assert k[OM25] / k[OMSYNC] == pytest.approx(1.10, rel=1e-12)
    assert 0.9 * P.Omega_r < k[OMT] < k[OM25]
    for om in np.linspace(0.3, k[OMT], 7, endpoint=False):
        assert MODEL.torque_ref(om, 0.0) == pytest.approx(k[KOPT] * om**2, rel=1e-14)
    for om in np.linspace(k[OMT], k[OM25], 7, endpoint=False):
        assert MODEL.torque_ref(om, 0.0) == pytest.approx(k[SLOPE] * (om - k[OMSYNC]), rel=1e-14)
    for om in (k[OM25], P.Omega_r, 1.3):
        assert MODEL.torque_ref(om, 0.0) == t3(om)
    for om in (k[OMT], k[OM25]):  # the pieces join
        lo, hi = MODEL.torque_ref(om * (1 - 1e-12), 0.0), MODEL.torque_ref(om, 0.0)
        assert lo == pytest.approx(hi, rel=1e-9)


def test_full_load_law_is_constant_power() -> None:
    """Pitch off fine by the hand-over width (and speed above Omega_t): today's law, exactly."""
    for om in np.linspace(MODEL.k[OMT], 1.4, 25):
        for th in (HAND, 0.05, 0.136, 0.4):
            assert MODEL.torque_ref(om, th) == t3(om)


def test_torque_continuous_across_the_handover() -> None:
    """On a (speed, pitch) mesh over the hand-over region the largest step between neighbours
    shrinks with the mesh (no jump): 10x finer mesh, ~10x smaller steps."""

    def largest_step(n: int) -> float:
        om = np.linspace(0.95, 1.2, n)
        th = np.linspace(math.radians(-0.5), math.radians(2.0), n)
        T = np.array([[MODEL.torque_ref(w, t) for t in th] for w in om])
        return max(np.abs(np.diff(T, axis=0)).max(), np.abs(np.diff(T, axis=1)).max())

    coarse, fine = largest_step(60), largest_step(600)
    assert fine < 0.15 * coarse


@pytest.mark.parametrize("V", [4.0, 6.0, 8.0, 8.5])
def test_region_2_steady_state_is_the_solvers(V: float) -> None:
    x, th = MODEL.equilibrium(V)
    s = partial_load_equilibrium(P, TABLE, V)
    assert th == 0.0
    assert x[6] == s.Omega
    assert x[7] == pytest.approx(s.T_a, rel=1e-9)
    dx = MODEL.rhs(x, V, th)
    assert np.abs(dx[[1, 3, 5, 6, 7]]).max() < 1e-9


@pytest.mark.parametrize("V", [9.0, 10.0, 11.0, 12.0, 12.29])
def test_region_25_steady_state(V: float) -> None:
    """Between region 2 and rated the steady state lies on the ramp, at fine pitch."""
    x, th = MODEL.equilibrium(V)
    k = MODEL.k
    assert th == 0.0 and k[OMT] < x[6] < k[OM25]
    T_a = k[Q3] * V**2 * TABLE.value("cq", x[6] * P.R_b / V, 0.0)
    assert T_a == pytest.approx(k[SLOPE] * (x[6] - k[OMSYNC]), rel=1e-9)
    assert np.abs(MODEL.rhs(x, V, th)[[1, 3, 5, 6, 7]]).max() < 1e-9


@pytest.mark.parametrize(
    ("profile", "V"), [("[[0,7],[100,8]]", 8.0), ("[[0,11],[100,9.5]]", 9.5)]
)
def test_closed_loop_settles_below_rated(profile: str, V: float) -> None:
    """A ramp of the mean wind below rated: the loop settles at the plant's steady state of the
    final wind (region 2: the solver's partial-load equilibrium), the pitch at fine."""
    cfg = load_scenario(None, [*QUIET, "duration=600", f"wind.mean_profile={profile}"])
    assert pitch_trim(cfg) == 0.0
    run = simulate(cfg)
    om = MODEL.equilibrium(V)[0][6]
    if V <= 8.5:
        assert om == partial_load_equilibrium(P, TABLE, V).Omega
    assert np.abs(run["rotor_speed"][-1000:] - om).max() < 1e-4
    assert np.abs(run["pitch_applied"][-3000:]).max() < 1e-12


def test_held_pitch_off_fine_does_not_stall() -> None:
    """A pitch stuck above the hand-over (as a gain fault leaves it) at a wind below rated:
    the speed factor hands the torque to the lower law, the rotor settles instead of braking
    to a stall under constant power."""
    plant = make_plant(load_scenario(None, [*QUIET, "duration=300", "wind.mean=11"]))
    om = np.empty(3000)
    for i in range(len(om)):
        om[i] = plant.rotor_speed()
        plant.complete(math.radians(2.0))
    assert np.ptp(om[-500:]) < 1e-4
    assert MODEL.k[R3LO] < om[-1] < MODEL.k[R3HI]


def _turbulent(V: float, ti: str | None, table: str = "thesis_6mw") -> dict[str, np.ndarray]:
    sets = [*NL, "duration=900", f"wind.mean={V}", f"turbine.aero_table={table}"]
    run = simulate(load_scenario(None, sets + ([f"wind.turbulence_intensity={ti}"] * bool(ti))))
    return {k: run[k] for k in ("rotor_speed", "wind_speed", "pitch_applied", "pitch_command")}


@pytest.mark.parametrize("ti", ["0.08", None])
@pytest.mark.parametrize(
    ("V", "table", "low"), [(12.0, "thesis_6mw", 0.78), (13.0, "thesis_6mw", 0.78),
                            (10.0, "nrel_5mw", 0.75)]
)
def test_turbulent_runs_near_rated(V: float, ti: str | None, table: str, low: float) -> None:
    """900 s turbulent runs (the default gain fault included) stay on the rotor table and keep
    the rotor speed below 1.2 x rated (measured <= 1.18) and above ``low`` x rated: near rated
    (12, 13 m/s) above region 3's speed floor (0.80 to 0.85, measured >= 0.81), at 10 m/s the
    region-2 speed of the lulls (measured >= 0.85); the thesis table at 10 m/s:
    test_thesis_table_ends_at_lambda_opt."""
    r = _turbulent(V, ti, table)
    t = load_table(table)
    lam = r["rotor_speed"] * P.R_b / r["wind_speed"]
    assert t.tsr[0] < lam.min() and lam.max() < t.tsr[-1]
    om = r["rotor_speed"] / P.Omega_r
    assert low < om.min() and om.max() < 1.2, (om.min(), om.max())


@pytest.mark.xfail(raises=NonlinearPlantError, strict=True, reason="thesis table ends at TSR 8")
def test_thesis_table_ends_at_lambda_opt() -> None:
    """lambda_opt of the thesis table is its largest TSR (8): a lull at 10 m/s mean that takes
    the rotor into region 2 overshoots lambda_opt and leaves the table (the nrel_5mw table runs
    the same wind, test_turbulent_runs_near_rated)."""
    assert k_opt(P, TABLE)[2] == pytest.approx(TABLE.tsr[-1], abs=1e-3)
    _turbulent(10.0, "0.08")


def test_fine_limit_fraction_at_13() -> None:
    """13 m/s, 8 % turbulence, no fault: the pitch sits at its fine limit a few % of the time
    (measured 1.5 %, seeds 0-5: 1.4-2.6 %; an independent simulator: 3-8 %), and while it does
    the rotor runs on the lower law, above region 3's speed floor."""
    sets = [*NL, "duration=900", "wind.mean=13", "wind.turbulence_intensity=0.08"]
    run = simulate(load_scenario(None, [*sets, "faults.gain.kind=none"]))
    at_fine = run["pitch_applied"] <= 1e-9
    assert 0.005 < at_fine.mean() < 0.1
    assert run["rotor_speed"][at_fine].min() > MODEL.k[R3LO]


def test_loads_from_cut_in_to_rated() -> None:
    for V in (3.0, 8.0, 10.0, 12.0):
        cfg = load_scenario(None, [*NL, f"wind.mean={V}"])
        assert pitch_trim(cfg) == 0.0
        assert plant_model_of(cfg).equilibrium(V)[1] == 0.0
    cfg = load_scenario(None, [*NL, "wind.mean=13", "controller.pitch_min=-0.05"])
    assert make_plant(cfg).model.law.fine_pitch == -0.05
