"""The generic IMM core (hawt_fdi_imm.imm): construction errors, filterpy agreement, robustness."""

from __future__ import annotations

import os
from types import SimpleNamespace

import lab_paths  # noqa: F401  (bench/ on sys.path)
import numpy as np
import pytest
from bench_imm import _inputs, bench_imm, filterpy_imm
from hawt_common.config import load_scenario
from hawt_fdi_imm.banks import DELAY_VALUES_3, build_bank, mode_name
from hawt_fdi_imm.imm import IMM, IMMError, check_probability, transition_matrix

from hawt_fdi_imm import imm as imm_module


@pytest.fixture(scope="module")
def cfg():
    return load_scenario(None)


@pytest.fixture(scope="module")
def gain_bank(cfg):
    return build_bank(cfg, "gain")


def _model(n=2, m=1, a=0.9, b=1.0, d=0.0):
    return SimpleNamespace(
        A=a * np.eye(n),
        B=b * np.ones((n, 1)),
        C=np.ones((m, n)),
        D=d * np.ones((m, 1)),
        Q=0.01 * np.eye(n),
        R=0.1 * np.eye(m),
    )


# ---------------------------------------------------------------- construction
def test_transition_from_pi11_is_symmetric_stochastic():
    Pi = transition_matrix(3, 0.99)
    assert np.allclose(Pi.sum(axis=1), 1.0)
    assert np.allclose(np.diag(Pi), 0.99)
    assert np.allclose(Pi[0, 1], 0.005) and np.allclose(Pi, Pi.T)


def test_different_state_dimensions_refused():
    with pytest.raises(IMMError, match="same state dimension"):
        IMM([_model(2), _model(3)], pi11=0.99, prob_floor=1e-6)


@pytest.mark.parametrize(
    "transition, match",
    [
        ([[0.9, 0.2], [0.1, 0.9]], "sum to 1"),
        ([[1.2, -0.2], [0.1, 0.9]], r"\[0, 1\]"),
        ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0, 0, 1]], "shape"),
        ([[np.nan, 0.5], [0.5, 0.5]], "stochastic"),
    ],
)
def test_non_stochastic_transition_refused(transition, match):
    with pytest.raises(IMMError, match=match):
        IMM([_model(), _model()], transition=transition, prob_floor=1e-6)


def test_bad_parameters_refused():
    with pytest.raises(IMMError, match="pi11"):
        IMM([_model(), _model()], pi11=1.5, prob_floor=1e-6)
    with pytest.raises(IMMError, match="at least 2"):
        IMM([_model()], pi11=0.9, prob_floor=1e-6)
    with pytest.raises(IMMError, match="prob_floor"):
        IMM([_model(), _model()], pi11=0.9, prob_floor=0.6)
    for bad in (0.0, 1.0, -0.1, 1.5, "x"):
        with pytest.raises(IMMError, match="probability in \\(0, 1\\)"):
            check_probability("threshold_raise", bad)
    assert issubclass(IMMError, ValueError)


def test_bank_names_and_dimensions(cfg):
    g = build_bank(cfg, "gain", [1.0, 2 / 3, 1 / 3])
    assert g.names == ("sigma=1", "sigma=0.667", "sigma=0.333") and g.nominal == 0
    d = build_bank(cfg, "delay", DELAY_VALUES_3)
    assert d.names == ("delay=0.2s", "delay=0.3s", "delay=0.4s")
    assert len({m.A.shape for m in d.models}) == 1
    assert not np.allclose(d.models[0].A, d.models[2].A)  # only the Pade block differs
    n = d.models[0].n_plant
    assert np.allclose(d.models[0].A[: n - 2, : n - 2], d.models[2].A[: n - 2, : n - 2])
    assert mode_name("delay", 0.4) == "delay=0.4s"
    with pytest.raises(IMMError, match="nominal"):
        build_bank(cfg, "gain", [0.5, 2 / 3])
    with pytest.raises(IMMError, match="kind"):
        build_bank(cfg, "speed")


