"""The wind, noise and plant envelope of the simulator (issue 10, part 1).

Spectra (Kaimal, von Karman), IEC 61400-1 extreme operating gusts, mean-wind steps and ramps,
the plant-only noise scale and parameter errors (the estimators keep the nominal model and R),
and the refusal of out-of-range values and of CSV wind with gaps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_bringup.preflight import PreflightError, preflight
from hawt_common.config import ConfigError, load_scenario
from hawt_controller.stability import unstable_cases
from hawt_fdi_common.run import make_estimator
from hawt_fdi_kf.augmented import pieces_for, r_smn
from hawt_plant_sim.gusts import EOG_PERIOD, eog_magnitude, eog_shape
from hawt_plant_sim.plant import PlantCore
from hawt_plant_sim.plant_error import plant_parameters
from hawt_plant_sim.wind import WindError, csv_wind, synthetic_wind, wind_series
from hawt_turbine.linear import build_pieces, modes
from hawt_turbine.parameters import turbine_parameters

TS = 0.1
N_LONG = 2**18  # 7.3 h at 0.1 s: frequency resolution 3.8e-5 Hz


def _turbulence(spectrum: str, ti: float = 0.1) -> np.ndarray:
    """A long point-turbulence realisation (no rotor averaging, no 3p/6p) minus its mean."""
    w = load_scenario(
        None,
        [
            f"wind.spectrum={spectrum}",
            f"wind.turbulence_intensity={ti}",
            "wind.rotor_averaging=0",
            "wind.p3_fraction=0",
            "wind.p6_fraction=0",
        ],
    )["wind"]
    return synthetic_wind(N_LONG, TS, w, 7, 64.5, 1.162) - w["mean"]


def _periodogram(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD estimate [(m/s)^2/Hz] of a real series at TS."""
    X = np.fft.rfft(v)
    f = np.arange(len(X)) / (len(v) * TS)
    return f, 2.0 * TS / len(v) * np.abs(X) ** 2


@pytest.mark.parametrize("spectrum", ["kaimal", "von_karman"])
@pytest.mark.parametrize("ti", [0.05, 0.2])
def test_realisation_has_the_configured_variance(spectrum, ti):
    v = _turbulence(spectrum, ti)
    sigma = ti * 14.53
    # the spectrum above Nyquist (5 Hz) and below 1/(n Ts) is not represented: ~1.5 % for Kaimal
    assert np.var(v) == pytest.approx(sigma**2, rel=0.03)


def test_von_karman_and_kaimal_differ_as_the_formulas_say():
    f, Sk = _periodogram(_turbulence("kaimal"))
    _, Sv = _periodogram(_turbulence("von_karman"))
    sigma, V, Lk = 1.453, 14.53, 340.2
    Lv = 3.5 / 8.1 * Lk
    low = (f > 0) & (f < 1.5e-4)
    # low-frequency plateaus: S(0) = 4 sigma^2 L / V with each spectrum's own length
    assert np.mean(Sk[low]) == pytest.approx(4 * sigma**2 * Lk / V, rel=0.05)
    assert np.mean(Sv[low]) == pytest.approx(4 * sigma**2 * Lv / V, rel=0.05)
    # inertial subrange: both fall as f^(-5/3) and (with L = 3.5/8.1 L_k) at the same level
    hi = (f > 1.0) & (f < 4.0)
    for S in (Sk, Sv):
        slope = np.polyfit(np.log(f[hi]), np.log(S[hi]), 1)[0]
        assert slope == pytest.approx(-5.0 / 3.0, abs=0.03)
    assert np.mean(Sv[hi]) / np.mean(Sk[hi]) == pytest.approx(1.0, abs=0.02)
    # in between, the von Karman spectrum carries more variance: near 0.02 Hz the ratio of the
    # formulas peaks at 1.29 (Kaimal (1 + 6 f L_k/V)^(-5/3) vs (1 + 70.8 (f L/V)^2)^(-5/6))
    mid = (f > 0.018) & (f < 0.022)
    ratio = np.mean(Sv[mid]) / np.mean(Sk[mid])
    x = 0.02
    expect = (Lv * (1 + 70.8 * (x * Lv / V) ** 2) ** (-5 / 6)) / (
        Lk * (1 + 6 * x * Lk / V) ** (-5 / 3)
    )
    assert expect > 1.25 and ratio == pytest.approx(expect, rel=0.03)


