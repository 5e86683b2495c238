"""The adaptive detectors (issue 10): online fault-free models on data whose answer is known."""

import math

import numpy as np
import pytest
from hawt_common.config import defaults, load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.adaptive_cusum import AdaptiveCusum, BlockMoments, siegmund_threshold
from hawt_fdi_common.alarm import ERROR, OK
from hawt_fdi_common.ar_whitener import ARWhitener
from hawt_fdi_common.cusum import siegmund_arl
from hawt_fdi_common.detectors import AdaptiveGainDetector
from hawt_fdi_common.run import make_estimator, run_estimator
from hawt_fdi_common.schema import ADAPTIVE
from hypothesis import given, settings
from hypothesis import strategies as st

TS = 0.1


def _ar1(n, rho, sd, seed):
    rng = np.random.default_rng(seed)
    x = np.empty(n)
    prev = 0.0
    for k, e in enumerate(rng.normal(0.0, sd, n)):
        prev = rho * prev + e
        x[k] = prev
    return x


def test_siegmund_threshold_inverts_the_arl():
    for drift, sd, arl0 in ((-0.5, 1.0, 1e6), (-0.05, 0.3, 3.6e7), (-2.0, 2.0, 1e4)):
        h = siegmund_threshold(arl0, drift, sd)
        assert siegmund_arl(h, drift, sd) == pytest.approx(arl0, rel=1e-6)
    with pytest.raises(ValueError, match="drift < 0"):
        siegmund_threshold(1e6, 0.1, 1.0)


def test_block_moments_estimate_the_long_run_variance_of_an_ar1():
    """AR(1) with rho = 0.8, innovation sd 1: long-run variance 1 / (1 - rho)^2 = 25 (the variance
    of the sequence is only 2.8); the batch means find it within 20 %, the mean within 0.1."""
    x = _ar1(200_000, 0.8, 1.0, seed=3) - 0.3
    m = BlockMoments(0.0, 1.0, block=100, memory=200_000, prior_blocks=1.0)
    for v in x:
        m.add(v)
    assert m.lrv == pytest.approx(25.0, rel=0.2)
    assert m.drift == pytest.approx(-0.3, abs=0.1)


@pytest.mark.parametrize("sd", [0.004, 0.008, 0.016])
def test_whitener_learns_the_innovation_level_within_20_percent(sd):
    """sigma_hat - 1 an AR(2) process (the default point's coefficients) with innovation sd
    ``sd``: the online estimate of that noise level converges to it within 20 %, the
    coefficients to theirs, whatever the prior (6.2e-3)."""
    rng = np.random.default_rng(7)
    wh = ARWhitener(shift=1 / 3, nominal=1.0, memory=18_000, clip=4.0)
    e1 = e2 = 0.0
    for r in rng.normal(0.0, sd, 40_000):
        e = 0.95 * e1 + 0.03 * e2 + r
        _, item = wh.statistic(1.0 + e)
        wh.learn(item)
        e2, e1 = e1, e
    assert math.sqrt(wh.var) == pytest.approx(sd, rel=0.2)
    assert wh.coefficients[0] + wh.coefficients[1] == pytest.approx(0.98, abs=0.01)


def _synthetic_sigma(n, sd, seed, shift_at=None, shift=1 / 3):
    rng = np.random.default_rng(seed)
    e1 = e2 = 0.0
    out = np.empty(n)
    for k, r in enumerate(rng.normal(0.0, sd, n)):
        e = 0.9 * e1 + 0.08 * e2 + r
        e2, e1 = e1, e
        out[k] = 1.0 + e - (shift if shift_at is not None and k >= shift_at else 0.0)
    return out


def _detector(mtbfa_hours=1000.0):
    return AdaptiveGainDetector(
        shift=1 / 3,
        Ts=TS,
        threshold_clear=0.9,
        hold=0.5,
        warmup_s=30.0,
        adaptive=dict(defaults(ADAPTIVE), mtbfa_hours=mtbfa_hours),
    )


@pytest.mark.parametrize("sd", [0.006, 0.012])
def test_statistic_keeps_its_fault_free_distribution_when_the_intensity_doubles(sd):
    """Fault-free sigma_hat with the noise level of the default point and twice it: after the
    detector has learnt the conditions, the whitened residual w it feeds the CUSUM is N(0, 1)-like
    (mean 0 +- 0.05, std 1 +- 0.1) and 5 h give no alarm at a 10 h design MTBFA (P ~ 0.6 of one
    if the threshold did not follow the doubled intensity: it is the same one then)."""
    det = _detector(mtbfa_hours=10.0)
    sigma = _synthetic_sigma(180_000, sd, seed=int(sd * 1e4))
    w, levels = [], []
    for k, s in enumerate(sigma):
        levels.append(det.update(k * TS, s, 1.0).level)
        w.append(det.whitener.last_w)
    w = np.array(w[36_000:])
    assert abs(w.mean()) < 0.05 and w.std() == pytest.approx(1.0, abs=0.1)
    assert max(levels[36_000:]) < ERROR


