"""PI pitch controller: limits, anti-windup and held commands for absurd measurements."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import make_controller, simulate
from hawt_controller.injector import FaultInjector
from hawt_controller.pi import PIController, PitchLimits
from hawt_plant_sim.plant import PlantCore
from hypothesis import given
from hypothesis import strategies as st

CFG = load_scenario(None)
C, TB = CFG["controller"], CFG["turbine"]
WIDE = [
    "controller.pitch_min=-100",
    "controller.pitch_max=100",
    "controller.pitch_rate_max=1e9",
    "controller.rotor_speed_min=-1e9",
    "controller.rotor_speed_max=1e9",
]


def pi(limits: PitchLimits | None = None) -> PIController:
    return PIController(C["K_PD"], C["tau_PD"], 0.1, TB["Omega_r"], TB["theta_p"], limits)


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["faults.gain.kind=none"],
        ["faults.gain.kind=none", "faults.delay.kind=abrupt", "faults.delay.value=0.4"],
        ["faults.gain.value=0.3333333333333333"],  # the command reaches -15 deg
    ],
)
def test_default_limits_leave_the_thesis_loop_unchanged(overrides):
    limited = simulate(load_scenario(None, overrides, seed=4))
    free = simulate(load_scenario(None, overrides + WIDE, seed=4))
    for name in ("pitch_command", "pitch_applied", "rotor_speed"):
        np.testing.assert_array_equal(limited[name], free[name])
    assert limited.counters == {"rejected": 0, "saturated": 0, "rate_limited": 0}


@pytest.mark.parametrize("omega", [-1.0, 1e3, 1e6, 1e308, math.inf, -math.inf, math.nan])
def test_absurd_rotor_speed_holds_the_last_command(omega):
    ctrl = make_controller(CFG)
    for w in (1.20, 1.15, 1.18):
        last = ctrl.step(w)
    x = ctrl.x
    assert ctrl.step(omega) == last and ctrl.x == x and ctrl.rejected == 1
    assert ctrl.step(1.18) != last  # and the loop goes on


def test_burst_of_1e308_leaves_command_and_plant_finite():
    """The probe: 20 rotor speeds of 1e308 reach the controller in a closed loop."""
    cfg = load_scenario(None, ["duration=60"])
    plant, ctrl, inj = PlantCore(cfg), make_controller(cfg), FaultInjector.from_config(cfg)
    cmds, speeds = [], []
    for k in range(plant.n_steps):
        omega = plant.rotor_speed()
        speeds.append(omega)
        cmds.append(ctrl.step(1e308 if 200 <= k < 220 else omega))
        plant.complete(inj.step(k, cmds[-1]))
    cmds, speeds = np.array(cmds), np.array(speeds)
    assert np.all(np.isfinite(cmds)) and np.all(np.isfinite(speeds))
    assert ctrl.rejected == 20 and np.all(cmds[200:220] == cmds[199])
    # the rotor stays within the fault-free band (+-15 % of rated) during and after the burst
    assert np.max(np.abs(speeds / TB["Omega_r"] - 1.0)) < 0.15


def test_angle_limit_with_anti_windup_leaves_saturation_quickly():
    lim = PitchLimits(0.0, 0.3, math.inf, 0.0, 2.5, 1.0)
    ctrl, nowind = pi(lim), pi(PitchLimits(0.0, 0.3, math.inf, 0.0, 2.5, 1e12))
    for c in (ctrl, nowind):
        for _ in range(300):  # 30 s of overspeed: the command saturates at pitch_max
            assert c.step(1.5) <= 0.3
        assert c.last == 0.3 and c.saturated > 250
    # the integrator of the limited controller tracks the limit; the other one wound up
    assert abs(-ctrl.m.C * ctrl.x) < abs(-nowind.m.C * nowind.x) / 5
    # back at the reference speed, the anti-windup controller leaves the limit, the other does not
    leave = [next(k for k in range(600) if c.step(TB["Omega_r"] - 0.05) < 0.3) for c in (ctrl,)]
    assert leave[0] < 20
    assert all(nowind.step(TB["Omega_r"] - 0.05) == 0.3 for _ in range(100))


def test_rate_limit_bounds_every_step():
    ctrl = pi(PitchLimits(-0.1, 1.5, 0.2, 0.0, 2.5, 1.0))
    cmds = [ctrl.step(w) for w in [1.162] * 5 + [2.4] * 50 + [0.5] * 50]
    assert np.max(np.abs(np.diff([TB["theta_p"], *cmds]))) <= 0.2 * 0.1 + 1e-15
    assert ctrl.rate_limited > 0


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=200))
def test_any_measurement_sequence_gives_a_bounded_rate_limited_command(speeds):
    c = CFG["controller"]
    ctrl = make_controller(CFG)
    prev = TB["theta_p"]
    for w in speeds:
        th = ctrl.step(w)
        assert math.isfinite(th) and c["pitch_min"] <= th <= c["pitch_max"]
        assert abs(th - prev) <= c["pitch_rate_max"] * CFG["sample_time"] * (1 + 1e-12)
        assert math.isfinite(ctrl.x)
        prev = th


@pytest.mark.parametrize("cmd", [1e308, -1e308, math.nan, math.inf, 3.0, -1.0])
def test_injector_holds_an_implausible_command(cmd):
    inj = FaultInjector.from_config(load_scenario(None, ["faults.gain.start=0"]))
    for k, th in enumerate((0.14, 0.15, 0.16)):
        inj.step(k, th)
    ref = FaultInjector.from_config(load_scenario(None, ["faults.gain.start=0"]))
    for k, th in enumerate((0.14, 0.15, 0.16, 0.16)):
        expected = ref.step(k, th)
    assert inj.step(3, cmd) == expected and inj.rejected == 1  # as if the last one came again
    assert math.isfinite(inj.step(4, 0.15)) and inj.rejected == 1
