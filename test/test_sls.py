"""The SLS estimator (6.4): its residual J(sigma) equals the dense variable-projection functional
(6.56) of the window problem (6.52)-(6.54); J is smallest at the true sigma; sigma-hat finds a
gain fault on a noise-free closed loop; bad input is counted, never a crash or a non-finite
output."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hawt_analysis.stats import vaf
from hawt_common.config import ConfigError, load_scenario
from hawt_controller.closed_loop import simulate
from hawt_controller.pi import pi_matrices
from hawt_fdi_common.alarm import ERROR, OK
from hawt_fdi_common.run import make_estimator, run_estimator
from hawt_fdi_kf.augmented import pieces_for
from hawt_fdi_kf.sls import SLSEstimator, SLSFilter, closed_loop_model, slide, window_cost

TWO_THIRDS = 0.6666666666666666


def _cfg(*extra: str, duration: float = 60.0) -> dict:
    return load_scenario(
        None,
        [
            f"duration={duration}",
            "faults.gain.kind=abrupt",
            "faults.gain.start=30",
            f"faults.gain.value={TWO_THIRDS}",
            "faults.delay.kind=none",
            *extra,
        ],
    )


NOISE_FREE = ("noise.enabled=false", "estimators.sls.R_scale=0.01")


EPS = float(np.finfo(float).eps)


def dense_problem(md, prior, Pprior, ys, sigma):
    """(6.52)-(6.53) written out: Phi = L^-1 F(sigma) and Y = L^-1 m over
    xi = [x(s); ...; x(k+1)] (missing rows of y left out)."""
    A, C = md.A(sigma), md.C(sigma)
    n, m, w = A.shape[0], C.shape[0], len(ys)
    ncol = (w + 1) * n
    blocks, rhs = [], []
    Li = np.linalg.inv(np.linalg.cholesky(Pprior))
    F = np.zeros((n, ncol))
    F[:, :n] = np.eye(n)
    blocks.append(Li @ F), rhs.append(Li @ prior)
    for j, y in enumerate(ys):
        ok = np.isfinite(y)
        F = np.zeros((m, ncol))
        F[:, j * n : (j + 1) * n] = C
        Rh = 1.0 / np.sqrt(md.r)
        blocks.append((Rh[:, None] * F)[ok]), rhs.append((Rh * np.where(ok, y, 0.0))[ok])
        F = np.zeros((n, ncol))
        F[:, j * n : (j + 1) * n] = A
        F[:, (j + 1) * n : (j + 2) * n] = -np.eye(n)
        blocks.append(F / np.sqrt(md.q)[:, None]), rhs.append(np.zeros(n))
    return np.vstack(blocks), np.concatenate(rhs)


def dense_J(Phi, Y, cols):
    """(6.56) by Householder QR of [Phi_other, Phi_cols, Y] (no rank decision, no solve):
    R = [[R11, R12, z1], [0, Rc, zc], [0, 0, rho]] gives the residual
    J = ||Y - Phi (Phi^T Phi)^-1 Phi^T Y||^2 = rho^2 and, for the states xi[cols] of the
    least-squares solution, ||Rc (x - xi[cols])|| = ||Rc x - zc||: the distance of any x from
    them in units of their own standard deviation (Rc^T Rc is the inverse of their covariance
    block of (Phi^T Phi)^-1)."""
    other = np.setdiff1d(np.arange(Phi.shape[1]), cols)
    R = np.linalg.qr(np.column_stack([Phi[:, other], Phi[:, cols], Y]), mode="r")
    c = len(cols)
    return float(R[-1, -1] ** 2), R[-c - 1 : -1, -c - 1 : -1], R[-c - 1 : -1, -1]


def rounding_bounds(Phi, Y, J):
    """First-order bounds of what rounding can move (Householder QR and the Kalman recursion
    are backward stable column by column: Phi + E, Y + f with ||E_j|| <~ eps ||Phi_j||):
    J by 2 ||r|| |f - E xi| (envelope theorem), the states in units of their standard
    deviation by |f - E xi| + cond(Phi) ||r|| ||E|| / ||Phi|| (the cond term: the solution's
    cond^2 sensitivity seen in that metric). xi's size from lstsq only scales the bound."""
    xi = np.linalg.lstsq(Phi, Y, rcond=None)[0]
    fE = EPS * (np.linalg.norm(Y) + np.sum(np.linalg.norm(Phi, axis=0) * np.abs(xi)))
    r = np.sqrt(J)
    return 2.0 * r * fE, fE + EPS * np.linalg.cond(Phi) * r


