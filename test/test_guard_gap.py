"""Gaps in the stamps (samples lost on the way, e.g. a cut network link across hosts): every
estimator shows WARN ``input_gap`` with the gap's length, re-converges and clears, and still
detects the fault afterwards (a late but complete burst is the netns test's case)."""

from __future__ import annotations

import math

import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import ERROR, OK, WARN
from hawt_fdi_common.guard import INPUT_GAP
from hawt_fdi_common.run import make_estimator

FAULT_T = 150.0
K0 = 1000  # the first sample lost (t = 100 s)
LOST = 100  # 10 s of samples, the link cut of issue 14
KINDS = ("kf", "imm_gain", "imm_delay", "window")


def _rows(run):
    cols = (run["rotor_speed"], run["acc_nodding"], run["pitch_command"])
    return [list(r) for r in zip(run.stamps_ns.tolist(), *(c.tolist() for c in cols))]


@pytest.fixture(scope="module")
def runs():
    """(cfg, rows, fault type) per kind: sigma 1 -> 0.6 at 150 s, or a 0.4 s delay at 150 s."""
    fixed = ["estimators.imm_gain.detector=cusum", "estimators.imm_delay.detector=probability"]
    gain = load_scenario(None, ["duration=200", "faults.gain.value=0.6", *fixed])
    delay = load_scenario(
        None, ["duration=200", "faults.gain.kind=none", "faults.delay.kind=abrupt", *fixed]
    )
    g, d = _rows(simulate(gain)), _rows(simulate(delay))
    return {
        "kf": (gain, g, "pitch_gain"),
        "imm_gain": (gain, g, "pitch_gain"),
        "imm_delay": (delay, d, "pitch_delay"),
        "window": (gain, g, "pitch_gain"),
    }


def _run(cfg, rows, kind):
    est = make_estimator(kind, cfg)
    return est, [est.advance(*r) for r in rows]


@pytest.mark.parametrize("kind", KINDS)
def test_a_10_s_gap_warns_reconverges_and_the_fault_is_still_detected(runs, kind):
    cfg, rows, fault_type = runs[kind]
    cut = rows[:K0] + rows[K0 + LOST :]
    est, outs = _run(cfg, cut, kind)
    _, clean = _run(cfg, rows, kind)
    t = [r[0] * 1e-9 for r in cut]
    assert all(math.isfinite(v) for values, _, _ in outs for v in values)
    # before the gap: the detector's verdict, as on the uncut run
    assert outs[K0 - 1][1] == clean[K0 - 1][1] and outs[K0 - 1][1].level == OK
    first = outs[K0][1]  # the first sample after the gap: not "OK, no fault"
    assert first.level == WARN and first.fault_type == INPUT_GAP, first
    assert first.estimate == pytest.approx(LOST * 0.1)  # the gap's length [s]
    assert first.onset_time == pytest.approx(t[K0 - 1])  # the last sample before it
    assert "10.0 s" in first.message
    c = est.counters
    assert c["input_gaps"] == 1 and c["gap_samples"] == LOST
    # shown for reconverge_time s after the gap, then the detector's verdict again: OK
    reconverge = cfg["guard"]["reconverge_time"]
    shown = [ti for ti, (_, a, _) in zip(t, outs) if a.fault_type == INPUT_GAP]
    assert shown[0] == t[K0] and shown[-1] <= t[K0] + reconverge - 0.1 + 1e-6
    if kind != "imm_gain":  # (its false ERROR below, which wins over the WARN)
        assert shown[-1] == pytest.approx(t[K0] + reconverge - 0.1, abs=1e-6)
    after = [a for ti, (_, a, _) in zip(t, outs) if t[K0] + reconverge <= ti < FAULT_T]
    if kind == "imm_gain":  # restarted from its prior, the gain bank prefers sigma = 2/3 while
        # its wind state converges: a false ERROR 4-17 s after the gap (docs/across_hosts.md)
        late = [a for ti, (_, a, _) in zip(t, outs) if t[K0] + 20 <= ti < FAULT_T]
        assert late and all(a.level == OK for a in late)
    else:
        assert after and all(a.level == OK for a in after)
    # re-converged: the estimates are back with those of the uncut run 20 s after the gap
    k = K0 + 200
    j = k + LOST  # the same stamp in the uncut run
    assert cut[k][0] == rows[j][0]
    for a, b, key in zip(outs[k][0], clean[j][0], est.output_keys):
        if key in ("wind_speed", "pitch_gain", "pitch_delay"):
            assert a == pytest.approx(b, abs=0.05 if key != "wind_speed" else 0.3), key
    # and the fault is still raised
    hits = [ti for ti, (_, a, _) in zip(t, outs) if ti >= FAULT_T and a.level == ERROR]
    assert hits and outs[-1][1].fault_type == fault_type


@pytest.mark.parametrize("kind", ("kf", "imm_gain"))
def test_a_3_s_gap_is_bridged_and_shown(runs, kind):
    """Up to guard.gap_reset (5 s) the filter is not restarted: the IMM predicts across the gap,
    the KF steps over it; the gap is shown all the same, then the verdict is OK again."""
    cfg, rows, _ = runs[kind]
    cut = rows[:K0] + rows[K0 + 30 :]
    est, outs = _run(cfg, cut, kind)
    c = est.counters
    assert c["resets"] == 0 and c["input_gaps"] == 1 and c["gap_samples"] == 30
    assert c["gap_predictions"] == (30 if kind == "imm_gain" else 0)
    first = outs[K0][1]
    assert first.fault_type == INPUT_GAP and first.estimate == pytest.approx(3.0)
    t = [r[0] * 1e-9 for r in cut]
    after = [a for ti, (_, a, _) in zip(t, outs) if t[K0] + 5.0 <= ti < FAULT_T]
    assert after and all(a.level == OK for a in after)


def test_a_short_gap_is_counted_not_shown(runs):
    cfg, rows, _ = runs["kf"]
    est, outs = _run(cfg, rows[:K0] + rows[K0 + 3 :], "kf")  # 0.3 s < guard.gap_warn (0.5 s)
    assert est.counters["input_gaps"] == 1 and est.counters["gap_samples"] == 3
    assert all(a.fault_type != INPUT_GAP for _, a, _ in outs)


def test_gap_warn_is_in_the_schema():
    g = load_scenario(None)["guard"]
    assert (g["gap_warn"], g["gap_reset"], g["future_samples"]) == (0.5, 5.0, 3000)
    est, outs = _run(
        load_scenario(None, ["duration=30", "guard.gap_warn=20"]),
        [[k * 100_000_000, 1.2, 0.0, 0.1] for k in (*range(100), *range(200, 300))],
        "kf",
    )
    assert est.counters["gap_samples"] == 100
    assert all(a.fault_type != INPUT_GAP for _, a, _ in outs)  # 10 s < gap_warn 20 s