def test_von_karman_keeps_rotor_averaging_and_the_blade_peaks():
    cfg = load_scenario(None, ["duration=3600", "wind.spectrum=von_karman"])
    f, S = _periodogram(wind_series(cfg) - 14.53)
    f3 = 3 * 1.162 / (2 * math.pi)
    near = np.abs(f - f3) < 0.02 * f3
    away = (np.abs(f - f3) > 0.2 * f3) & (np.abs(f - f3) < 0.4 * f3)
    assert np.mean(S[near]) > 20 * np.mean(S[away])  # the 3p peak is there
    # rotor averaging (tau = R / V = 4.4 s) removes variance: below sigma^2 (1 - 0.025)
    assert np.var(wind_series(cfg)) < 0.9 * (0.1 * 14.53) ** 2


def test_eog_magnitude_and_shape_follow_iec_61400_1():
    # class IB, V_hub 14.53 m/s, D = 129 m, z_hub = 95 m (Lambda_1 = 42 m):
    # sigma_1 = 0.14 (0.75 * 14.53 + 5.6) = 2.3097; 3.3 sigma_1 / (1 + 0.1 * 129 / 42) = 5.831
    assert eog_magnitude(14.53, 50.0, 0.14, 129.0, 95.0) == pytest.approx(5.831, abs=1e-3)
    # near the one-year extreme the first term wins: 1.35 (0.8 * 1.4 * 15 - 14.53) = 3.065
    assert eog_magnitude(14.53, 15.0, 0.14, 129.0, 95.0) == pytest.approx(3.0645, abs=1e-3)
    # a low hub: Lambda_1 = 0.7 z_hub
    assert eog_magnitude(10.0, 50.0, 0.16, 40.0, 30.0) == pytest.approx(
        3.3 * 0.16 * 13.1 / (1 + 0.1 * 40 / 21), abs=1e-9
    )
    t = np.linspace(-2.0, 14.0, 16001)
    dv = eog_shape(t, 4.0)
    assert EOG_PERIOD == 10.5
    assert dv[t < 0].max() == 0 and dv[t > 10.5].max() == 0  # zero outside [0, T]
    assert dv.max() == pytest.approx(0.74 * 4.0, rel=1e-6)  # + 0.74 V_gust ...
    assert t[np.argmax(dv)] == pytest.approx(10.5 / 2, abs=2e-3)  # ... at T / 2
    assert -dv.min() == pytest.approx(0.2681 * 4.0, rel=1e-3)  # the dips before and after
    assert dv[t < 10.5 / 3].max() <= 1e-12  # a dip first, as the standard's figure


def test_eog_events_and_the_eog_period_in_the_wind_series():
    base = ["duration=1800", "wind.turbulence_intensity=0"]
    cfg = load_scenario(None, [*base, "wind.events=[{kind: eog, start: 100}]"])
    v = wind_series(cfg)
    t = np.arange(len(v)) * TS
    v_gust = 5.831
    assert v.max() == pytest.approx(14.53 + 0.74 * v_gust, rel=1e-3)
    assert 105.0 <= t[np.argmax(v)] <= 105.5
    assert np.all(v[(t < 100) | (t > 110.5)] == 14.53)
    cfg = load_scenario(None, [*base, "wind.events=[{kind: eog, start: 100, amplitude: 2.0}]"])
    assert wind_series(cfg).max() == pytest.approx(14.53 + 0.74 * 2.0, rel=1e-3)
    cfg = load_scenario(None, [*base, "wind.eog_period=300"])
    v = wind_series(cfg)
    peaks = t[(v > 14.53 + 0.7 * v_gust)]
    starts = sorted({round(float(p) / 300) * 300 for p in peaks})
    assert starts == [300, 600, 900, 1200, 1500]  # 1800 + 10.5 s would leave the run
    # a run too short for a whole gust has none (one campaign variant fits every run length)
    short = load_scenario(
        None, ["duration=305", "wind.turbulence_intensity=0", "wind.eog_period=300"]
    )
    assert np.all(wind_series(short) == 14.53)


def test_step_and_ramp():
    cfg = load_scenario(
        None,
        [
            "wind.turbulence_intensity=0",
            "wind.events=[{kind: step, start: 50, amplitude: 2}, "
            "{kind: ramp, start: 100, amplitude: -3, duration: 20}]",
        ],
    )
    v = wind_series(cfg)
    at = {s: v[int(round(s / TS))] for s in (49.9, 50.0, 99.9, 110.0, 120.0, 299.9)}
    assert at[49.9] == 14.53 and at[50.0] == pytest.approx(16.53)
    assert at[99.9] == pytest.approx(16.53) and at[110.0] == pytest.approx(15.03)
    assert at[120.0] == pytest.approx(13.53) and at[299.9] == pytest.approx(13.53)


def test_turbulence_is_unchanged_by_events():
    cfg = load_scenario(None, ["wind.events=[{kind: step, start: 50, amplitude: 2}]"])
    ref = wind_series(load_scenario(None))
    np.testing.assert_array_equal((wind_series(cfg) - ref)[:500], 0.0)
    np.testing.assert_allclose((wind_series(cfg) - ref)[500:], 2.0, atol=1e-12)


