"""The PI gain schedule (controller.gain_schedule, hawt_controller.pi): ROSCO's NREL 5-MW
schedule on the slow shaft, the KP/KI form equal to the fixed PI for constant gains, the empty
schedule the fixed PI bit for bit, and refusals."""

from __future__ import annotations

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_common.scenario_yaml import ConfigError
from hawt_controller.closed_loop import closed_loop_matrix, make_controller, simulate
from hawt_controller.pi import GainSchedule, PIController, PitchLimits, schedule_gains
from hawt_turbine.linear import build_pieces
from hawt_turbine.operating_point import linearized_parameters
from hawt_turbine.presets import gain_schedule, preset_parameters
from hawt_turbine.rotor_table import load_table

NREL = preset_parameters("nrel_5mw")
# DISCON.IN (NREL/ROSCO, Examples/Test_Cases/NREL-5MW): first and last points, high-speed shaft
ROSCO_FIRST = (0.056789, -0.019085, -0.008417)
ROSCO_LAST = (0.402050, -0.001775, -0.001917)


def test_rosco_schedule_on_the_slow_shaft():
    s = gain_schedule("nrel_5mw")
    assert len(s) == 30
    for got, (th, kp, ki) in ((s[0], ROSCO_FIRST), (s[-1], ROSCO_LAST)):
        assert got == pytest.approx([th, 97 * kp, 97 * ki], rel=1e-12)
    assert gain_schedule("thesis_6mw") == []


def test_interpolation_is_linear_and_held_beyond_the_ends():
    g = GainSchedule.from_points([[0.1, -1.0, -0.5], [0.3, -0.2, -0.1]])
    assert g.gains(0.2) == pytest.approx((-0.6, -0.3))
    assert g.gains(0.0) == (-1.0, -0.5) and g.gains(1.0) == (-0.2, -0.1)
    assert GainSchedule.from_points([]) is None


def test_preset_gains_are_the_schedules_at_the_design_pitch():
    cfg = load_scenario(None, ["turbine.preset=nrel_5mw"])
    c = cfg["controller"]
    k, tau = schedule_gains(c["gain_schedule"], cfg["turbine"]["theta_p"])
    assert (c["K_PD"], c["tau_PD"]) == pytest.approx((k, tau), rel=1e-12)
    # the thesis's form: K_PD = KI < 0, tau_PD = KP / KI > 0
    assert c["K_PD"] < 0 < c["tau_PD"]


def _drive(ctrl: PIController, n: int = 400) -> np.ndarray:
    """Commands for a rotor-speed error that excites both the gain and the limits."""
    t = np.arange(n) * 0.1
    omega = 1.2 + 0.08 * np.sin(0.3 * t) + 0.05 * (t > 20)
    return np.array([ctrl.step(w) for w in omega])


def test_constant_schedule_is_the_fixed_pi():
    """A one-point schedule (KP = K_PD tau_PD, KI = K_PD) is the state-space PI, limits and
    back-calculation included, to rounding."""
    K, tau = -0.3, 1.6
    lim = PitchLimits(0.0, 0.3, 0.05, 0.0, 2.5, 1.0)
    fixed = PIController(K, tau, 0.1, 1.2, 0.15, lim)
    sched = PIController(K, tau, 0.1, 1.2, 0.15, lim, GainSchedule.from_points([[0, K * tau, K]]))
    a, b = _drive(fixed), _drive(sched)
    assert fixed.saturated > 0 and fixed.rate_limited > 0
    assert (fixed.saturated, fixed.rate_limited) == (sched.saturated, sched.rate_limited)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)


def test_empty_schedule_is_bit_identical():
    base = ["duration=60", "faults.gain.kind=none"]
    a = simulate(load_scenario(None, base))
    b = simulate(load_scenario(None, [*base, "controller.gain_schedule=[]"]))
    for name in ("pitch_command", "rotor_speed", "acc_nodding"):
        assert np.array_equal(a[name], b[name]), name
    assert make_controller(load_scenario(None, base)).schedule is None


def _speed_mode(V: float, gains: tuple[float, float] | None = None) -> tuple[float, float]:
    """(natural frequency [rad/s], damping) of the rotor-speed loop's mode, the slowest
    complex pair of the linear closed loop (4.21) at the steady state of ``V``, with the
    schedule's gains there (or ``gains``)."""
    p = linearized_parameters(NREL, load_table("nrel_5mw"), V, power=NREL.P_nom)
    k, tau = gains or schedule_gains(gain_schedule("nrel_5mw"), p.theta_p)
    ev = np.linalg.eigvals(closed_loop_matrix(build_pieces(p), k, tau, 1.0, 0.2))
    assert np.abs(ev).max() < 1.0
    lam = np.log(ev.astype(complex)) / 0.1
    slow = min((v for v in lam if v.imag > 1e-6), key=abs)
    return abs(slow), -slow.real / abs(slow)


def test_schedule_holds_the_speed_loop_across_full_load():
    """ROSCO tunes the schedule for one speed-loop mode at every pitch: on this model it stays
    at 0.6-0.7 rad/s and damping 0.6 from 14 to 24 m/s; the 18 m/s gains held fixed leave it at
    damping 0.36 at 14 m/s and 0.88 at 24 m/s."""
    for V in (14.0, 18.0, 24.0):
        wn, zeta = _speed_mode(V)
        assert 0.55 < wn < 0.75 and 0.55 < zeta < 0.65, V
    c = load_scenario(None, ["turbine.preset=nrel_5mw"])["controller"]
    k18 = (c["K_PD"], c["tau_PD"])
    assert _speed_mode(14.0, k18)[1] < 0.45
    assert _speed_mode(24.0, k18)[1] > 0.8


def test_schema_refuses_bad_schedules():
    for bad in ("[[0.2,-1,-1],[0.1,-1,-1]]", "[[0.1,-1,0]]", "[[0.1,-1]]", "[[0.1,-1,.nan]]"):
        with pytest.raises(ConfigError, match="controller.gain_schedule: expected a list"):
            load_scenario(None, [f"controller.gain_schedule={bad}"])
