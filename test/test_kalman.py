import dataclasses

import lab_paths  # noqa: F401  (bench/ on sys.path)
import numpy as np
import pytest
from bench_kf import bench_filter
from filterpy.kalman import KalmanFilter as FP
from hawt_common.config import load_scenario
from hawt_fdi_kf.augmented import augment, pieces_for, r_smn
from hawt_fdi_kf.kalman import AugmentedKalman, kf_step

from hawt_fdi_kf import kalman

CFG = load_scenario(None)
JITTED = ("dot", "set_input", "cholesky", "cho_solve", "gain", "measurement_update", "time_update")


def _model(meas="mimo", with_sigma=True, q_x=0.0):
    return augment(
        pieces_for(CFG).series_d,
        meas,
        0.08,
        r_smn(CFG, meas),
        with_sigma=with_sigma,
        Psi=2e-4,
        Q_x=q_x,
    )


def _p0(m):
    return np.diag([1e-6] * m.n_plant + [1.0] + ([1e-2] if m.has_sigma else []))


def _x0(m):
    x0 = np.zeros(m.n)
    if m.has_sigma:
        x0[m.sigma_index] = 1.0
    return x0


@pytest.fixture
def py_kf_step(monkeypatch):
    """kf_step.py_func with every function it calls replaced by its pure-Python original."""
    rng = np.random.default_rng(0)
    kf_step(*_random_case(rng, 4, 2, 1), 0.1)  # compile before the module is patched
    for name in JITTED:
        monkeypatch.setattr(kalman, name, getattr(kalman, name).py_func)
    return kf_step.py_func


def _random_case(rng, n, m, s):
    X = rng.standard_normal((n, n))
    P = X @ X.T + 0.1 * np.eye(n)
    A = 0.5 * rng.standard_normal((n, n))
    C = rng.standard_normal((m, m + n))[:, :n].copy()
    W = rng.standard_normal((n, n))
    Q = 0.01 * (W @ W.T)
    V = rng.standard_normal((m, m))
    R = V @ V.T + 0.1 * np.eye(m)
    b, d = rng.standard_normal(n), rng.standard_normal(m)
    watch = np.array([0, n - 1], dtype=np.int64)
    out = np.zeros(m + 8)
    y = rng.standard_normal(m)
    return [rng.standard_normal(n), P, A, C, Q, R, b, d, s, watch, out, y]


def _compare(py_step, case, u):
    a = [v.copy() if isinstance(v, np.ndarray) else v for v in case]
    st_jit = kf_step(*case, u)
    st_py = py_step(*a, u)
    assert st_jit == st_py
    for v, w in zip(case, a):
        if isinstance(v, np.ndarray):
            scale = 1.0 + np.abs(w[np.isfinite(w)]).max(initial=0.0)  # (y may hold NaN, inf)
            np.testing.assert_allclose(v, w, rtol=1e-12, atol=1e-12 * scale)
    return st_jit


def test_jitted_equals_python_reference_random(py_kf_step):
    """Random models (known input or sigma column), missing rows, rejected updates."""
    rng = np.random.default_rng(3)
    seen = set()
    for trial in range(60):
        n, m = int(rng.integers(3, 9)), int(rng.integers(1, 4))
        s = -1 if trial % 2 else int(rng.integers(0, n))
        case = _random_case(rng, n, m, s)
        if trial % 5 == 1:
            case[11][rng.integers(0, m)] = np.nan  # a missing row
        if trial % 7 == 3:
            case[5] = -10.0 * np.eye(m)  # S not positive definite: rejected
        if trial % 11 == 4:
            case[11][:] = np.inf  # no valid row
        status = _compare(py_kf_step, case, float(rng.standard_normal()))
        seen.add(np.sign(status))
    assert seen == {-1, 0, 1}


def test_jitted_equals_python_reference_model(py_kf_step):
    for meas, with_sigma in (("mimo", True), ("siso", True), ("mimo", False)):
        f = AugmentedKalman(_model(meas, with_sigma), _x0(_model(meas, with_sigma)), None, (0, 10))
        rng = np.random.default_rng(4)
        for k in range(40):
            f.y[:] = 0.01 * rng.standard_normal(f.y.shape[0])
            if k % 9 == 5:
                f.y[0] = np.nan
            _compare(py_kf_step, list(f.arrays()), 0.02 * float(rng.standard_normal()))


