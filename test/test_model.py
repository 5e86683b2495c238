"""Physics of the linear model: modes, Pade delay, scaling, discretization, closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import closed_loop_matrix, simulate
from hawt_turbine.linear import (
    TurbineParameters,
    aero_derivatives,
    build_pieces,
    delay_model,
    discretize,
    modes,
    physical_plant,
    plant_model,
    series_with_delay,
)

P = TurbineParameters()


def test_operating_point_is_self_consistent():
    q3 = 0.5 * P.rho * math.pi * P.R_b**3
    assert P.Cq * q3 * P.V_w**2 == pytest.approx(5.346e6, rel=0.1)  # T_a printed in 3.4
    assert P.Ct * q3 / P.R_b * P.V_w**2 == pytest.approx(5.54e5, rel=0.1)  # F_a printed
    assert P.tip_speed_ratio == pytest.approx(5.16, abs=0.01)


def test_tower_mode_near_sqrt_ct_over_mt():
    wn = math.sqrt(P.c_t / P.m_t)
    assert wn == pytest.approx(2.02, abs=0.01)  # the m_t = 4.9e5 erratum
    near = [m for m in modes(plant_model(P).A) if abs(m.natural_frequency - wn) < 0.05]
    assert len(near) == 4  # nodding and naying pairs
    assert all(0 < m.damping < 0.1 for m in near)


def test_drive_train_mode():
    wn = math.sqrt(P.c_d * (P.J_r + P.J_g) / (P.J_r * P.J_g))
    assert wn == pytest.approx(11.2, abs=0.1)
    dt = [m for m in modes(plant_model(P).A) if abs(m.eigenvalue.imag) > 5]
    assert len(dt) == 2
    assert dt[0].natural_frequency == pytest.approx(wn, rel=0.05)
    assert dt[0].natural_frequency < math.pi / 0.1  # below Nyquist at Ts = 0.1 s


def test_open_loop_rotor_pole_is_weakly_unstable_as_the_generator_law_implies():
    a = aero_derivatives(P)
    gen = -P.P_nom / P.Omega_g**2
    assert gen < a.Ta_Omega < 0  # generator term outweighs the aerodynamic damping
    real = [
        m.eigenvalue.real
        for m in modes(plant_model(P).A)
        if abs(m.eigenvalue.imag) < 1e-9 and m.eigenvalue.real > 0
    ]
    expected = -(a.Ta_Omega - gen) / (P.J_r + P.J_g) * -1
    assert len(real) == 1 and real[0] == pytest.approx(expected, rel=0.2)


def test_scaling_is_exact_and_io_unchanged():
    phys, sc = physical_plant(P), plant_model(P)
    assert np.linalg.cond(sc.A) < 1e-10 * np.linalg.cond(phys.A)
    w = np.logspace(-2, 1.5, 40)
    np.testing.assert_allclose(
        sc.frequency_response(w), phys.frequency_response(w), rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(sc.A)),
        np.sort_complex(np.linalg.eigvals(phys.A)),
        rtol=1e-9,
    )


@pytest.mark.parametrize("T", [0.1, 0.2, 0.3, 0.4])
def test_pade_matches_delay_at_low_frequency(T):
    d = delay_model(T)
    assert d.A[0, 0] == pytest.approx(-6 / T)  # p1 = 3/T (table 4.1)
    w = np.array([0.05, 0.2, 0.5, 1.0]) / T
    G = d.frequency_response(w)[:, 0, 0]
    np.testing.assert_allclose(np.abs(G), 1.0, atol=1e-12)  # all-pass
    phase_err = np.angle(G * np.exp(1j * w * T))
    assert np.max(np.abs(phase_err[:3])) < 1e-4  # e^{-sT} phase for wT <= 0.5
    assert abs(phase_err[3]) < 2e-3  # (wT)^5/4320-order error at wT = 1


def test_discrete_delay_has_unit_feedthrough_and_series_matches_pieces():
    pieces = build_pieces(P, 0.1, 0.2)
    assert pieces.delay_d.D[0, 0] == 1.0  # as stated in 4.2
    # the discrete series connection equals running the two discrete pieces one after the other
    rng = np.random.default_rng(0)
    u = rng.standard_normal((200, 2))
    xp, xd, xs = np.zeros(8), np.zeros(2), np.zeros(10)
    G, d, S = pieces.plant_d, pieces.delay_d, pieces.series_d
    for k in range(200):
        th = d.C @ xd + d.D[:, 0] * u[k, 1]
        y1 = G.C @ xp + G.D @ np.array([u[k, 0], th[0]])
        y2 = S.C @ xs + S.D @ u[k]
        np.testing.assert_allclose(y1, y2, rtol=1e-9, atol=1e-12)
        xd = d.A @ xd + d.B[:, 0] * u[k, 1]
        xp = G.A @ xp + G.B @ np.array([u[k, 0], th[0]])
        xs = S.A @ xs + S.B @ u[k]


def test_zoh_maps_eigenvalues_exactly():
    c = series_with_delay(plant_model(P), delay_model(0.2))
    d = discretize(c, 0.1)
    expected = np.sort_complex(np.exp(np.linalg.eigvals(c.A) * 0.1))
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(d.A)), expected, rtol=1e-8, atol=1e-10
    )


@pytest.mark.parametrize("sigma", [1 / 3, 0.5, 2 / 3, 1.0])
@pytest.mark.parametrize("delay", [0.1, 0.2, 0.3, 0.4])
def test_closed_loop_stable(sigma, delay):
    cfg = load_scenario(None)
    pieces = build_pieces(P, 0.1, 0.2)
    A = closed_loop_matrix(
        pieces, cfg["controller"]["K_PD"], cfg["controller"]["tau_PD"], sigma, delay
    )
    assert np.max(np.abs(np.linalg.eigvals(A))) < 1.0


def test_open_loop_is_unstable_without_controller():
    pieces = build_pieces(P, 0.1, 0.2)
    assert np.max(np.abs(np.linalg.eigvals(pieces.series_d.A))) > 1.0


def test_rotor_speed_varies_about_ten_percent_and_naying_is_near_noise():
    cfg = load_scenario(None, ["noise.enabled=false", "faults.gain.kind=none"])
    run = simulate(cfg)
    dev = (run["rotor_speed"] - P.Omega_r) / P.Omega_r
    assert 0.05 < np.max(np.abs(dev)) < 0.2  # fig. 3.4: about +-10 %
    ny = np.std(run["acc_naying"])
    nd = np.std(run["acc_nodding"])
    assert ny < 0.011 < nd  # naying below the 0.011 m/s^2 noise, nodding well above it
    assert ny > 0.02 * 0.011  # but excited


def test_gain_fault_increases_low_frequency_rotor_speed_variation():
    base = load_scenario(None, ["noise.enabled=false", "faults.gain.kind=none"])
    fault = load_scenario(
        None, ["noise.enabled=false", "faults.gain.start=0", "faults.gain.value=0.3333333333"]
    )
    s0 = np.std(simulate(base)["rotor_speed"])
    s1 = np.std(simulate(fault)["rotor_speed"])
    assert s1 > 1.2 * s0  # fig. 4.3: magnitude of dOmega_r grows at low frequency as sigma drops