# ---------------------------------------------------------------- agreement with filterpy
@pytest.mark.parametrize(
    "kind, values", [("gain", (1.0, 2 / 3)), ("gain", (1.0, 2 / 3, 1 / 3)), ("delay", (0.2, 0.4))]
)
def test_agrees_with_filterpy(cfg, kind, values):
    """Same cycle as filterpy's IMMEstimator (mixing in predict); filterpy gets y - D_j u.

    Two algorithms (filterpy: Joseph form, inv(S)) on badly scaled banks (|A| ~ 2e5, cond(A)
    ~ 6e11, P singular): rounding error is bounded relative to a mode's whole state (normwise),
    not to each small element (1.7e-7 of one on OpenBLAS's Sandybridge kernel, where an
    elementwise rtol of 1e-7 failed). So each mode's state is compared normwise (measured
    <= 3e-9 of max|x_j| on every kernel), and its predicted outputs C_j x_j, what its
    likelihood uses, in units of the noise sqrt(R) (<= 7e-9)."""
    bank = build_bank(cfg, kind, values)
    N, n = bank.n_modes, bank.models[0].n
    Pi = transition_matrix(N, 0.99)
    mu0 = np.linspace(1.0, 2.0, N) / np.linspace(1.0, 2.0, N).sum()
    P0 = np.eye(n)
    ours = IMM(bank.models, transition=Pi, mu0=mu0, P0=P0, prob_floor=0.0)
    fp, filters = filterpy_imm(bank.models, Pi, mu0, P0)
    u, y = _inputs(300, 2, seed=3)
    y = y + 0.05 * np.sin(0.3 * np.arange(300))[:, None]  # make the modes distinguishable
    worst_mu = worst_x = 0.0
    for k in range(300):
        fp.predict(np.array([[u[k]]]))
        for f in filters:
            f.u_meas = u[k + 1]
        fp.update(y[k])
        ours.step(u[k], y[k], u[k + 1])
        worst_mu = max(worst_mu, float(np.max(np.abs(ours.mu - fp.mu))))
        scale = max(1.0, float(np.max(np.abs(fp.x))))
        worst_x = max(worst_x, float(np.max(np.abs(ours.x - fp.x[:, 0]))) / scale)
        for j, f in enumerate(filters):
            d = ours.X[j] - f.x[:, 0]
            assert np.max(np.abs(d)) <= 1e-7 * max(1.0, float(np.max(np.abs(f.x)))), (k, j)
            m = bank.models[j]
            assert np.max(np.abs(m.C @ d) / np.sqrt(np.diag(m.R))) <= 1e-7, (k, j)
    assert worst_mu < 1e-8
    assert worst_x < 1e-7
    assert np.allclose(ours.covariance, fp.P, rtol=1e-6, atol=1e-9 * np.abs(fp.P).max())
    assert np.allclose(
        ours.log_likelihood, [f.log_likelihood for f in filters], rtol=1e-8, atol=1e-8
    )


def _pure_python(monkeypatch):
    """Replace every compiled function of hawt_fdi_imm.imm by its uncompiled Python (.py_func)."""
    for name, obj in vars(imm_module).items():
        if hasattr(obj, "py_func"):
            monkeypatch.setattr(imm_module, name, obj.py_func)


def _drive(imm, u, y, valid):
    mus, xs = [], []
    for k in range(len(y)):
        imm.step(u[k], y[k], u[k + 1], valid[k])
        mus.append(imm.mu.copy())
        xs.append(np.concatenate([imm.X.ravel(), imm.P.ravel(), imm.log_likelihood]))
    return np.array(mus), np.array(xs)


def _random_models(rng, N, n=4, m=2, p=1):
    models = []
    for _ in range(N):
        A = rng.standard_normal((n, n))
        A *= 0.95 / max(abs(np.linalg.eigvals(A)))
        G = rng.standard_normal((n, n))
        H = rng.standard_normal((m, m))
        models.append(
            SimpleNamespace(
                A=A,
                B=rng.standard_normal((n, p)),
                C=rng.standard_normal((m, n)),
                D=rng.standard_normal((m, p)),
                Q=0.1 * G @ G.T,
                R=0.1 * H @ H.T + 0.05 * np.eye(m),
            )
        )
    return models


