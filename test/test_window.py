"""The window Kalman filter (6.3): the fast sliding solution equals the dense least-squares
solution of (6.38)-(6.41); bad input is counted, never a crash or a non-finite output."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hawt_common.config import ConfigError, load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import ERROR, OK
from hawt_fdi_common.run import make_estimator, run_estimator
from hawt_fdi_kf.window import WindowEstimator, WindowFilter, window_step


def _cfg(*extra: str, duration: float = 30.0) -> dict:
    return load_scenario(
        None,
        [
            f"duration={duration}",
            "faults.gain.kind=abrupt",
            "faults.gain.start=15",
            "faults.gain.value=0.6666666666666666",
            "faults.delay.kind=none",
            *extra,
        ],
    )


def _riccati(A, C, Q, R, iters=80_000):
    """P(k+1|k) of the Riccati recursion (6.5), iterated to its fixed point (slow: the plant's
    nearly undamped modes have little process noise)."""
    P = np.eye(A.shape[0])
    for _ in range(iters):
        S = C @ P @ C.T + R
        K = P @ C.T @ np.linalg.inv(S)
        P = A @ (P - K @ C @ P) @ A.T + Q
        P = 0.5 * (P + P.T)
    return P


_CACHE: dict[bytes, np.ndarray] = {}


def _riccati_cached(wm):
    key = wm.Q.tobytes() + wm.R.tobytes() + wm.A.tobytes()
    if key not in _CACHE:
        _CACHE[key] = _riccati(wm.A, wm.C, wm.Q, wm.R)
    return _CACHE[key]


class DenseWindow:
    """The thesis's algorithm written out: per sample the dense least-squares solution of (6.38)
    for the window (sigma unknown once the window is full, 1 before); the prior of the next
    window is x(s+1) of the one-step problem (6.37) at s with sigma-hat(k)."""

    def __init__(self, est: WindowEstimator) -> None:
        wm = est.model
        self.A, self.Bu, self.C, self.Du = wm.A, wm.Bu, wm.C, wm.Du
        self.Q, self.R, self.w, self.iw = wm.Q, wm.R, wm.w, wm.wind_index
        self.n, self.m = self.A.shape[0], self.C.shape[0]
        self.P = _riccati_cached(wm)
        self.prior = np.zeros(self.n)
        self.ys: list[np.ndarray] = []
        self.us: list[float] = []
        self.s = 0
        self.kappa = self._kappa = 1.0

    def _solve(self, ys, us, sigma):
        """Dense (6.38): returns xi = [x(s), ..., x(k+1), (sigma)]; sigma None = unknown."""
        n, m, nw = self.n, self.m, len(ys)
        ncol = (nw + 1) * n + (sigma is None)
        rows, rhs, wts = [], [], []
        Sp = np.linalg.cholesky(self.P)
        Rh, Qh = np.linalg.cholesky(self.R), np.linalg.cholesky(self.Q)
        F = np.zeros((n, ncol))
        F[:, :n] = np.eye(n)
        rows.append(F), rhs.append(self.prior), wts.append(Sp)
        for j, (y, u) in enumerate(zip(ys, us)):
            F = np.zeros((m, ncol))
            F[:, j * n : (j + 1) * n] = self.C
            r = y.copy()
            if sigma is None:
                F[:, -1] = self.Du * u
            else:
                r = r - self.Du * u * sigma
            rows.append(F), rhs.append(r), wts.append(Rh)
            F = np.zeros((n, ncol))
            F[:, j * n : (j + 1) * n] = self.A
            F[:, (j + 1) * n : (j + 2) * n] = -np.eye(n)
            r = np.zeros(n)
            if sigma is None:
                F[:, -1] = self.Bu * u
            else:
                r = r - self.Bu * u * sigma
            rows.append(F), rhs.append(r), wts.append(Qh)
        Linv_F = np.vstack([np.linalg.solve(L, F) for L, F in zip(wts, rows)])
        Linv_m = np.concatenate([np.linalg.solve(L, r) for L, r in zip(wts, rhs)])
        Qf, Rf = np.linalg.qr(Linv_F)  # (6.40)
        # its condition number with the columns scaled to unit norm (the states' units differ
        # by 1e5: QR's backward error is columnwise, so this is what bounds the solution's)
        rcond, _ = scipy.linalg.lapack.dtrcon(Rf / np.linalg.norm(Rf, axis=0), norm="1")
        self._kappa = 1.0 / rcond  # LAPACK's estimate of the 1-norm condition number
        return np.linalg.solve(Rf, Qf.T @ Linv_m)  # (6.41)

    def step(self, y: np.ndarray, u: float) -> tuple[float, float]:
        """One sample: (sigma-hat(k), wind x_w(k))."""
        self.ys.append(y.copy())
        self.us.append(u)
        ys, us = self.ys[self.s :], self.us[self.s :]
        full = len(ys) == self.w
        xi = self._solve(ys, us, None if full else 1.0)
        self.kappa = self._kappa  # of this window's problem, not of the predictor's below
        sigma = xi[-1] if full else 1.0
        xk = xi[(len(ys) - 1) * self.n : len(ys) * self.n]
        if full:  # the prior of the next window: the predictor x(s+1) of (6.37) at s
            x1 = self._solve(ys[:1], us[:1], sigma)
            self.prior = x1[self.n : 2 * self.n]
            self.s += 1
        return sigma, xk[self.iw]


@pytest.fixture(scope="module")
def run30():
    cfg = _cfg()
    return cfg, simulate(cfg)


@pytest.mark.parametrize("w", [5, 12, 25])
def test_fast_solution_equals_dense_least_squares(run30, w):
    cfg, run = run30
    cfg = load_scenario(None, [f"estimators.window.w={w}", "duration=30"])
    est = WindowEstimator.from_config(cfg)
    ref = DenseWindow(est)
    assert np.abs(est.model.P - ref.P).max() <= 1e-9 * np.abs(ref.P).max()
    ref.P = est.model.P  # the same prior covariance: the comparison is of the window solution
    n = 30 + w + 40  # the warm-up, the first slides and beyond
    for k in range(n):
        rs, acc, pc = run["rotor_speed"][k], run["acc_nodding"][k], run["pitch_command"][k]
        values, _, _ = est.advance(k * 100_000_000, float(rs), float(acc), float(pc))
        y = np.array([rs - est.Omega_bar, acc])
        sig, xw = ref.step(y, float(pc) - est.theta_bar)
        # Relative to the published (absolute) values, within 4 eps kappa: the problem is
        # ill-conditioned (cond P ~ 3e14; kappa, the column-scaled 1-norm cond of the dense R,
        # 2.5e7-6e8): the last digits of both move with the CPU's BLAS kernel, by up to
        # 0.27 eps kappa (sigma; OpenBLAS kernels Prescott to SkylakeX; the former fixed 1e-8
        # was exceeded on Nehalem, 2 threads). A wrong recursion (the next prior not predicted)
        # is off by ~1.
        tol = 4.0 * np.finfo(float).eps * ref.kappa
        assert tol < 1e-6  # not blind
        assert abs(values[2] - sig) <= tol * max(abs(sig), 1.0), k
        assert values[0] == pytest.approx(est.V_bar + xw, rel=tol), k


def test_compiled_kernel_equals_python_original(run30):
    cfg, run = run30
    est = WindowEstimator.from_config(cfg)
    a, b = WindowFilter(est.model), WindowFilter(est.model)
    for k in range(60):
        y = np.array([run["rotor_speed"][k] - est.Omega_bar, run["acc_nodding"][k]])
        if k == 40:
            y[1] = np.nan
        u = float(run["pitch_command"][k]) - est.theta_bar
        a.y[:], b.y[:] = y, y
        sa = a.step_u(u)
        sb = window_step.py_func(b.st, b.bufs, b.ubuf, b.cnt, b.wm, b.out, b.y, u)
        assert sa == sb
        np.testing.assert_allclose(a.out, b.out, rtol=1e-12, atol=1e-15)


def test_gain_fault_is_identified_and_alarmed():
    """Thesis 6.3.2, w = 25, q = 1e-3, Q_vw = 0.1: sigma-hat near 1 before the fault, near 2/3
    after; the filtered estimate (6.43) raises the alarm after the fault and not before."""
    cfg = _cfg(duration=60.0)
    run = simulate(cfg)
    out = run_estimator(make_estimator("window", cfg), run)
    sig, k = out.column("pitch_gain"), np.arange(len(out.level))
    assert abs(np.mean(sig[50:150]) - 1.0) < 0.1
    assert abs(np.mean(sig[300:]) - 2.0 / 3.0) < 0.1
    assert np.all(out.level[k < 150] == OK)
    assert np.any(out.level[k > 150] == ERROR)
    assert np.all(np.isfinite(out.values))
    # the reported standard deviations match the actual errors (wind within 1.5x, sigma 3x)
    err_w = np.std(out.column("wind_speed")[300:] - run["wind_speed"][300:])
    assert 1 / 1.5 < np.median(out.column("wind_speed_std")[300:]) / err_w < 1.5
    err_s = np.std(sig[300:] - run["pitch_gain"][300:])
    assert 1 / 3 < np.median(out.column("pitch_gain_std")[300:]) / err_s < 3
    # while the window fills sigma-hat is held at 1 and its std says it is unknown
    assert np.all(sig[: 25 - 1] == 1.0) and np.all(out.column("pitch_gain_std")[:24] >= 1e3)
    assert not out.updated[:24].any() and out.updated[24:].all()


def test_bad_input_is_counted_not_fatal(run30):
    cfg, run = run30
    est = WindowEstimator.from_config(cfg)
    for k in range(40):
        est.advance(k * 100_000_000, float(run["rotor_speed"][k]), float(run["acc_nodding"][k]),
                    float(run["pitch_command"][k]))  # fmt: skip
    pc = float(run["pitch_command"][40])
    v, alarm, ok = est.advance(40 * 100_000_000, float("nan"), 0.01, pc)
    assert alarm.fault_type == "input_invalid" and est.counters["missing_inputs"] == 1  # not OK
    assert ok and est.counters["rows_skipped"] == 1
    skipped = est.counters["skipped_updates"]  # the warm-up's (no sigma-hat before k = w - 1)
    assert skipped == est.model.w - 1
    v, _, ok = est.advance(41 * 100_000_000, None, float("inf"), pc)  # type: ignore[arg-type]
    assert not ok and est.counters["rows_skipped"] == 3
    assert est.counters["skipped_updates"] == skipped + 1
    v, _, _ = est.advance(42 * 100_000_000, float(run["rotor_speed"][42]), 0.0, float("nan"))
    assert est.counters["command_held"] == 1
    good, _, _ = est.advance(43 * 100_000_000, float(run["rotor_speed"][43]), 0.0, pc)
    v, alarm, ok = est.advance(42 * 100_000_000, float(run["rotor_speed"][43]), 0.0, pc)
    assert est.counters["stale_samples"] == 1 and not ok and v == good  # refused, not stepped
    assert alarm.fault_type == "input_invalid"
    v, alarm, ok = est.advance(44 * 100_000_000, 1e308, 1e308, pc)  # implausible: both rows
    assert not ok and np.all(np.isfinite(v)) and est.counters["rejected_inputs"] == 4  # None, inf
    assert est.counters["missing_inputs"] == 2  # the NaN rotor speed and command
    assert alarm.fault_type == "input_invalid"
    assert est.counters["resets"] == 0 and est.counters["non_finite_outputs"] == 0
    assert est.counters["samples"] == 46


def test_no_excitation_holds_sigma():
    """A constant command at the operating point: no information about sigma, sigma-hat held."""
    cfg = load_scenario(None, ["estimators.window.w=5", "noise.enabled=false"])
    est = WindowEstimator.from_config(cfg)
    for k in range(20):
        v, _, ok = est.advance(k, est.Omega_bar, 0.0, est.theta_bar)
    assert v[2] == 1.0 and not ok and est.counters["updates"] == 0


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ("estimators.window.w=1", "estimators.window.w"),
        ("estimators.window.w=2.5", "estimators.window.w"),
        ("estimators.window.Q_diag=[1,-1]", "estimators.window.Q_diag"),
        ("estimators.window.filter_gain=1.5", "estimators.window.filter_gain"),
    ],
)
def test_bad_parameters_are_refused_by_name(override, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_scenario(None, [override])


def test_bad_combinations_are_refused_by_name():
    cfg = load_scenario(None, ["estimators.window.Q_diag=[1,2,3]"])
    with pytest.raises(ConfigError, match=r"estimators\.window\.Q_diag.*10"):
        WindowEstimator.from_config(cfg)
    cfg = load_scenario(None, ["estimators.window.threshold.clear=0.7"])
    with pytest.raises(ConfigError, match=r"estimators\.window\.threshold\.clear"):
        WindowEstimator.from_config(cfg)


@pytest.mark.slow
def test_1e5_steps_stay_finite():
    """10^5 samples of noisy closed loop with NaN, inf and stale samples: finite outputs."""
    cfg = load_scenario(None, ["duration=2000", "faults.gain.start=1000"])
    run = simulate(cfg)
    est = WindowEstimator.from_config(load_scenario(None, ["estimators.window.w=30"]))
    rng = np.random.default_rng(3)
    rows = np.column_stack([run["rotor_speed"], run["acc_nodding"], run["pitch_command"]])
    n = 100_000
    for k in range(n):
        r = rows[k % len(rows)].copy()
        x = rng.random()
        if x < 0.01:
            r[rng.integers(3)] = (np.nan, np.inf, -np.inf)[rng.integers(3)]
        stamp = k * 100_000_000 - (100_000_000 if x > 0.995 else 0)
        v, _, _ = est.advance(stamp, *r.tolist())
        assert np.isfinite(v).all(), k
    assert est.counters["samples"] == n and est.counters["rows_skipped"] > 0