@pytest.mark.parametrize("meas", ["siso", "mimo"])
@pytest.mark.parametrize("with_sigma", [True, False])
@pytest.mark.parametrize("general_q", [False, True])
def test_agrees_with_filterpy(meas, with_sigma, general_q):
    """x, P, the innovation and the watched posterior against filterpy's update/predict."""
    m = _model(meas, with_sigma, 1e-7 if general_q else 0.0)
    if general_q:
        m = dataclasses.replace(m, Q=m.Q + 1e-9 * (np.eye(m.n, k=1) + np.eye(m.n, k=-1)))
    watch = (m.wind_index,) + ((m.sigma_index,) if with_sigma else ())
    ours = AugmentedKalman(m, _x0(m), _p0(m), watch)
    nm = m.C.shape[0]
    fp = FP(m.n, nm)
    fp.x, fp.P, fp.Q, fp.R = _x0(m).reshape(-1, 1), _p0(m), m.Q.copy(), m.R.copy()
    rng = np.random.default_rng(2)
    for _ in range(200):
        u = 0.02 * rng.standard_normal()
        y = (np.array([0.006, 0.011]) * rng.standard_normal(2))[:nm]
        A, B, C, D = m.at(u)
        fp.H = C
        x_prior = fp.x[:, 0].copy()
        fp.update(y.reshape(nm, 1) - D)
        post = [(fp.x[i, 0], fp.P[i, i], fp.x[i, 0] - x_prior[i]) for i in watch]
        nu = fp.y[:, 0].copy()
        fp.F = A
        fp.predict(u=np.array([[1.0]]), B=B)
        assert ours.step(u, y) == nm
        np.testing.assert_allclose(ours.innovation, nu, rtol=1e-9, atol=1e-12)
        for (xi, pii, dxi, vi), (xr, pr, dxr) in zip(ours.post, post):
            assert abs(xi - xr) < 1e-9 * (1 + abs(xr)) and abs(pii - pr) < 1e-9 * (1 + abs(pr))
            assert abs(dxi - dxr) < 1e-9 * (1 + abs(xr)) and vi >= 0.0
        np.testing.assert_allclose(ours.x, fp.x[:, 0], rtol=1e-9, atol=1e-9 * np.abs(fp.x).max())
        np.testing.assert_allclose(ours.P, fp.P, rtol=1e-9, atol=1e-12)
        assert np.array_equal(ours.P, ours.P.T)


def test_increment_variance_is_prior_minus_posterior():
    """K_i S K_i^T = P_ii(k|k-1) - P_ii(k|k) for the optimal gain."""
    m = _model()
    f = AugmentedKalman(m, _x0(m), _p0(m), (m.wind_index, m.sigma_index))
    for k in range(50):
        f.step(0.01 * np.sin(k), [0.001, -0.002])
    prior = np.diag(f.P)[[m.wind_index, m.sigma_index]].copy()
    f.step(0.01, [0.001, -0.002])
    np.testing.assert_allclose(f.post[:, 3], prior - f.post[:, 1], rtol=1e-6)


def test_masked_row_prediction_only_and_rejected_update():
    m = _model()
    f = AugmentedKalman(m, _x0(m), _p0(m), (m.wind_index,))
    A, _, _, _ = m.at(0.01)
    x, P = f.x.copy(), f.P.copy()
    assert f.step(0.01, [np.nan, np.inf]) == 0  # prediction only
    np.testing.assert_allclose(f.x, A @ x, rtol=1e-14)
    np.testing.assert_allclose(f.P, A @ P @ A.T + m.Q, rtol=1e-12, atol=1e-15)
    assert np.all(f.innovation == 0.0) and f.post[0, 2] == f.post[0, 3] == 0.0
    assert f.step(0.01, [0.01, 5.0], mask=[True, False]) == 1  # one masked row
    assert f.innovation[1] == 0.0 and f.innovation[0] != 0.0
    bad = AugmentedKalman(dataclasses.replace(m, R=-np.eye(2)), _x0(m), _p0(m), (m.wind_index,))
    x, P = bad.x.copy(), bad.P.copy()
    assert bad.step(0.01, [0.01, 0.0]) == -2  # S not positive definite: rejected
    np.testing.assert_allclose(bad.P, A @ P @ A.T + m.Q, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(bad.x, A @ x, rtol=1e-14)


def test_reset_keeps_the_bound_step():
    m = _model()
    f = AugmentedKalman(m, _x0(m), _p0(m), (m.sigma_index,))
    first = [f.step(0.01, [0.001, 0.002]), f.x.copy(), f.P.copy()]
    f.step(0.03, [0.01, 0.02])
    f.reset()
    assert f.step(0.01, [0.001, 0.002]) == first[0]
    assert np.array_equal(f.x, first[1]) and np.array_equal(f.P, first[2])


@pytest.mark.slow
@pytest.mark.parametrize(
    "n", [100_000, pytest.param(1_000_000, marks=pytest.mark.soak, id="1e6-soak")]
)
def test_covariance_symmetric_psd_over_many_steps(n):
    """The compiled step over n samples of a synthetic excited input, P checked every 2e4 (and
    in the soak every 2e5) samples. `make test`: 10^5 (~0.6 s); `make soak`: 10^6."""
    m = _model()
    f = AugmentedKalman(m, _x0(m), _p0(m), (m.wind_index, m.sigma_index))
    rng = np.random.default_rng(0)
    u = (0.02 * np.sin(0.3 * np.arange(n)) + 0.01 * rng.standard_normal(n)).tolist()
    y0 = (0.006 * rng.standard_normal(n)).tolist()
    y1 = (0.011 * rng.standard_normal(n)).tolist()
    y, step = f.y, f.step_u
    for k in range(n):
        y[0], y[1] = y0[k], y1[k]
        assert step(u[k]) == 2
        if k % (n // 5) == 0:
            assert np.array_equal(f.P, f.P.T)
            assert np.linalg.eigvalsh(f.P).min() > -1e-12 * np.abs(f.P).max()
    assert np.all(np.isfinite(f.P)) and np.all(np.isfinite(f.x))
    assert np.array_equal(f.P, f.P.T)
    assert np.linalg.eigvalsh(f.P).min() > -1e-12 * np.abs(f.P).max()


def test_bench_runs_and_agrees():
    r = bench_filter(400, block=50)
    assert r["max_state_difference"] < 1e-7
    assert (
        r["us_per_step_ours"] > 0.0
        and r["speedup"] == r["us_per_step_filterpy"] / r["us_per_step_ours"]
    )