@pytest.mark.parametrize("likelihood", ["norm", "determinant"])
@pytest.mark.parametrize("source", ["random", "gain", "delay"])
@pytest.mark.parametrize("N", [2, 3])
def test_compiled_equals_pure_python(cfg, monkeypatch, source, N, likelihood):
    """The numba-compiled cycle gives the numbers of the same functions run as plain Python
    (.py_func), with masked rows, NaN rows, prediction-only cycles and a rejected mode: the mode
    probabilities to 1e-12; x, P and log L (relative to max(1, |.|)) within the componentwise
    rounding bound of one time update, 2 n eps |A||P||A^T| / max(1, |A P A^T + Q|) (Higham's
    gamma_2n; the contractive filter does not pile it up). The real banks are badly scaled
    (|A| ~ 2e5, cond(A) ~ 6e11): that ratio is ~1.5e3 there, so the last digits of the two
    differ with the CPU's BLAS kernel (1.8e-12 measured: 0.25 of the bound)."""
    rng = np.random.default_rng(N)
    if source == "random":
        models = _random_models(rng, N)
    else:
        values = (1.0, 2 / 3, 1 / 3) if source == "gain" else (0.2, 0.3, 0.4)
        models = list(build_bank(cfg, source, values[:N]).models)
    if N == 3:  # a mode whose residual covariance is not positive definite: always rejected
        models[2] = SimpleNamespace(**{**vars(models[2]), "R": -1e6 * np.eye(2)})
    K = 150
    u, y = _inputs(K, 2, seed=N)
    y = y + 0.03 * np.sin(0.2 * np.arange(K))[:, None]
    valid = np.ones((K, 2), dtype=bool)
    valid[20:30, 0] = False
    valid[40:45] = False
    y[60, 1] = np.nan
    kw = dict(pi11=0.98, prob_floor=1e-6, P0=np.eye(models[0].A.shape[0]), likelihood=likelihood)
    compiled = _make_imm(models, kw)
    mu_c, s_c = _drive(compiled, u, y, valid)
    _pure_python(monkeypatch)
    pure = _make_imm(models, kw)
    mu_p, s_p = _drive(pure, u, y, valid)
    assert np.max(np.abs(mu_c - mu_p)) < 1e-12
    fin = np.isfinite(s_p)
    assert np.array_equal(fin, np.isfinite(s_c))
    scale = np.maximum(1.0, np.abs(s_p[fin]))
    n = models[0].A.shape[0]
    tol = 2 * n * np.finfo(float).eps * _time_update_cancellation(models, s_c, N * n)
    assert tol < 1e-11  # not blind: 8e-15 for the random models, 7e-12 for the real banks
    assert np.max(np.abs(s_c[fin] - s_p[fin]) / scale) < tol
    assert compiled.counters == pure.counters
    assert compiled.counters["prediction_only"] == 5 and compiled.counters["rows_skipped"] == 11
    assert np.ptp(mu_c[:, 0]) > 0.05  # the run moved the probabilities
    if N == 3:
        assert compiled.counters["mode_update_rejected"] == compiled.counters["updates"]
        assert np.all(mu_c[50:, 2] < 2e-6)


def _time_update_cancellation(models, states, nx):
    """max over the cycles and modes of |A||P||A^T| / max(1, |A P A^T + Q|), elementwise, from
    the P(k|k) of each row of ``states`` (_drive's [X, P, log L], X of nx elements)."""
    n = models[0].A.shape[0]
    worst = 1.0
    for row in states:
        for j, m in enumerate(models):
            P = row[nx + j * n * n : nx + (j + 1) * n * n].reshape(n, n)
            if not np.all(np.isfinite(P)):
                continue
            bound = np.abs(m.A) @ np.abs(P) @ np.abs(m.A).T
            value = np.maximum(1.0, np.abs(m.A @ P @ m.A.T + m.Q))
            worst = max(worst, float(np.max(bound / value)))
    return worst


def _make_imm(models, kw):
    """IMM with the rejected-mode override applied to R after the construction check."""
    bad = [j for j, m in enumerate(models) if np.min(np.linalg.eigvalsh(m.R)) <= 0]
    good = [
        m if j not in bad else SimpleNamespace(**{**vars(m), "R": np.eye(2)})
        for j, m in enumerate(models)
    ]
    imm = IMM(good, **kw)
    for j in bad:  # bypass the construction check: S = C P C' + R is then indefinite
        imm.model[6][j] = models[j].R
    return imm