def _model(cfg):
    est = SLSEstimator.from_config(cfg)
    return est, est.model


def _closed_loop_data(md, sigma, k, rng, noise=1e-3):
    """Data of the model (6.47)-(6.48) itself with gain sigma: wind random walk, small noise."""
    A, C = md.A(sigma), md.C(sigma)
    n = A.shape[0]
    x = np.zeros(n)
    ys = []
    for _ in range(k):
        ys.append(C @ x + noise * np.sqrt(md.r) * rng.standard_normal(2))
        x = A @ x
        x[md.wind_index] += 0.3 * rng.standard_normal()
    return np.array(ys)


@pytest.fixture(scope="module")
def model():
    return _model(_cfg())


@pytest.mark.parametrize("sigma", [0.3, TWO_THIRDS, 1.0, 1.15])
def test_residual_equals_dense_variable_projection(model, sigma):
    """J(sigma) of the Kalman recursion is the residual of the dense window problem, and its
    x(k|k) is the dense solution's x(k). cond(Phi) ~ 6e10 (up to 1e13 at sigma = 1): x(k)'s
    wind element is ill-determined (its 5th digit moves with the CPU's BLAS kernel, in both
    computations), so the states are compared in units of their own standard deviation,
    ||Rc (x(k|k) - x(k))||, and J and the states within bounds from the conditioning. Rounding
    used < 1e-3 of them on every OpenBLAS kernel (OPENBLAS_CORETYPE); a wrong filter (x(k|k-1)
    published, the missing row taken as 0, sigma off by 1e-3) misses by > 0.06 standard
    deviations or by 1e2 tol_J and more."""
    est, md = model
    rng = np.random.default_rng(1)
    w = 12
    ys = 0.01 * rng.standard_normal((w, 2))
    ys[4, 1] = np.nan  # a missing row is left out of both
    prior = 0.01 * rng.standard_normal(md.A0.shape[0])
    P = md.P0 + 1e-6 * np.eye(len(prior))
    n = len(prior)
    out = np.zeros(n + 3)
    J = window_cost(est.filter.wm, prior, P, ys, 0, w, sigma, out)
    Phi, Y = dense_problem(md, prior, P, ys, sigma)
    Jd, Rk, zk = dense_J(Phi, Y, np.arange((w - 1) * n, w * n))  # x(k) of xi
    tol_J, tol_x = (4.0 * b for b in rounding_bounds(Phi, Y, Jd))  # 4: safety
    assert tol_J < 1e-7 * Jd and tol_x < 0.25  # the bounds are not blind
    assert abs(J - Jd) <= tol_J
    assert np.linalg.norm(Rk @ out[:n] - zk) <= tol_x  # x(k|k) = x(k) of the dense solution


def test_compiled_kernel_equals_python_original(model):
    est, md = model
    rng = np.random.default_rng(5)
    ys = 0.01 * rng.standard_normal((2 * md.w, 2))
    ys[7, 0] = np.nan
    prior = 0.01 * rng.standard_normal(md.A0.shape[0])
    a, b = np.zeros(len(prior) + 3), np.zeros(len(prior) + 3)
    for sigma in (0.2, 0.9):
        ja = window_cost(est.filter.wm, prior, md.P0, ys, 3, md.w, sigma, a)
        jb = window_cost.py_func(est.filter.wm, prior, md.P0, ys, 3, md.w, sigma, b)
        assert ja == pytest.approx(jb, rel=1e-12)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_residual_minimum_is_at_the_true_sigma(model):
    """On data of the closed-loop model with sigma = 2/3, J(sigma) over [0, 1.2] is smallest
    at 2/3 (within the grid step)."""
    est, md = model
    rng = np.random.default_rng(2)
    ys = _closed_loop_data(md, TWO_THIRDS, 200, rng)
    grid = np.linspace(0.0, 1.2, 121)
    f = SLSFilter(md)
    w = md.w
    wm = f.wm
    x, P = np.zeros(md.A0.shape[0]), md.P0.copy()
    for j in range(200 - w):  # the prior of the last window, as the estimator slides it
        slide(wm, x, P, ys[j].copy(), TWO_THIRDS)
    out = np.zeros(len(x) + 3)
    J = [window_cost(wm, x, P, ys[200 - w :], 0, w, s, out) for s in grid]
    assert abs(grid[int(np.argmin(J))] - TWO_THIRDS) <= 0.011
    assert min(J[0], J[-1]) > min(J) + 3  # a clear minimum, not a flat J