def _open_loop_noise(scale: float) -> np.ndarray:
    """Measured outputs of the plant held at the operating point (constant wind, trim pitch):
    pure measurement noise."""
    cfg = load_scenario(
        None, ["duration=2000", "wind.turbulence_intensity=0", f"noise.scale={scale}"]
    )
    plant = PlantCore(cfg)
    y = np.empty((plant.n_steps, 3))
    for k in range(plant.n_steps):
        om = plant.rotor_speed() - cfg["turbine"]["Omega_r"]
        y[k] = (om, *plant.complete(cfg["turbine"]["theta_p"]))
    return y


def test_noise_scale_scales_the_plant_noise_only():
    y1, y2 = _open_loop_noise(1.0), _open_loop_noise(2.0)
    s1, s2 = y1.std(axis=0), y2.std(axis=0)
    np.testing.assert_allclose(s2 / s1, 2.0, rtol=1e-9)  # same draws, twice the std
    np.testing.assert_allclose(s2, [0.012, 0.022, 0.022], rtol=0.03)
    assert np.all(_open_loop_noise(0.0) == 0.0)
    nominal = load_scenario(None)
    for scale in (0.5, 2.0):
        cfg = load_scenario(None, [f"noise.scale={scale}"])
        np.testing.assert_array_equal(r_smn(cfg, "mimo"), r_smn(nominal, "mimo"))
        np.testing.assert_array_equal(r_smn(cfg, "mimo"), np.diag([0.006**2, 0.011**2]))
        np.testing.assert_array_equal(
            make_estimator("kf", cfg).model.R, make_estimator("kf", nominal).model.R
        )
        for kind in ("imm_gain", "imm_delay"):
            for m, m0 in zip(
                make_estimator(kind, cfg).bank.models, make_estimator(kind, nominal).bank.models
            ):
                np.testing.assert_array_equal(m.R, m0.R)


def _markov_pitch_to_speed(pieces) -> float:
    """First Markov parameter C B of the discrete G0*, rotor speed from pitch [rad/s per rad]."""
    return float(pieces.plant_d.C[0] @ pieces.plant_d.B[:, 1])


def _mode_near(pieces, w: float) -> float:
    """Natural frequency [rad/s] of the continuous plant mode closest to ``w``."""
    return min((m.natural_frequency for m in modes(pieces.plant_c.A)), key=lambda x: abs(x - w))


@pytest.mark.parametrize(
    "field, measure, expect",
    [
        # (T_a)'_theta = dCq/dtheta q3 V^2 enters dOmega_r' / J_r: C B scales with it ...
        ("dCq_dtheta", _markov_pitch_to_speed, 1.1),
        # ... and with 1 / J_r
        ("J_r", _markov_pitch_to_speed, 1 / 1.1),
        # tower bending mode sqrt(c_t / m_t) = 2.02 rad/s
        ("c_t", lambda p: _mode_near(p, 2.02), math.sqrt(1.1)),
        # drive-train mode sqrt(c_d (J_r + J_g) / (J_r J_g)) = 11.2 rad/s
        ("c_d", lambda p: _mode_near(p, 11.2), math.sqrt(1.1)),
    ],
)
def test_plant_error_changes_the_plant_model_only(field, measure, expect):
    nominal = load_scenario(None)
    cfg = load_scenario(None, [f"plant_error.{field}=0.1"])
    p0 = build_pieces(turbine_parameters(nominal), 0.1, 0.2)
    plant = PlantCore(cfg)
    assert getattr(plant_parameters(cfg), field) == pytest.approx(
        1.1 * getattr(turbine_parameters(nominal), field)
    )
    assert measure(plant.pieces) / measure(p0) == pytest.approx(expect, rel=0.01)
    # the estimators keep the nominal model
    np.testing.assert_array_equal(pieces_for(cfg).series_d.A, p0.series_d.A)
    np.testing.assert_array_equal(
        make_estimator("kf", cfg).model.A, make_estimator("kf", nominal).model.A
    )
    for m, m0 in zip(
        make_estimator("imm_gain", cfg).bank.models, make_estimator("imm_gain", nominal).bank.models
    ):
        np.testing.assert_array_equal(m.A, m0.A)
    # and the simulated run differs from the nominal one
    short = ["duration=30"]
    from hawt_controller.closed_loop import simulate

    a = simulate(load_scenario(None, short))["rotor_speed"]
    b = simulate(load_scenario(None, [*short, f"plant_error.{field}=0.1"]))["rotor_speed"]
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("field", ["dCq_dtheta", "c_t", "J_r", "c_d"])
@pytest.mark.parametrize("error", [-0.1, 0.1])
def test_closed_loop_stays_stable_with_10_percent_plant_errors(field, error):
    cfg = load_scenario("ros2_ws/config/default.yaml", [f"plant_error.{field}={error}"])
    assert unstable_cases(cfg) == []
    preflight(cfg)


