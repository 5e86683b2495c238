"""The shared input guard: the issue's absurd-input probes through every estimator, innovation
gating, divergence and re-initialisation, stamp sanity, and the boundary checks of replay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_analysis.replay import replay
from hawt_bag.cdr import encode_imu, encode_joint_state
from hawt_common.config import ConfigError, load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import ERROR, OK, WARN, AlarmState
from hawt_fdi_common.guard import ESTIMATOR_RESET, INPUT_INVALID, Guard, GuardSettings, StampWindow
from hawt_fdi_common.inputs import CORE_INPUTS
from hawt_fdi_common.pairing import Pairer
from hawt_fdi_common.registry import kinds
from hawt_fdi_common.run import make_estimator

from hawt_bag import BagReader, BagWriter

HEALTH = (INPUT_INVALID, ESTIMATOR_RESET)
# the kinds on the thesis's three inputs, behind the shared guard (the diagnosis, on five, wraps
# a KF and is probed in test/test_diagnosis_estimator.py)
GUARDED = [k.kind for k in kinds() if k.inputs == CORE_INPUTS]
FAULT_T = 150.0
K0 = 1000  # the probe sample (t = 100 s), 50 s before the fault
S = 1_000_000_000


def _rows(run):
    cols = (run["rotor_speed"], run["acc_nodding"], run["pitch_command"])
    return [list(r) for r in zip(run.stamps_ns.tolist(), *(c.tolist() for c in cols))]


GAIN_RUN = ["duration=200", "faults.gain.value=0.6"]


@pytest.fixture(scope="module")
def runs():
    """(cfg, rows, fault type) per estimator kind: sigma 1 -> 0.6 at 150 s for the gain
    estimators, a 0.4 s delay at 150 s for imm_delay."""
    # the IMMs' fixed-threshold rules: these tests time the guard's re-raise in seconds, which
    # the adaptive IMM detectors (tens of seconds) cannot; the KF keeps its adaptive default
    fixed = ["estimators.imm_gain.detector=cusum", "estimators.imm_delay.detector=probability"]
    gain = load_scenario(None, [*GAIN_RUN, *fixed])
    delay = load_scenario(
        None, ["duration=200", "faults.gain.kind=none", "faults.delay.kind=abrupt", *fixed]
    )
    g, d = _rows(simulate(gain)), _rows(simulate(delay))
    # the SLS (6.4) with the thesis's tuning is too noisy to detect under standard noise (its
    # 6.4.2 conclusion, docs/results.md): its guard is tested on the noise-free closed loop, with
    # the command row (without it a restart mid-run cannot find the wind level again)
    sls = load_scenario(None, [*GAIN_RUN, "noise.enabled=false", "estimators.sls.R_scale=0.01",
                               "estimators.sls.command_row=true"])  # fmt: skip
    return {
        "kf": (gain, g, "pitch_gain"),
        "imm_gain": (gain, g, "pitch_gain"),
        "imm_delay": (delay, d, "pitch_delay"),
        "window": (gain, g, "pitch_gain"),
        "sls": (sls, _rows(simulate(sls)), "pitch_gain"),
    }


GATED = ("kf", "imm_gain", "imm_delay")  # the window solution has no one-step innovation gate


def probe(rows, name):
    """``rows`` with the issue's probe ``name`` at sample K0 (returns a copy)."""
    rows = [r[:] for r in rows]
    st = rows[K0][0]
    if name == "pitch_1e308":
        rows[K0][3] = 1e308
    elif name == "acc_1e200":
        rows[K0][2] = 1e200
    elif name.startswith("rotor_"):
        rows[K0][1] = float(name.removeprefix("rotor_"))
    elif name == "burst_20_rotor_1e308":
        for k in range(K0, K0 + 20):
            rows[k][1] = 1e308
    elif name == "acc_1e6":  # the Imu in frame base_link, x = 1e6 (frame checked at the boundary)
        rows[K0][2] = 1e6
    elif name == "old_burst":
        rows[K0:K0] = [[st - 200 * S + i * S // 10, 1.0, 0.0, 0.1] for i in range(1000)]
    elif name == "future_burst":
        rows[K0:K0] = [[st + 500 * S + i * S // 10, 1.0, 0.0, 0.1] for i in range(1000)]
    elif name == "three_at_1e6_s":
        rows[K0:K0] = [[1_000_000 * S, 1.0, 0.0, 0.1]] * 3
    elif name == "nan_and_inf":
        rows[K0][1:] = [math.nan, math.inf, -math.inf]
    return rows


PROBES = (
    "pitch_1e308",
    "acc_1e200",
    "rotor_-1",
    "rotor_1e3",
    "rotor_1e6",
    "burst_20_rotor_1e308",
    "acc_1e6",
    "old_burst",
    "future_burst",
    "three_at_1e6_s",
    "nan_and_inf",
)


def _detect(cfg, rows, kind, fault_type):
    est = make_estimator(kind, cfg)
    outs = [est.advance(*r) for r in rows]
    t = [r[0] * 1e-9 for r in rows]
    hits = [
        ti
        for ti, (_, a, _) in zip(t, outs)
        if FAULT_T <= ti < 1e5 and a.level == ERROR and a.fault_type == fault_type
    ]
    false = [ti for ti, (_, a, _) in zip(t, outs) if ti < FAULT_T and a.fault_type == fault_type]
    return est, outs, (hits[0] - FAULT_T) if hits else None, false


@pytest.fixture(scope="module")
def baseline(runs):
    """Detection delay of each estimator on the clean run."""
    return {k: _detect(cfg, rows, k, ft)[2] for k, (cfg, rows, ft) in runs.items()}


@pytest.mark.parametrize("kind", GUARDED)
@pytest.mark.parametrize("name", PROBES)
def test_probe_is_refused_shown_and_the_fault_still_detected(runs, baseline, kind, name):
    cfg, rows, fault_type = runs[kind]
    rows = probe(rows, name)
    est, outs, delay, false = _detect(cfg, rows, kind, fault_type)
    assert all(math.isfinite(v) for values, _, _ in outs for v in values)
    alarm = outs[K0][1]  # while it happens: never "OK, no fault"
    assert alarm.level >= WARN and alarm.fault_type == "input_invalid", alarm
    c = est.counters
    assert c["rejected_inputs"] + c["rejected_stamps"] >= 1 and c["resets"] == 0
    assert not false  # no (false) alarm of the fault type before the fault
    assert delay is not None
    if kind in ("imm_delay", "window", "sls"):  # no 5 s target (delay bank; the thesis's (6.43)
        assert delay <= baseline[kind] + 0.5  # low-pass alarm): as fast as on the clean run
    else:
        assert delay <= 5.0  # the target, sigma 1 -> 0.6
    assert outs[-1][1].fault_type == fault_type


def test_three_samples_at_1e6_s_do_not_make_later_samples_old(runs):
    cfg, rows, _ = runs["kf"]
    est = make_estimator("kf", cfg)
    outs = [est.advance(*r) for r in probe(rows, "three_at_1e6_s")]
    assert est.counters["rejected_stamps"] == 3
    assert all(updated for _, _, updated in outs[K0 + 3 : K0 + 100])
    assert outs[K0 + 3 + 20][1].fault_type == "none"  # back to the detector's verdict


@pytest.mark.parametrize("kind", GATED)
def test_plausible_outlier_is_gated_without_updating(runs, kind):
    """+0.3 rad/s on one rotor speed (50 sigma, inside the physical bounds) is gated: the
    estimates stay those of the clean run; without the gate the outlier moves them."""
    cfg, rows, _ = runs[kind]
    bad = [r[:] for r in rows]
    bad[K0][1] += 0.3
    wind = {}
    for label in ("clean", "gated", "ungated"):
        est = make_estimator(kind, cfg)
        if label == "ungated":
            est.guard.design_gates[:] = est.guard.gates[:] = [math.inf] * 4
        data = rows if label == "clean" else bad
        outs = [est.advance(*r) for r in data[: K0 + 5]]
        wind[label] = outs[K0 + 1][0][est.output_keys.index("wind_speed")]
        if label == "gated":
            assert est.counters["gated"] == 1 and outs[K0][1].fault_type == "input_invalid"
    assert abs(wind["gated"] - wind["clean"]) < 0.2 * abs(wind["ungated"] - wind["clean"])


@pytest.mark.parametrize("kind", GUARDED)
def test_divergence_reinitialises_and_reraises_the_standing_fault(runs, kind):
    cfg, rows, fault_type = runs[kind]
    est = make_estimator(kind, cfg)
    k_bad = 1600  # t = 160 s, 10 s into the fault
    outs = []
    for k, r in enumerate(rows):
        if k == k_bad:  # the filter state blown up
            if kind == "kf":
                est.kf.x[:] = 1e6
            elif kind == "window":
                est.filter.st[:] = 1e6
            elif kind == "sls":
                est.filter.prior[:] = 1e6
            else:
                est.imm.X[:] = 1e6
        outs.append(est.advance(*r))
    assert est.counters["diverged"] >= 1 and est.counters["resets"] >= 1
    assert outs[k_bad + 1][1].fault_type == "estimator_reset"
    assert all(a.level != OK for _, a, _ in outs[k_bad : k_bad + 20])
    again = next(k for k in range(k_bad + 1, len(outs)) if outs[k][1].fault_type == fault_type)
    assert outs[again][1].level >= WARN
    print(f"{kind}: the fault raised again {(again - k_bad) * cfg['sample_time']:.1f} s after")
    assert (again - k_bad) * cfg["sample_time"] <= 10.0
    assert all(math.isfinite(v) for values, _, _ in outs for v in values)


@pytest.mark.parametrize("kind", GUARDED)
def test_gate_rate_on_fault_free_noise(kind):
    cfg = load_scenario(None, ["duration=300", "faults.gain.kind=none", "seed=11"])
    est = make_estimator(kind, cfg)
    alarms = [est.advance(*r)[1] for r in _rows(simulate(cfg))]
    # design tail 1e-6 per sample: on 3000 samples more than 2 gated is a p < 1e-9 event
    assert est.counters["gated"] <= 2, est.counters
    assert est.counters["resets"] == 0 and est.counters["rejected_inputs"] == 0
    assert not any(a.fault_type in HEALTH for a in alarms)
    if kind != "sls":  # the SLS's sigma-hat under standard noise: false alarms (6.4.2)
        assert not any(a.level == ERROR for a in alarms)


@pytest.mark.parametrize("kind", GATED)
def test_gate_follows_a_doubled_sensor_noise(kind):
    """Sensor noise x 2 (the plant only; the filter keeps the nominal R): the fixed gate rejects
    about 1 % of ordinary samples, each a one-sample input_invalid WARN; the gate scaled by the
    innovations' own level rejects almost none (a p = 1e-6 design tail: at most the first
    minute's, before the level is learnt)."""
    gated = {}
    for adapt in (0.0, 60.0):
        cfg = load_scenario(None, ["duration=600", "faults.gain.kind=none", "seed=5",
                                   "noise.scale=2", f"guard.gate_adapt_time={adapt}"])  # fmt: skip
        est = make_estimator(kind, cfg)
        for r in _rows(simulate(cfg)):
            before = est.counters["gated"]
            alarm = est.advance(*r)[1]
            assert est.counters["gated"] == before or alarm.level >= WARN  # shown, not silent
        gated[adapt] = est.counters["gated"]
    assert gated[0.0] >= 20 and gated[60.0] <= 2, gated


def test_gate_level_is_the_innovations_mean_and_bounded_against_outliers():
    """NIS samples lam * chi2(2) (innovations lam times the model's S): the running level
    converges to lam; the gates are the design quantiles times max(1, lam), never tighter;
    an outlier moves the level by at most its bounded share; NaN is no evidence."""
    rng = np.random.default_rng(1)
    settings = GuardSettings.from_config(load_scenario(None))
    tau_samples = settings.gate_adapt_time / settings.Ts
    for lam in (0.5, 2.0, 4.0):
        g = Guard(settings, {}, "kf")
        for k, nis in enumerate(lam * rng.chisquare(2, size=int(10 * tau_samples))):
            g.observe_nis(0.1 * k, float(nis), 2, False)
        assert g.nis_level == pytest.approx(lam, rel=0.2)
        assert g.gates[2] == pytest.approx(g.design_gates[2] * max(1.0, g.nis_level))
        assert g.gates[1] >= g.design_gates[1]
    g.reinitialised(1e5)  # a health re-initialisation keeps the level (the conditions stay)
    assert g.nis_level == pytest.approx(lam, rel=0.2)
    before = g.nis_level
    g.observe_nis(1e6, 1e300, 2, False)
    assert g.nis_level - before <= g.design_gates[2] / 2 / tau_samples + 1e-12
    g.observe_nis(1e6, math.nan, 2, False)
    g.observe_nis(1e6, 3.0, 0, False)  # no row used: no evidence
    assert math.isfinite(g.nis_level)
    g.reset()  # a full reset forgets it: replay of a bag starts where a live node starts
    assert g.nis_level == 1.0 and g.gates == g.design_gates
    fixed = Guard(GuardSettings.from_config(load_scenario(None, ["guard.gate_adapt_time=0"])), {},
                  "kf")  # fmt: skip
    for k, nis in enumerate(4.0 * rng.chisquare(2, size=1000)):
        fixed.observe_nis(0.1 * k, float(nis), 2, False)
    assert fixed.gates == fixed.design_gates


def test_repeated_exceedances_lift_the_gate_until_quiet():
    """With gate_lift_window 1 s: one gated sample is an outlier; a second within 1 s is a
    change (an abrupt fault): the gate lifts, and re-arms after reconverge_time s without an
    exceedance."""
    g = Guard(GuardSettings.from_config(load_scenario(None, ["guard.gate_lift_window=1"])), {},
              "kf")  # fmt: skip
    g.gating = True
    big, small = 10.0 * g.design_gates[2], 1.0
    g.observe_nis(100.0, big, 2, True)
    assert g.active_gates is g.gates  # an isolated outlier: the gate stays
    g.observe_nis(105.0, big, 2, True)  # 5 s later: another isolated one
    assert g.active_gates is not None
    g.observe_nis(105.5, big, 2, True)  # 0.5 s later: repeated, a change
    assert g.active_gates is None and g.lifted
    g.observe_nis(106.0, big, 2, False)  # taken while lifted, still exceeding
    g.observe_nis(110.9, small, 2, False)
    assert g.lifted  # 4.9 s since the last exceedance
    g.observe_nis(111.0, small, 2, False)
    assert not g.lifted and g.active_gates is g.gates  # 5 s quiet: re-armed
    never = Guard(GuardSettings.from_config(load_scenario(None)), {}, "kf")  # the default
    for k in range(5):
        never.observe_nis(0.1 * k, big, 2, True)
    assert not never.lifted


@pytest.mark.parametrize("kind", ["kf", "imm_gain"])
def test_an_abrupt_fault_in_rough_wind_is_not_gated_away(kind):
    """gate_lift_window 1 s, sigma 1 -> 1/2 at turbulence intensity 0.25 (seed 8): the fault's
    first innovations exceed the gate again and again; the gate lifts after the second, so the
    estimator never resets and the fault's own alarm is the first ERROR (the default gate, which
    keeps rejecting them, resets the KF 7 times from 2 s after the onset on)."""
    cfg = load_scenario(None, ["duration=1100", "faults.gain.kind=abrupt", "faults.gain.value=0.5",
                               "faults.gain.start=900", "faults.delay.kind=none", "seed=8",
                               "wind.turbulence_intensity=0.25",
                               "guard.gate_lift_window=1"])  # fmt: skip
    est = make_estimator(kind, cfg)
    alarms = [(r[0] * 1e-9, est.advance(*r)[1]) for r in _rows(simulate(cfg))]
    assert est.counters["resets"] == 0 and est.counters["gated"] <= 4, est.counters
    first = next((a for t, a in alarms if a.level == ERROR), None)
    assert first is not None and first.fault_type == "pitch_gain", first


@pytest.mark.parametrize("kind", GATED)
def test_burst_of_plausible_wrong_samples_is_no_fault(kind):
    """20 rotor speeds 0.3 rad/s off (50 sigma, inside the bounds: a sensor offset for 2 s),
    fault-free: the default gate rejects them, the alarm says input_invalid and the filter
    re-initialises; no fault-type ERROR. (With gate_lift_window 1 s the burst entered the
    state: a false pitch_gain ERROR from the KF, pitch_delay from the delay IMM.)"""
    cfg = load_scenario(None, ["duration=200", "faults.gain.kind=none", "seed=3"])
    rows = _rows(simulate(cfg))
    for r in rows[K0 : K0 + 20]:
        r[1] += 0.3
    est = make_estimator(kind, cfg)
    alarms = [est.advance(*r)[1] for r in rows]
    assert all(a.level != OK for a in alarms[K0 : K0 + 20])
    faults = [a for a in alarms if a.level == ERROR and a.fault_type not in HEALTH]
    assert not faults, faults[0]


def test_rejection_turns_to_error_after_error_after_seconds(runs):
    cfg, rows, _ = runs["kf"]
    est = make_estimator("kf", cfg)
    rows = [r[:] for r in rows[:400]]
    for r in rows[100:200]:
        r[1] = -5.0  # 10 s of impossible rotor speeds
    alarms = [est.advance(*r)[1] for r in rows]
    assert alarms[100].level == WARN and alarms[100].fault_type == "input_invalid"
    assert alarms[125].level == ERROR and alarms[125].fault_type == "input_invalid"
    assert alarms[199].level == ERROR and alarms[250].fault_type != "input_invalid"


def test_stamp_window():
    c = {}
    w = StampWindow(100, 1000, 5, c, "stale", "rejected")
    assert w.admit(0) == 1 and w.admit(100) == 1
    assert [w.admit(s) for s in (10**12, 10**12, 10**12)] == [0, 0, 0]
    assert w.now == 100 and w.admit(200) == 1
    assert w.admit(200) == 0 and c["stale"] == 1 and c["rejected"] == 4
    # a bad first stamp: consistent later stamps re-synchronise at the start only
    w = StampWindow(100, 1000, 5, {}, "stale", "rejected")
    assert w.admit(10**12) == 1
    assert [w.admit(s) for s in range(100, 600, 100)] == [0, 0, 0, 0, 2]
    assert w.admit(600) == 1
    for s in range(700, 1300, 100):
        w.admit(s)
    assert [w.admit(s) for s in range(10**9, 10**9 + 1000, 100)] == [0] * 10  # not any more


def test_guard_clean_and_counters():
    cfg = load_scenario(None)
    counters = {}
    g = Guard(GuardSettings.from_config(cfg), counters, "kf")
    assert g.clean(1.2, 0.1, 0.1) == (1.2, 0.1, 0.1, 0)
    rs, acc, pc, bad = g.clean(1e308, -math.inf, math.nan)
    assert math.isnan(rs) and math.isnan(acc) and math.isnan(pc) and bad == 3
    assert counters["rejected_inputs"] == 2 and counters["missing_inputs"] == 1  # NaN: missing
    assert math.isnan(g.clean("x", 0.0, 0.1)[0]) and counters["rejected_inputs"] == 3
    # an input the estimator does not use (the SISO KF's acceleration) is no evidence lost
    siso = Guard(GuardSettings.from_config(cfg), {}, "kf", used=(True, False, True))
    assert siso.clean(1.2, math.nan, 0.1)[3] == 0 and siso.clean(1.2, 1e308, 0.1)[3] == 0
    assert siso.counters["missing_inputs"] == siso.counters["rejected_inputs"] == 0
    assert siso.clean(math.nan, 0.0, 0.1)[3] == 1 and siso.counters["missing_inputs"] == 1
    assert g.gates[1] == pytest.approx(23.93, abs=0.01)  # chi2(1) upper 1e-6 quantile
    alarm, reset = g.verdict(1.0, AlarmState(ERROR, "pitch_gain"), True, False, False)
    assert alarm.fault_type == "pitch_gain" and not reset  # a worse detector alarm wins


def test_guard_schema_refuses_bad_bounds():
    with pytest.raises(ConfigError, match=r"guard\.gain_min: expected below gain_max"):
        load_scenario(None, ["guard.gain_min=4.0"])
    with pytest.raises(ConfigError, match=r"guard\.gate_probability: expected a probability"):
        load_scenario(None, ["guard.gate_probability=0"])
    with pytest.raises(ConfigError, match=r"guard\.pitch_min: unknown field"):
        load_scenario(None, ["guard.pitch_min=-0.2"])  # the controller's range is the guard's


def test_pairer_drops_far_future_stamps():
    p = Pairer(max_ahead_ns=10 * S)
    for k in range(3):
        assert len(p.add_rotor_speed(k * S, 1.0) + p.add_tower_acceleration(k * S, 0.0)) == 0
        assert len(p.add_pitch_command(k * S, 0.1)) == 1
    for add in (p.add_rotor_speed, p.add_tower_acceleration, p.add_pitch_command):
        assert add(10**6 * S, 1.0) == []
    assert p.counters["dropped_future"] == 3 and p.last_released == 2 * S
    released = p.add_rotor_speed(3 * S, 1.0) + p.add_tower_acceleration(3 * S, 0.0)
    assert len(released + p.add_pitch_command(3 * S, 0.1)) == 1  # later samples are not "old"
    # the bulk path agrees
    q = Pairer(max_ahead_ns=10 * S)
    kinds = np.array([0, 1, 2] * 3, np.int8)
    stamps = np.repeat(np.array([0, 10**6 * S, S], np.int64), 3)
    got = [s for st, _, _ in q.add_messages(kinds, stamps, np.ones(9)) for s in st.tolist()]
    assert got == [0, S] and q.counters["dropped_future"] == 3


def test_replay_refuses_wrong_frame_and_joint_names(tmp_path):
    """An Imu in frame base_link with x = 1e6 and a JointState with another joint name are
    refused at the replay boundary: input_invalid on the alarm, finite outputs."""
    cfg = load_scenario(None, ["duration=30", "faults.gain.kind=none"])
    run = simulate(cfg)
    bag = tmp_path / "b"
    with BagWriter(bag) as w:
        topics = [
            ("measurements/rotor_speed", "sensor_msgs/msg/JointState"),
            ("measurements/tower_acceleration", "sensor_msgs/msg/Imu"),
            ("control/pitch_command", "sensor_msgs/msg/JointState"),
        ]
        for name, typ in topics:
            w.add_topic(f"/wt01/{name}", typ, "stream")
        for k, t in enumerate(run.stamps_ns.tolist()):
            joint = "generator" if k == 200 else "rotor"
            frame, x = ("base_link", 1e6) if k == 100 else ("tower_top", run["acc_nodding"][k])
            rs = encode_joint_state(t, "", [joint], velocity=[float(run["rotor_speed"][k])])
            w.write("/wt01/measurements/rotor_speed", t, rs)
            w.write("/wt01/measurements/tower_acceleration", t, encode_imu(t, frame, [x, 0, 0]))
            pc = encode_joint_state(t, "", ["blade_pitch"], position=[run["pitch_command"][k]])
            w.write("/wt01/control/pitch_command", t, pc)
    stats = replay(bag, "kf", cfg, tmp_path / "o")
    assert stats.counters["rejected_inputs"] == 2 and stats.samples == len(run.stamps_ns)
    with BagReader(tmp_path / "o") as r:
        alarms = [d for _, _, _, d in r.messages(["/wt01/fdi/kf/alarm"])]
        outs = [d for _, _, _, d in r.messages(["/wt01/fdi/kf/wind_speed"])]
    assert sum(b"input_invalid" in d for d in alarms) >= 2
    assert all(math.isfinite(np.frombuffer(d[4:12], "<f8")[0]) for d in outs)


def test_an_estimator_that_keeps_resetting_shows_error():
    cfg = load_scenario(None)
    g = Guard(GuardSettings.from_config(cfg), {}, "kf")  # error_after 2 s, reconverge_time 5 s
    ok = AlarmState(OK, "none")
    g.reinitialised(0.0)
    assert g.verdict(1.9, ok, False, False, False)[0].level == WARN
    assert g.verdict(2.0, ok, False, False, False)[0].level == ERROR  # one long re-convergence
    for t in (3.0, 4.0, 5.0, 6.0):  # a reset each second: one episode, from 0 s
        g.reinitialised(t)
        alarm = g.verdict(t + 0.5, ok, False, False, False)[0]
        assert (alarm.level, alarm.fault_type) == (ERROR, "estimator_reset")
        assert alarm.onset_time == 0.0
    assert g.verdict(11.0, ok, False, False, False)[0] == ok  # re-converged: the detector's
    g.reinitialised(20.0)  # a new episode
    assert g.verdict(20.5, ok, False, False, False)[0].level == WARN