def test_noise_free_closed_loop_finds_the_gain_fault():
    """The project's own closed loop without noise: sigma-hat ~1 before the fault, ~2/3 after,
    the wind is tracked, the low-pass alarm is raised after the fault only."""
    cfg = _cfg(*NOISE_FREE, duration=70.0)
    run = simulate(cfg)
    out = run_estimator(make_estimator("sls", cfg), run)
    sig, k = out.column("pitch_gain"), np.arange(len(out.level))
    assert abs(np.median(sig[50:300]) - 1.0) < 0.05
    assert abs(np.median(sig[400:]) - TWO_THIRDS) < 0.03
    assert np.mean(np.abs(sig[400:] - TWO_THIRDS) < 0.05) > 0.9
    assert vaf(run["wind_speed"], out.column("wind_speed")) > 90.0
    assert np.all(out.level[k < 300] == OK)
    assert np.any(out.level[k > 300] == ERROR)
    assert np.all(np.isfinite(out.values))
    w = cfg["estimators"]["sls"]["w"]  # held at 1 while the window fills
    assert np.all(sig[: w - 1] == 1.0) and not out.updated[: w - 1].any()
    assert np.all(out.column("pitch_gain_std")[: w - 1] >= 1e2)


@pytest.mark.parametrize("command_row", [False, True])
def test_a_start_mid_run_needs_the_command_row_for_the_wind_level(command_row):
    """Started at t = 60 s of a noise-free run (the PI integrator away from 0): without u (the
    thesis's 6.51) the wind level and the integrator state trade off and the wind stays off;
    the command row (-C_bar x_bar = u + D_bar e) pins the integrator and the wind is found."""
    cfg = _cfg(*NOISE_FREE, f"estimators.sls.command_row={str(command_row).lower()}",
               "faults.gain.kind=none", duration=120.0)  # fmt: skip
    run = simulate(cfg)
    rows = np.column_stack([run["rotor_speed"], run["acc_nodding"], run["pitch_command"]])
    est = SLSEstimator.from_config(cfg)
    wind = [est.advance(int(s), *r)[0][0] for s, r in zip(run.stamps_ns[600:], rows[600:].tolist())]
    err = np.abs(np.array(wind[300:]) - run["wind_speed"][900:])
    if command_row:
        assert np.median(err) < 0.3
    else:
        assert np.median(err) > 1.0


def test_search_stays_in_the_bounds_and_warm_starts():
    cfg = _cfg("estimators.sls.sigma_max=0.9", duration=20.0)
    est = SLSEstimator.from_config(cfg)
    out = run_estimator(est, simulate(cfg))
    sig = out.column("pitch_gain")[cfg["estimators"]["sls"]["w"] :]
    assert np.all((sig >= 0.0) & (sig <= 0.9))
    # a warm-started bracket: fewer evaluations per sample than a search over all of [0, 0.9]
    assert est.filter.evaluations / len(out.level) < 25


def test_bad_input_is_counted_not_fatal():
    cfg = _cfg(duration=10.0)
    run = simulate(cfg)
    est = SLSEstimator.from_config(cfg)
    for k in range(40):
        est.advance(k * 100_000_000, float(run["rotor_speed"][k]), float(run["acc_nodding"][k]),
                    float(run["pitch_command"][k]))  # fmt: skip
    pc = float(run["pitch_command"][40])
    v, alarm, ok = est.advance(40 * 100_000_000, float("nan"), 0.01, pc)
    assert alarm.fault_type == "input_invalid" and est.counters["missing_inputs"] == 1  # not OK
    assert ok and est.counters["rows_skipped"] == 1 and np.all(np.isfinite(v))
    assert est.counters["skipped_updates"] == est.model.w - 1  # the warm-up's
    v, _, ok = est.advance(41 * 100_000_000, None, float("inf"), pc)  # type: ignore[arg-type]
    assert est.counters["rows_skipped"] == 3 and np.all(np.isfinite(v))
    v, _, _ = est.advance(42 * 100_000_000, float(run["rotor_speed"][42]), 0.0, float("nan"))
    assert est.counters["command_held"] == 1
    good, _, _ = est.advance(43 * 100_000_000, float(run["rotor_speed"][43]), 0.0, pc)
    v, alarm, ok = est.advance(42 * 100_000_000, float(run["rotor_speed"][43]), 0.0, pc)
    assert est.counters["stale_samples"] == 1 and not ok and v == good  # refused, not stepped
    assert alarm.fault_type == "input_invalid"
    v, alarm, ok = est.advance(44 * 100_000_000, 1e308, 1e308, pc)  # implausible: both rows
    assert not ok and np.all(np.isfinite(v)) and est.counters["rejected_inputs"] == 4  # None, inf
    assert est.counters["missing_inputs"] == 1  # (the NaN command: (6.51) does not use it)
    assert alarm.fault_type == "input_invalid"
    assert est.counters["resets"] == 0 and est.counters["non_finite_outputs"] == 0
    assert est.counters["samples"] == 46