def test_stability_check_uses_the_plant_parameters():
    # a high PI gain that destabilises the nominal loop (radius 1.0018) but not a plant whose
    # dCq/dtheta is 50 % larger (0.9999): the check must see the loop that runs
    over = ["faults.gain.kind=none", "controller.K_PD=-0.3"]
    nominal_bad = bool(unstable_cases(load_scenario(None, over)))
    perturbed_bad = bool(unstable_cases(load_scenario(None, [*over, "plant_error.dCq_dtheta=0.5"])))
    assert nominal_bad and not perturbed_bad


@pytest.mark.parametrize(
    "override, field",
    [
        ("wind.turbulence_intensity=0.6", "wind.turbulence_intensity"),
        ("wind.rotor_averaging=2.5", "wind.rotor_averaging"),
        ("wind.p3_fraction=0.6", "wind.p3_fraction"),
        ("wind.p6_fraction=0.6", "wind.p6_fraction"),
        ("wind.spectrum=vonkarman", "wind.spectrum"),
        ("wind.length_scale=0", "wind.length_scale"),
        ("wind.csv_max_gap=0", "wind.csv_max_gap"),
        ("noise.scale=10.5", "noise.scale"),
        ("noise.scale=-1", "noise.scale"),
        ("plant_error.J_r=0.6", "plant_error.J_r"),
        ("plant_error.c_t=-0.51", "plant_error.c_t"),
        ("plant_error.k_t=0.1", "plant_error.k_t"),
        ("wind.eog_period=5", "wind.eog_period"),
        ("wind.events={kind: eog}", "wind.events"),
        ("wind.events=[{kind: gust, start: 1}]", r"wind.events\[0\].kind"),
        ("wind.events=[{kind: eog}]", r"wind.events\[0\].start"),
        ("wind.events=[{kind: eog, start: 300}]", r"wind.events\[0\].start"),
        ("wind.events=[{kind: eog, start: 295}]", r"wind.events\[0\].duration"),
        ("wind.events=[{kind: eog, start: 1, amplitude: -1}]", r"wind.events\[0\].amplitude"),
        ("wind.events=[{kind: step, start: 1}]", r"wind.events\[0\].amplitude"),
        ("wind.events=[{kind: step, start: 1, amplitude: .inf}]", r"wind.events\[0\].amplitude"),
        ("wind.events=[{kind: ramp, start: 1, amplitude: 1}]", r"wind.events\[0\].duration"),
        (
            "wind.events=[{kind: ramp, start: 1, amplitude: 1, duration: 1, at: 2}]",
            r"wind.events\[0\].at",
        ),
        ("wind.events=[{kind: step, start: 1, amplitude: -15}]", "wind.events"),
        ("wind.events=[7]", r"wind.events\[0\]"),
    ],
)
def test_out_of_range_envelope_values_are_refused(override, field):
    with pytest.raises(
        ConfigError, match=field.replace(".", r"\.") if "\\" not in field else field
    ):
        load_scenario(None, [override])


def test_blade_peak_shares_are_refused_together():
    load_scenario(None, ["wind.p3_fraction=0.4", "wind.p6_fraction=0.1"])
    with pytest.raises(ConfigError, match=r"wind\.p6_fraction: expected p3_fraction \+ p6"):
        load_scenario(None, ["wind.p3_fraction=0.4", "wind.p6_fraction=0.11"])


def _gappy_csv(tmp_path):
    p = tmp_path / "gappy.csv"
    t = np.r_[np.arange(0.0, 10.01, 0.5), np.arange(12.5, 30.01, 0.5)]
    np.savetxt(p, np.c_[t, np.full_like(t, 14.0)], delimiter=",", header="time,wind_speed")
    return p


def test_csv_wind_with_a_gap_is_refused_naming_file_gap_and_time(tmp_path):
    p = _gappy_csv(tmp_path)
    with pytest.raises(
        WindError, match=r"gappy\.csv.*csv_max_gap \(1 s\).*gap of 2\.5 s after t = 10 s"
    ):
        csv_wind(p, 300, 0.1)
    over = ["duration=30", "wind.source=csv", f"wind.csv={p}"]
    with pytest.raises(PreflightError, match=r"wind\.csv: .*gap of 2\.5 s"):
        preflight(load_scenario(None, over))
    cfg = load_scenario(None, [*over, "wind.csv_max_gap=3"])  # a coarser file is allowed
    preflight(cfg)
    assert np.all(wind_series(cfg) == 14.0)
    with pytest.raises(WindError, match="gap"):
        wind_series(load_scenario(None, over))
