"""The sensors a real turbine has (issue 21): the generator speed on the slow shaft and the
measured blade pitch, and the sensor faults between the plant and whoever reads it (the
controller included)."""

from __future__ import annotations

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.run import make_estimator, run_estimator
from hypothesis import given, settings
from hypothesis import strategies as st

QUIET = ["noise.enabled=false", "faults.gain.kind=none"]
NONLINEAR = ["plant.model=nonlinear", "controller.pitch_min=0"]


@pytest.mark.parametrize("plant", [[], NONLINEAR], ids=["linear", "nonlinear"])
def test_generator_speed_is_the_rotor_speed_less_the_shaft_twist_rate(plant):
    run = simulate(load_scenario(None, [*QUIET, *plant, "duration=200"]))
    om_r, om_g = run["rotor_speed"], run["generator_speed"]
    # (3.27): the shaft's twist rate is a derivative, so its mean over a run is ~ 0
    assert abs(float(np.mean(om_g - om_r))) < 1e-4
    # and the drive train does twist: the two speeds are not one signal
    assert np.std(om_g - om_r) > 1e-5


def test_linear_and_nonlinear_plants_agree_on_the_generator_speed():
    sets = [*QUIET, "wind.turbulence_intensity=0.01", "duration=300"]
    nl = simulate(load_scenario(None, [*sets, *NONLINEAR]))
    li = simulate(load_scenario(None, [*sets, "controller.pitch_min=0"]))
    d = nl["generator_speed"] - li["generator_speed"]
    dev = li["generator_speed"] - li["generator_speed"].mean()
    assert np.sqrt(np.mean(d**2)) < 0.05 * np.sqrt(np.mean(dev**2))


@pytest.mark.parametrize(
    ("actuator", "lag"), [("pade", 0), ("transport", 2)], ids=["pade", "transport"]
)
def test_pitch_sensor_reads_the_pitch_at_the_sample_instant(actuator, lag):
    run = simulate(load_scenario(None, [*QUIET, f"actuator.model={actuator}", "duration=60"]))
    measured, applied = run["pitch_angle"], run["pitch_applied"]
    # pade: the injector's output is held over the sample; transport 0.2 s: the pitch at k Ts
    # is the injector's output of two samples before (it switches at the instant)
    np.testing.assert_allclose(measured[lag + 1 :], applied[1 : len(applied) - lag], atol=1e-12)


def test_new_sensor_noise_has_its_std_and_leaves_the_old_streams_alone():
    noisy = simulate(load_scenario(None, ["duration=300", "faults.gain.kind=none"]))
    quiet = simulate(load_scenario(None, ["duration=300", "faults.gain.kind=none",
                                          "noise.std_generator_speed=0",
                                          "noise.std_pitch_angle=0"]))  # fmt: skip
    for name in ("rotor_speed", "acc_nodding", "pitch_command"):
        np.testing.assert_array_equal(noisy[name], quiet[name])  # a stream of their own
    e_pitch = noisy["pitch_angle"] - quiet["pitch_angle"]
    e_gen = noisy["generator_speed"] - quiet["generator_speed"]
    assert np.std(e_pitch) == pytest.approx(0.0035, rel=0.05)
    assert np.std(e_gen) == pytest.approx(0.0063, rel=0.05)


def test_controller_regulates_what_a_faulty_speed_sensor_reads():
    # a rotor speed sensor reading 10 % high from 100 s: the PI holds the *reading* at the
    # reference, so the rotor really runs 1/1.1 slower, which the generator speed shows
    cfg = load_scenario(None, ["duration=400", "faults.gain.kind=none",
                               "wind.turbulence_intensity=0.02",
                               "faults.sensors.rotor_speed.kind=gain",
                               "faults.sensors.rotor_speed.value=1.1",
                               "faults.sensors.rotor_speed.start=100"])  # fmt: skip
    run = simulate(cfg)
    t, ref = run["time"], cfg["turbine"]["Omega_r"]
    late = t > 250
    assert float(np.mean(run["rotor_speed"][late])) == pytest.approx(ref, rel=0.01)
    assert float(np.mean(run["generator_speed"][late])) == pytest.approx(ref / 1.1, rel=0.01)
    early = (t > 30) & (t < 100)
    assert float(np.mean(run["generator_speed"][early])) == pytest.approx(ref, rel=0.01)


