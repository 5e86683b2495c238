"""The gain IMM without measurement noise (thesis 7.4, first experiment) and the likelihood's
normalisation |2 pi S| of table 7.1 (the thesis's matrix 2-norm or the determinant)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import ERROR
from hawt_fdi_common.run import run_estimator
from hawt_fdi_imm.estimator import MAX_GAP_SAMPLES, IMMEstimator
from hawt_fdi_imm.imm import IMM, IMMError, measurement_update
from hawt_thesis.experiment_catalog import EXPERIMENTS, scenario

K_FAULT = 500  # the experiment's abrupt sigma 1 -> 2/3 at t = 50 s


@pytest.fixture(scope="module")
def noise_free_run():
    """The 7.4 noise-free closed loop (R = 0.01 R_smn, Q_vw = 5, pi11 = 0.999), 90 s, seed 3."""
    cfg = scenario(EXPERIMENTS["imm-gain-nonoise"], seed=3, duration=90.0)
    assert cfg["noise"]["enabled"] is False
    return cfg, simulate(cfg)


def _mu_faulty(cfg, run, likelihood):
    cfg = {**cfg, "estimators": {**cfg["estimators"]}}
    cfg["estimators"]["imm_gain"] = {**cfg["estimators"]["imm_gain"], "likelihood": likelihood}
    est = IMMEstimator.from_config(cfg, "gain")
    assert est.imm.likelihood == likelihood
    return run_estimator(est, run).column("p_1")


def test_noise_free_gain_fault_is_identified(noise_free_run):
    """With the thesis's likelihood the bank switches to sigma = 2/3 within seconds of the fault
    and stays there; before the fault it stays on sigma = 1. With the Gaussian determinant the
    same bank on the same data stays on sigma = 1 (finding 2 of docs/results.md): the test tells
    the two apart."""
    cfg, run = noise_free_run
    mu = _mu_faulty(cfg, run, "norm")
    assert np.mean(mu[100:K_FAULT]) < 0.1  # no fault: nominal
    assert np.mean(mu[K_FAULT + 100 :]) > 0.9  # 10 s after the fault and later: sigma = 2/3
    assert np.min(mu[K_FAULT + 100 :]) > 0.5
    mu_det = _mu_faulty(cfg, run, "determinant")
    assert np.mean(mu_det[K_FAULT + 100 :]) < 0.5


def _random_model(rng, m):
    G = rng.standard_normal((3, 3))
    H = rng.standard_normal((m, m))
    return (
        rng.standard_normal((m, 3)),
        rng.standard_normal((m, 1)),
        0.1 * H @ H.T + 0.05 * np.eye(m),
        rng.standard_normal(3),
        G @ G.T + 0.1 * np.eye(3),
        rng.standard_normal(m),
        rng.standard_normal(1),
    )


@pytest.mark.parametrize("compiled", [True, False])
def test_likelihood_normalisations(compiled):
    """log L = -1/2 (nu' S^-1 nu + log |2 pi S|): |.| the determinant or the largest eigenvalue
    (the matrix 2-norm of 2 pi S); the same for one row; the state update does not depend on it."""
    rng = np.random.default_rng(5)
    update = measurement_update if compiled else measurement_update.py_func
    for m in (1, 2, 3):
        C, D, R, x, P, y, u = _random_model(rng, m)
        xn, Pn, ll_norm, ok, nis = update(C, D, R, x, P, y, u, True)
        xd, Pd, ll_det, ok_d, nis_d = update(C, D, R, x, P, y, u, False)
        assert ok and ok_d and nis == nis_d
        assert np.array_equal(xn, xd) and np.array_equal(Pn, Pd)
        S = C @ P @ C.T + R
        nu = y - C @ x - D @ u
        q = float(nu @ np.linalg.solve(S, nu))
        assert nis == pytest.approx(q, rel=1e-12)
        assert ll_det == pytest.approx(-0.5 * (q + np.linalg.slogdet(2 * np.pi * S)[1]), rel=1e-12)
        norm = np.linalg.norm(2 * np.pi * S, 2)
        assert ll_norm == pytest.approx(-0.5 * (q + math.log(norm)), rel=1e-12)
        if m == 1:
            assert ll_norm == pytest.approx(ll_det, rel=1e-12)
        else:
            assert ll_norm > ll_det or np.min(np.linalg.eigvalsh(2 * np.pi * S)) > 1.0


def test_unknown_likelihood_refused():
    model = SimpleNamespace(
        A=np.eye(2), B=np.ones((2, 1)), C=np.ones((1, 2)), D=np.zeros((1, 1)),
        Q=np.eye(2), R=np.eye(1),
    )  # fmt: skip
    with pytest.raises(IMMError, match="likelihood"):
        IMM([model, model], pi11=0.99, prob_floor=1e-6, likelihood="gauss")
    with pytest.raises(Exception, match="likelihood"):
        load_scenario(None, overrides=["estimators.imm_gain.likelihood=gauss"])


def test_long_gap_reinitialises_through_the_guard():
    """More than MAX_GAP_SAMPLES missing samples: the bank re-initialises through the guard, and
    the alarm says input_gap (the cause, with the gap's length) until the re-convergence time has
    passed; a shorter gap is bridged by predictions, and shown all the same."""
    cfg = load_scenario(None, overrides=["faults.gain.kind=none", "duration=60"], seed=2)
    run = simulate(cfg)
    est = IMMEstimator.from_config(cfg, "gain")
    rows = np.column_stack([run["rotor_speed"], run["acc_nodding"], run["pitch_command"]])
    gap = (200, 200 + MAX_GAP_SAMPLES + 10)
    alarms = {}
    for k, (stamp, row) in enumerate(zip(run.stamps_ns.tolist(), rows.tolist())):
        if gap[0] <= k < gap[1]:
            continue
        values, alarm, _ = est.advance(stamp, *row)
        assert all(math.isfinite(v) for v in values)
        alarms[k] = alarm
    c = est.counters
    assert c["resets"] == 1 and c["diverged"] == 0 and c["gap_predictions"] == 0
    after = alarms[gap[1]]
    assert after.fault_type == "input_gap" and after.level < ERROR
    assert after.estimate == pytest.approx((MAX_GAP_SAMPLES + 10) * cfg["sample_time"])
    reconverge = cfg["guard"]["reconverge_time"] / cfg["sample_time"]
    assert alarms[gap[1] + int(reconverge) - 2].fault_type == "input_gap"
    assert alarms[gap[1] + int(reconverge) + 2].fault_type == "none"
    # a gap within the limit is bridged by predictions, without a reset
    est2 = IMMEstimator.from_config(cfg, "gain")
    end = 200 + MAX_GAP_SAMPLES - 1
    for k, (stamp, row) in enumerate(zip(run.stamps_ns.tolist(), rows.tolist())):
        if not 200 <= k < end:
            _, alarm, _ = est2.advance(stamp, *row)
            shown = end <= k < end + reconverge
            assert alarm.fault_type == ("input_gap" if shown else "none"), k
    assert est2.counters["resets"] == 0 and est2.counters["gap_predictions"] == MAX_GAP_SAMPLES - 1