def test_fault_detected_fast_and_the_alarm_stands():
    """A 1/3 mean drop after an hour of learning: ERROR within 3 s, at most one rise in the
    episode, no clearing while the fault stands; then the fault goes away and the alarm clears
    on evidence."""
    n0 = 36_000
    sigma = _synthetic_sigma(n0 + 3000, 0.006, seed=5, shift_at=n0)
    sigma = np.concatenate([sigma, _synthetic_sigma(3000, 0.006, seed=6)])
    det = _detector()
    levels = np.array([det.update(k * TS, s, 1.0).level for k, s in enumerate(sigma)])
    assert levels[:n0].max() < ERROR
    first = n0 + int(np.argmax(levels[n0:] == ERROR))
    assert (first - n0) * TS <= 3.0
    assert (levels[first : n0 + 3000] == ERROR).all()
    episode = levels[n0 - 1 : n0 + 3000]  # one rise in the fault episode (WARN, then ERROR)
    assert np.count_nonzero((episode[1:] != OK) & (episode[:-1] == OK)) <= 1
    assert levels[-1] == OK


def test_an_absurd_sample_alone_cannot_raise_an_alarm():
    det = _detector()
    sigma = _synthetic_sigma(20_000, 0.006, seed=9)
    sigma[15_000] = -1e9
    levels = [det.update(k * TS, s, 1.0).level for k, s in enumerate(sigma)]
    assert max(levels) < ERROR


def _cusum(n, **kw):
    """An adaptive CUSUM of n hypotheses with the unit drift -0.5, unit variance prior."""
    args = dict(
        mtbfa_samples=1e6, drift=-0.5, lrv=1.0, memory=10_000, block=10, prior_blocks=50,
        clip=6.0, max_pending=1000, clear_hold_s=1.0, warmup_s=0.0,
    )  # fmt: skip
    return AdaptiveCusum(n, **{**args, **kw})


def test_delayed_commit_keeps_a_fault_out_of_the_model():
    """The samples that raise an alarm never enter the fault-free model."""
    c = _cusum(1)
    rng = np.random.default_rng(2)
    for k in range(3000):
        c.update(k * TS, [rng.normal(-0.5, 1.0)], True)
    drift = c.drift[0]
    for k in range(3000, 3400):
        c.update(k * TS, [rng.normal(+1.0, 1.0)], False)
    assert c.level == ERROR and c.drift[0] == pytest.approx(drift, abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("ti", [0.1, 0.2])
def test_kf_whitened_residual_is_unit_on_the_closed_loop(ti):
    """On the simulated closed loop at turbulence intensity 0.1 and 0.2 (a factor 2): the KF's
    default detector whitens sigma_hat to w with std 1 +- 0.15 and raises no alarm in 1 h."""
    cfg = load_scenario(
        None, ["duration=3600", "faults.gain.kind=none", f"wind.turbulence_intensity={ti}"]
    )
    est = make_estimator("kf", cfg)
    w = []
    out = run_estimator(est, simulate(cfg), lambda *a: w.append(est.detector.whitener.last_w))
    w = np.array(w[12_000:])
    assert w.std() == pytest.approx(1.0, abs=0.15)
    assert out.level.max() < ERROR


@pytest.mark.fuzz
@settings(deadline=None)
@given(
    st.lists(
        st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.none()),
        min_size=1,
        max_size=400,
    )
)
def test_any_statistic_sequence_keeps_the_cusum_finite(xs):
    """NaN, inf, huge or missing statistics: never a crash, a non-finite CUSUM or threshold."""
    c = _cusum(2, mtbfa_samples=1e5, drift=-0.3, memory=1000, block=5, prior_blocks=10,
                clip=4.0, max_pending=50, clear_hold_s=0.5)  # fmt: skip
    for k, x in enumerate(xs):
        level = c.update(0.1 * k, None if x is None else [x, -x], k % 3 == 0)
        assert level in (0, 1, 2)
        assert math.isfinite(c.g) and all(math.isfinite(h) and h > 0 for h in c.h)


def _thresholds(est) -> list[float]:
    """The adaptive CUSUM thresholds [nats] of a KF or IMM estimator (they follow from the
    fault-free model it learnt)."""
    return [est.detector.h] if est.kind == "kf" else list(est._cusum.alarm.h)


@pytest.mark.parametrize("kind", ["kf", "imm_gain"])
def test_a_reinitialisation_keeps_the_learnt_model_and_a_reset_forgets_it(kind):
    cfg = load_scenario(None, ["duration=660", "faults.gain.kind=none", "seed=3"])
    run = simulate(cfg)
    rows = list(zip(run.stamps_ns.tolist(), run["rotor_speed"].tolist(),
                    run["acc_nodding"].tolist(), run["pitch_command"].tolist()))  # fmt: skip
    est = make_estimator(kind, cfg)
    prior = _thresholds(est)
    for r in rows[:6000]:
        est.advance(*r)
    learnt = _thresholds(est)
    assert learnt != pytest.approx(prior, rel=0.01)  # 10 min of wind taught it something
    for r in rows[6250:6260]:  # after a 25 s gap (> guard.gap_reset): a re-initialisation
        alarm = est.advance(*r)[1]
    assert est.counters["resets"] == 1 and alarm.fault_type == "input_gap"
    assert _thresholds(est) == learnt  # the wind did not change in 25 s: nor does its model
    est.reset()  # a full reset: the next data may be another turbine's
    assert _thresholds(est) == pytest.approx(prior, rel=1e-12)
