"""hawt analyze: the closed loop of chapter 4, its poles and stability ranges (known answers)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hawt_analysis.closed_loop_analysis import (
    closed_loop,
    delay_margin,
    frequency_response,
    loop_parts,
    sigma_stable_range,
    spectral_radius,
)
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import closed_loop_matrix
from hawt_turbine.linear import aero_derivatives, build_pieces
from hawt_turbine.parameters import turbine_parameters


@pytest.fixture(scope="module")
def cfg():
    return load_scenario(None, [], 1)


@pytest.fixture(scope="module")
def parts(cfg):
    return loop_parts(cfg)


@pytest.mark.parametrize("sigma,delay", [(1.0, 0.2), (2 / 3, 0.3), (1 / 3, 0.4)])
def test_state_matrix_is_the_simulators_closed_loop(cfg, parts, sigma, delay):
    p = build_pieces(turbine_parameters(cfg), 0.1, 0.2)
    c = cfg["controller"]
    A = closed_loop_matrix(p, c["K_PD"], c["tau_PD"], sigma, delay)
    assert np.allclose(closed_loop(parts, sigma, delay)["A"], A, rtol=0, atol=1e-12)


def test_frequency_response_is_the_loop_algebra_of_the_open_loop_pieces(cfg, parts):
    """T_{V->Omega} = G_w / (1 + sigma d G_th C) from the open-loop responses, independently."""
    sigma, delay = 2 / 3, 0.3
    p = build_pieces(turbine_parameters(cfg), 0.1, delay)
    w = np.logspace(-2, 1.4, 30)
    g = p.plant_d.frequency_response(w)
    d = p.delay_d.frequency_response(w)[:, 0, 0]
    z = np.exp(1j * w * 0.1)
    pi = parts.pi
    C = pi.D + pi.C * pi.B / (z - pi.A)
    loop = 1.0 + sigma * d * g[:, 0, 1] * C
    h = frequency_response(closed_loop(parts, sigma, delay), w)
    assert np.allclose(h[:, 0], g[:, 0, 0] / loop, rtol=1e-8)
    assert np.allclose(h[:, 1], -sigma * C * g[:, 0, 0] / loop, rtol=1e-8)


def test_integral_action_rejects_constant_wind_and_pitch_balances_it(cfg, parts):
    """At DC the rotor speed does not move and the pitch cancels the wind torque, any sigma."""
    a = aero_derivatives(turbine_parameters(cfg))
    for sigma, delay in [(1.0, 0.2), (1 / 3, 0.2), (1.0, 0.4)]:
        h0 = frequency_response(closed_loop(parts, sigma, delay), np.array([0.0]))[0]
        assert abs(h0[0]) < 1e-9
        assert h0[1].real == pytest.approx(-a.Ta_V / a.Ta_theta, rel=1e-6)


def test_stable_range_contains_the_thesis_faults_with_an_eigenvalue_on_the_circle(parts):
    low, high = sigma_stable_range(parts, 0.2)
    assert low < 1 / 3 < 2 / 3 < 1.0 < high
    for b in (low, high):
        assert spectral_radius(parts, b, 0.2) == pytest.approx(1.0, abs=1e-9)
        assert spectral_radius(parts, b * 1.01 if b == high else b * 0.99, 0.2) > 1.0
        assert spectral_radius(parts, b * 0.99 if b == high else b * 1.01, 0.2) < 1.0


def test_delay_margin_is_on_the_unit_circle_and_above_the_thesis_delays(parts):
    T = delay_margin(parts, 1.0)
    assert T > 0.4
    assert spectral_radius(parts, 1.0, T) == pytest.approx(1.0, abs=1e-9)
    assert spectral_radius(parts, 1.0, T * 1.02) > 1.0
    assert all(spectral_radius(parts, 1.0, d) < 1.0 for d in (0.1, 0.2, 0.3, 0.4))


def test_bad_delay_is_refused(parts):
    from hawt_analysis.closed_loop_analysis import AnalysisError

    with pytest.raises(AnalysisError, match="delay"):
        closed_loop(parts, 1.0, 0.0)


@pytest.mark.slow
def test_cli_json_and_figures(tmp_path, capsys):
    from hawt_bringup.cli import main

    assert main(["analyze", "--json", "--out", str(tmp_path)]) == 0
    res = json.loads(capsys.readouterr().out)
    low, high = res["sigma_stable_range"]
    assert low < 1 / 3 and high > 1 and res["delay_margin_s"] > 0.4
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        f"fig4_{i}.png" for i in (3, 4, 5, 7, 8, 9)
    ]


def test_the_thesis_statements_on_figures_4_3_and_4_7(parts):
    """4.3: at low frequencies |dV_w -> dOmega_r| rises as sigma falls; 4.7: a longer delay
    raises it below 5 rad/s and lowers it above."""

    def gain(sigma, delay, w):
        return abs(frequency_response(closed_loop(parts, sigma, delay), np.array([w]))[0, 0])

    assert gain(1.0, 0.2, 0.1) < gain(2 / 3, 0.2, 0.1) < gain(1 / 3, 0.2, 0.1)
    assert gain(1.0, 0.2, 1.0) < gain(1.0, 0.3, 1.0) < gain(1.0, 0.4, 1.0)
    assert gain(1.0, 0.2, 8.0) > gain(1.0, 0.3, 8.0) > gain(1.0, 0.4, 8.0)


@pytest.mark.slow
def test_figure_experiments_render_beside_the_thesis(tmp_path):
    from hawt_thesis.experiment_report import write_markdown
    from hawt_thesis.thesis_figures import run_figure_experiment

    res = {
        n: run_figure_experiment(n, 1, tmp_path)
        for n in ("fig5.2-closed-loop-identification", "fig4.3-4.9-closed-loop-analysis")
    }
    assert (
        res["fig5.2-closed-loop-identification"]["per_seed"][0]["verdict_inverse_controller"] == 1
    )
    text = write_markdown(res, tmp_path / "r.md").read_text()
    assert "fig5_2.png" in text and "fig4_3.png" in text
    assert (tmp_path / "fig5_2_bode.png").exists() and (tmp_path / "fig4_9.png").exists()
