import dataclasses

import numpy as np
from filterpy.kalman import KalmanFilter as FP
from hawt_analysis.bench_kf import bench_filter
from hawt_common.config import load_scenario
from hawt_fdi_kf.augmented import augment, pieces_for, r_smn
from hawt_fdi_kf.kalman import AugmentedKalman

CFG = load_scenario(None)


def _model(with_sigma=True):
    return augment(
        pieces_for(CFG).series_d, "mimo", 0.08, r_smn(CFG, "mimo"), with_sigma=with_sigma, Psi=2e-4
    )


def _p0(m):
    return np.diag([1e-6] * m.n_plant + [1.0] + ([1e-2] if m.has_sigma else []))


def test_agrees_with_filterpy():
    for with_sigma in (True, False):
        m = _model(with_sigma)
        x0 = np.zeros(m.n)
        if with_sigma:
            x0[-1] = 1.0
        ours = AugmentedKalman(m, x0, _p0(m))
        fp = FP(m.n, 2)
        fp.x, fp.P, fp.Q, fp.R = x0.reshape(-1, 1).copy(), _p0(m), m.Q.copy(), m.R.copy()
        rng = np.random.default_rng(1)
        for k in range(300):
            u = 0.02 * rng.standard_normal()
            y = np.array([0.006, 0.011]) * rng.standard_normal(2)
            A, B, C, D = m.at(u)
            fp.H = C
            fp.update(y.reshape(2, 1) - D)  # at(u) returns D u and B u
            fp.F = A
            fp.predict(u=np.array([[1.0]]), B=B)
            if k % 3 == 0:
                ours.step(u, y)  # fused fast path
            else:
                ours.set_input(u)
                ours.measurement_update(y)
                ours.time_update()
            assert np.allclose(ours.x, fp.x[:, 0], rtol=1e-9, atol=1e-9 * (1 + np.abs(fp.x).max()))
            assert np.allclose(ours.P, fp.P, rtol=1e-9, atol=1e-12)


def test_fused_step_all_models_and_watch_post_agree_with_filterpy():
    """siso/mimo, wind/wind_sigma, diagonal and general Q; fused and general steps interleaved."""
    for meas in ("siso", "mimo"):
        for with_sigma in (True, False):
            for q_x in (0.0, 1e-7):
                m = augment(
                    pieces_for(CFG).series_d,
                    meas,
                    0.08,
                    r_smn(CFG, meas),
                    with_sigma=with_sigma,
                    Psi=2e-4,
                    Q_x=q_x,
                )
                if q_x:
                    m = dataclasses.replace(
                        m, Q=m.Q + 1e-9 * (np.eye(m.n, k=1) + np.eye(m.n, k=-1))
                    )  # non-diagonal Q
                x0 = np.zeros(m.n)
                if with_sigma:
                    x0[-1] = 1.0
                ours = AugmentedKalman(m, x0, _p0(m))
                ours.watch = (m.wind_index,) + ((m.sigma_index,) if with_sigma else ())
                nm = m.C.shape[0]
                fp = FP(m.n, nm)
                fp.x, fp.P, fp.Q, fp.R = x0.reshape(-1, 1).copy(), _p0(m), m.Q.copy(), m.R.copy()
                rng = np.random.default_rng(2)
                for k in range(200):
                    u = 0.02 * rng.standard_normal()
                    y = (np.array([0.006, 0.011]) * rng.standard_normal(2))[:nm]
                    A, B, C, D = m.at(u)
                    fp.H = C
                    fp.update(y.reshape(nm, 1) - D)
                    post = [(fp.x[i, 0], fp.P[i, i]) for i in ours.watch]
                    fp.F = A
                    fp.predict(u=np.array([[1.0]]), B=B)
                    if k % 5 == 4:
                        ours.set_input(u)
                        ours.measurement_update(y)
                        ours.time_update()
                    else:
                        ours.fast_step(u, y.tolist())
                        for (xi, pii, _dx, _v), (xr, pr) in zip(ours.watch_post, post):
                            assert abs(xi - xr) < 1e-9 * (1 + abs(xr)) and abs(pii - pr) < 1e-9 * (
                                1 + abs(pr)
                            )
                    assert np.allclose(
                        ours.x, fp.x[:, 0], rtol=1e-9, atol=1e-9 * (1 + np.abs(fp.x).max())
                    )
                    assert np.allclose(ours.P, fp.P, rtol=1e-9, atol=1e-12)
                    assert np.array_equal(ours.P, ours.P.T)


def test_masked_row_and_prediction_only():
    m = _model()
    f = AugmentedKalman(m, None, _p0(m))
    f.set_input(0.01)
    P_before = f.P.copy()
    assert not f.measurement_update(np.array([np.nan, np.inf]))
    assert np.array_equal(f.P, P_before)
    assert f.measurement_update(np.array([0.01, np.nan]))
    assert f.rows_used == (0,) and f.y_innov[1] == 0.0


def test_covariance_symmetric_psd_over_1e6_steps():
    """The real fused filter step over 10^6 steps of a synthetic excited input."""
    m = _model()
    x0 = np.zeros(m.n)
    x0[-1] = 1.0
    f = AugmentedKalman(m, x0, _p0(m))
    rng = np.random.default_rng(0)
    n = 1_000_000
    u = (0.02 * np.sin(0.3 * np.arange(n)) + 0.01 * rng.standard_normal(n)).tolist()
    y0 = (0.006 * rng.standard_normal(n)).tolist()
    y1 = (0.011 * rng.standard_normal(n)).tolist()
    step = f.fast_step
    for k in range(n):
        step(u[k], [y0[k], y1[k]])
        if k % 200_000 == 0:
            assert (
                np.array_equal(f.P, f.P.T)
                and np.linalg.eigvalsh(f.P).min() > -1e-12 * np.abs(f.P).max()
            )
    assert np.all(np.isfinite(f.P)) and np.all(np.isfinite(f.x))
    assert np.array_equal(f.P, f.P.T)
    assert np.linalg.eigvalsh(f.P).min() > -1e-12 * np.abs(f.P).max()


def test_bench_runs_and_faster():
    r = bench_filter(2000)
    assert r["max_state_difference"] < 1e-9 * 100 and r["speedup"] > 1.0