def test_offset_on_the_accelerometer_and_stuck_pitch_sensor():
    base = ["duration=200", "faults.gain.kind=none"]
    healthy = simulate(load_scenario(None, base))
    cfg = load_scenario(None, [*base, "faults.sensors.accelerometer.kind=offset",
                               "faults.sensors.accelerometer.value=0.05",
                               "faults.sensors.accelerometer.start=100",
                               "faults.sensors.pitch_angle.kind=stuck",
                               "faults.sensors.pitch_angle.start=120"])  # fmt: skip
    run = simulate(cfg)
    t = run["time"]
    # the accelerometer is not in the loop: the closed loop is unchanged, its reading offset
    np.testing.assert_array_equal(run["rotor_speed"], healthy["rotor_speed"])
    np.testing.assert_allclose(run["acc_nodding"][t >= 100] - healthy["acc_nodding"][t >= 100],
                               0.05, atol=1e-12)  # fmt: skip
    np.testing.assert_array_equal(run["acc_nodding"][t < 100], healthy["acc_nodding"][t < 100])
    stuck = run["pitch_angle"][t >= 120]
    assert np.all(stuck == stuck[0]) and stuck[0] == healthy["pitch_angle"][t >= 120][0]


def test_a_rotor_speed_dropout_is_refused_by_controller_and_estimator_not_a_crash():
    cfg = load_scenario(None, ["duration=200", "faults.gain.kind=none",
                               "faults.sensors.rotor_speed.kind=dropout",
                               "faults.sensors.rotor_speed.start=100",
                               "faults.sensors.rotor_speed.end=105"])  # fmt: skip
    run = simulate(cfg)
    t = run["time"]
    assert np.isnan(run["rotor_speed"][(t >= 100) & (t < 105)]).all()
    assert np.isfinite(run["pitch_command"]).all()  # the controller held its output
    assert run.counters["rejected"] == 50
    out = run_estimator(make_estimator("kf", cfg), run)
    assert np.isfinite(out.values).all()
    assert out.counters["missing_inputs"] == 50  # a NaN row is a missing one


SENSOR_FAULT = st.fixed_dictionaries(
    {
        "kind": st.sampled_from(["none", "offset", "gain", "stuck", "drift", "dropout"]),
        "start": st.floats(0.0, 40.0),
        "value": st.floats(0.05, 3.0),
        "ramp": st.floats(0.0, 10.0),
    }
)


@settings(max_examples=25, deadline=None)
@given(st.fixed_dictionaries({s: SENSOR_FAULT for s in
                              ("rotor_speed", "generator_speed", "accelerometer", "pitch_angle")}),
       st.sampled_from(["pade", "transport", "second_order"]))  # fmt: skip
def test_any_sensor_faults_run_the_loop_and_every_estimator_without_a_crash(faults, actuator):
    over = ["duration=40", "faults.gain.kind=none", f"actuator.model={actuator}"]
    for sensor, f in faults.items():
        over += [f"faults.sensors.{sensor}.{k}={v}" for k, v in f.items()]
    cfg = load_scenario(None, over)
    run = simulate(cfg)
    assert np.isfinite(run["pitch_command"]).all()  # the controller never passes a NaN on
    for kind in ("kf", "imm_gain"):
        out = run_estimator(make_estimator(kind, cfg), run)
        assert np.isfinite(out.values).all()
    out = run_estimator(make_estimator("diagnosis", cfg), run)
    assert np.isfinite(out.column("level")).all() and set(out.level) <= {0, 1, 2}