# ---------------------------------------------------------------- masks and robustness
def test_missing_rows_and_prediction_only(gain_bank):
    imm = IMM(gain_bank.models, pi11=0.99, prob_floor=1e-6)
    imm.step(0.01, [0.001, 0.002], 0.01)
    imm.predict(0.01)
    cbar = imm.mu.copy()
    mu = imm.update([np.nan, np.nan], 0.01)
    assert np.array_equal(mu, cbar) and imm.counters["prediction_only"] == 1
    imm.predict(0.01)
    P_before = imm.P.copy()
    imm.update([0.001, np.nan], 0.01)  # rotor speed only
    assert imm.counters["rows_skipped"] == 1
    assert np.all(np.isfinite(imm.P)) and not np.allclose(imm.P, P_before)
    # same as a filter built with the rotor-speed row only
    assert np.isclose(imm.mu.sum(), 1.0)


def test_probability_floor_lets_a_mode_come_back():
    models = [_model(a=0.5, b=1.0), _model(a=0.5, b=3.0)]
    imm = IMM(models, pi11=1.0, prob_floor=1e-4)  # no transitions at all: only the floor
    x = np.zeros(2)
    for _k in range(200):  # truth: model 0 with u = 1
        imm.step(1.0, models[0].C @ x, 1.0)
        x = models[0].A @ x + models[0].B[:, 0]
    assert imm.mu[1] == pytest.approx(1e-4, rel=1e-3)
    for _k in range(200):  # truth switches to model 1
        imm.step(1.0, models[1].C @ x, 1.0)
        x = models[1].A @ x + models[1].B[:, 0]
    assert imm.mu[1] > 0.99


@pytest.mark.slow
@pytest.mark.parametrize(
    "n", [100_000, pytest.param(1_000_000, marks=pytest.mark.soak, id="1e6-soak")]
)
def test_many_steps_stay_finite(gain_bank, n):
    """The real gain bank (badly scaled model), many cycles of a cheap synthetic input, with
    outliers and a dropout every 50 000 cycles. `make test`: 10^5 cycles (~3 s); `make soak`:
    10^6 (~30 s); HAWT_IMM_SHORT=1 shortens the soak to 2.5e5."""
    imm = IMM(gain_bank.models, pi11=0.999, prob_floor=1e-6)
    rng = np.random.default_rng(7)
    if n > 250_000 and os.environ.get("HAWT_IMM_SHORT") == "1":
        n = 250_000
    Y = (rng.standard_normal((4096, 2)) * [0.006, 0.011]).tolist()
    U = (0.03 * np.sin(0.05 * np.arange(4096))).tolist()
    u_prev = 0.0
    for k in range(n):
        j = k & 4095
        u = U[j]
        if k % 50_000 == 49_999:  # outliers and a dropout once in a while
            imm.step(u_prev, [1e3, -1e3], u)
            imm.step(u, [np.nan, np.nan], u)
        imm.step(u_prev, Y[j], u)
        u_prev = u
    assert (
        np.all(np.isfinite(imm.mu))
        and np.isclose(imm.mu.sum(), 1.0)
        and imm.mu.min() >= 1e-6 * 0.999
    )
    assert np.all(np.isfinite(imm.X)) and np.all(np.isfinite(imm.P))
    for P in imm.P:
        assert np.allclose(P, P.T) and np.min(np.linalg.eigvalsh(P)) > -1e-9 * np.abs(P).max()
    assert imm.counters["updates"] >= n


def test_bench_runs_and_agrees_with_filterpy():
    """The benchmark's two IMMs compute the same probabilities (its speed is for bench/)."""
    res = bench_imm(n_steps=300)
    for N in (2, 3):
        r = res[f"{N}_modes"]
        assert r["max_abs_mu_difference"] < 1e-8
        assert r["ours_us_per_step"] > 0.0 and r["filterpy_us_per_step"] > 0.0