def test_no_excitation_holds_sigma():
    """The operating point without noise: J is flat (zero), sigma-hat held at 1."""
    cfg = load_scenario(None, ["estimators.sls.w=5", "noise.enabled=false"])
    est = SLSEstimator.from_config(cfg)
    for k in range(20):
        v, _, ok = est.advance(k, est.Omega_bar, 0.0, est.theta_bar)
    assert v[2] == 1.0 and not ok and est.counters["updates"] == 0
    assert v[0] == est.V_bar


def test_model_is_the_closed_loop_of_the_simulator():
    """A(sigma) without the wind row and column has the eigenvalues of the simulator's closed
    loop (4.21) (plant, Pade delay, PI) for the same sigma."""
    from hawt_controller.closed_loop import closed_loop_matrix

    cfg = load_scenario(None, [])
    est = SLSEstimator.from_config(cfg)
    pieces = pieces_for(cfg)
    c = cfg["controller"]
    for sigma in (1.0, TWO_THIRDS, 0.4):
        A = est.model.A(sigma)
        keep = [i for i in range(A.shape[0]) if i != est.model.wind_index]
        ours = np.sort_complex(np.linalg.eigvals(A[np.ix_(keep, keep)]))
        ref = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(
            pieces, c["K_PD"], c["tau_PD"], sigma, cfg["actuator"]["delay"])))  # fmt: skip
        np.testing.assert_allclose(ours, ref, rtol=1e-7, atol=1e-9)


def test_rotor_speed_feedthrough_is_refused():
    cfg = load_scenario(None, [])
    G0 = pieces_for(cfg).series_d
    D = G0.D.copy()
    D[0, 1] = 1.0
    bad = dataclasses.replace(G0, D=D)
    pi = pi_matrices(cfg["controller"]["K_PD"], cfg["controller"]["tau_PD"], 0.1)
    with pytest.raises(ValueError, match="feedthrough"):
        closed_loop_model(bad, pi, np.ones(G0.A.shape[0]), 1e-3, 1.4, np.eye(2), 30)


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ("estimators.sls.w=1", "estimators.sls.w"),
        ("estimators.sls.Q_c=0", "estimators.sls.Q_c"),
        ("estimators.sls.Q_diag=[1,-1]", "estimators.sls.Q_diag"),
        ("estimators.sls.xatol=-1", "estimators.sls.xatol"),
    ],
)
def test_bad_parameters_are_refused_by_name(override, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_scenario(None, [override])


def test_bad_combinations_are_refused_by_name():
    for override, field in (
        ("estimators.sls.Q_diag=[1,2,3]", r"estimators\.sls\.Q_diag.*10"),
        ("estimators.sls.threshold.clear=0.7", r"estimators\.sls\.threshold\.clear"),
        ("estimators.sls.sigma_min=1.5", r"estimators\.sls\.sigma_min"),
    ):
        with pytest.raises(ConfigError, match=field):
            SLSEstimator.from_config(load_scenario(None, [override]))


def test_defaults_are_the_experiment_of_6_4_2():
    sc = load_scenario(None, [])["estimators"]["sls"]
    assert (sc["w"], sc["q"], sc["Q_vw"], sc["Q_c"]) == (30, 1.0, 1.4, 1e-3)
    assert (sc["sigma_min"], sc["sigma_max"], sc["enabled"]) == (0.0, 1.2, False)


def test_6_4_2_experiment_and_its_metrics():
    """The 6.4.2 experiment is registered with the thesis's numbers; a short noise-free run of
    its variant reports the window metrics and sigma-hat near 2/3 after the fault."""
    from hawt_thesis.experiment_catalog import EXPERIMENTS
    from hawt_thesis.experiment_run import run_once

    exp = EXPERIMENTS["sls-sigma-noise-biased"]
    assert exp.estimator == "sls" and exp.thesis["wind_vaf"] == 94.1
    assert exp.thesis["sigma_vaf"] == 78.9
    m, tr = run_once(EXPERIMENTS["sls-sigma-nonoise"], 1, duration=90.0)
    assert abs(m["estimate_late"] - TWO_THIRDS) < 0.05
    assert 0.0 <= m["sigma_upper_bound_share"] < 0.1
    assert abs(m["sigma_bias_early"]) < 0.05 and m["sigma_std_late"] < 0.25
    assert tr["key"] == "pitch_gain" and len(tr["estimate"]) == 900


@pytest.mark.slow
@pytest.mark.parametrize(
    ("n", "duration"),
    [(4000, 400.0), pytest.param(100_000, 2000.0, marks=pytest.mark.soak, id="1e5-soak")],
)
def test_many_steps_stay_finite(n, duration):
    """n samples of noisy closed loop across a gain fault, with NaN, inf and stale samples:
    finite outputs. `make test`: 4000 samples (every kind of bad input, the fault, ~5 s);
    `make soak`: 10^5 (~2 min), the same run longer (2000 s of data, replayed 5 times)."""
    cfg = load_scenario(None, [f"duration={duration}", f"faults.gain.start={duration / 2}"])
    run = simulate(cfg)
    est = SLSEstimator.from_config(load_scenario(None, []))
    rng = np.random.default_rng(3)
    rows = np.column_stack([run["rotor_speed"], run["acc_nodding"], run["pitch_command"]])
    for k in range(n):
        r = rows[k % len(rows)].copy()
        x = rng.random()
        if x < 0.01:
            r[rng.integers(3)] = (np.nan, np.inf, -np.inf)[rng.integers(3)]
        stamp = k * 100_000_000 - (100_000_000 if x > 0.995 else 0)
        v, _, _ = est.advance(stamp, *r.tolist())
        assert np.isfinite(v).all(), k
    assert est.counters["samples"] == n and est.counters["rows_skipped"] > 0
    assert est.counters["stale_samples"] > 0


# -- the node: live outputs equal bag replay's byte for byte (as test/test_window_ros.py) --------
# (live_bag: test/conftest.py, one launch with every estimator for the replay tests)


@pytest.mark.slow
def test_sls_node_and_topics_are_registered_only_when_enabled():
    from hawt_bringup.graph_topics import output_topics, sync_topics

    from hawt_bringup.launch import estimator_specs

    off = load_scenario(None, [])
    on = load_scenario(None, ["estimators.sls.enabled=true"])
    assert "sls_estimator" not in [s.name for s in estimator_specs(off)]
    assert "sls_estimator" in [s.name for s in estimator_specs(on)]
    names = {t.name for t in output_topics(on)} - {t.name for t in output_topics(off)}
    assert names == {
        "fdi/sls/pitch_gain",
        "fdi/sls/wind_speed",
        "fdi/sls/innovation",
        "fdi/sls/alarm",
    }
    assert "fdi/sls/innovation" in {t.name for t in sync_topics(on)}


@pytest.mark.slow
def test_sls_replay_equals_live_to_the_last_bit(live_bag, tmp_path):
    from hawt_analysis.replay import replay
    from hawt_bag.summary import topic_series

    from hawt_bag import BagReader

    cfg, bag = live_bag
    st = replay(bag, "sls", cfg, tmp_path / "out")
    assert st.samples == 400
    _, sig = topic_series(bag, "fdi/sls/pitch_gain")
    assert len(sig) == 400 and np.all(np.isfinite(sig))
    assert np.all((sig >= 0.0) & (sig <= 1.2))
    with BagReader(bag) as live, BagReader(tmp_path / "out") as rep:
        for topic in (
            "/wt01/fdi/sls/pitch_gain",
            "/wt01/fdi/sls/wind_speed",
            "/wt01/fdi/sls/innovation",
        ):
            a = [(t, d) for _, _, t, d in live.messages([topic])]
            b = [(t, d) for _, _, t, d in rep.messages([topic])]
            assert len(a) == 400 and a == b, topic
        alarms = [d for _, _, _, d in live.messages(["/wt01/fdi/sls/alarm"])]
        assert alarms  # latched, published on change and once per second
