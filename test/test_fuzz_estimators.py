"""Fuzzing the estimators' inputs (hypothesis): any float, any stamp order, wrong names.

Properties, for every registered kind (on the inputs it reads): no exception; every output
finite; the alarm is never OK while the sample was refused (stamp, bounds or gate); after the bad
input stops, the estimator is back to normal operation (its alarm no longer ``input_invalid`` /
``estimator_reset``) within a bounded number of samples. ``make fuzz`` runs these with the
"fuzz" profile (2500 examples per test); ``make test`` runs the "ci" profile's 25.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.alarm import OK
from hawt_fdi_common.guard import ESTIMATOR_RESET, INPUT_INVALID, Guard, GuardSettings
from hawt_fdi_common.inputs import CORE_INPUTS, INPUTS
from hawt_fdi_common.pairing import Pairer
from hawt_fdi_common.registry import kind_names
from hawt_fdi_common.run import make_estimator
from hypothesis import given
from hypothesis import strategies as st

from hawt_fdi_common import registry

pytestmark = pytest.mark.fuzz

HEALTH = (INPUT_INVALID, ESTIMATOR_RESET)
WARM = 60  # clean samples before the bad segment (6 s: the gate applies after 5 s)
AFTER = 150  # clean samples after it
# samples within which the health alarm must be gone: a plausible but wrong command is not
# gated (it is an input), so the filter may need max_gated (20) samples to be declared diverged,
# then reconverge_time (50 samples): the bound is 100 (10 s)
RECOVERY = 100
REFUSED = ("rejected_inputs", "rejected_stamps", "gated")

_CACHE: dict[str, object] = {}


def _setup():
    if "rows" not in _CACHE:
        cfg = load_scenario(None, ["duration=60", "faults.gain.kind=none", "seed=3"])
        run = simulate(cfg)
        _CACHE["cfg"], _CACHE["run"] = cfg, run
        _CACHE["values"] = np.column_stack([run[i.name] for i in CORE_INPUTS]).tolist()
        _CACHE["dt"] = int(round(cfg["sample_time"] * 1e9))
    return _CACHE["cfg"], _CACHE["values"], _CACHE["dt"]


def _rows(kind):
    """The clean run's rows of the inputs of ``kind`` (its registered order)."""
    _setup()
    run = _CACHE["run"]
    return np.column_stack([run[i.name] for i in registry.get(kind).inputs]).tolist()


def _estimator(kind):
    if kind not in _CACHE:
        _CACHE[kind] = make_estimator(kind, _setup()[0])
    est = _CACHE[kind]
    est.reset()
    return est


ANY_FLOAT = st.one_of(
    st.floats(),  # NaN, +-inf, subnormals, +-1e308 ...
    st.sampled_from([1e308, -1e308, 5e-324, -0.0, math.nan, math.inf, -math.inf, 1e6, -1.0]),
    st.floats(-3.0, 3.0),
)
STAMP_MOVES = st.one_of(
    st.just(("next", 1)),
    st.just(("dup", 0)),
    st.tuples(st.just("back"), st.integers(1, 10_000)),
    st.tuples(st.just("gap"), st.integers(2, 500)),
    st.tuples(st.just("jump"), st.sampled_from([10**15, -(10**15), 10**18, -(10**18)])),
    st.tuples(st.just("abs"), st.integers(-(2**62), 2**62)),
)
# one bad sample: the stamp move, then each value either the clean one (None) or any float (as
# many as the most inputs any kind reads; a kind uses its first ones)
EVENT = st.tuples(
    STAMP_MOVES,
    *[st.one_of(st.none(), ANY_FLOAT) for _ in INPUTS],
)


def _stamp(move, clean_stamp, dt):
    kind, n = move
    if kind == "next":
        return clean_stamp
    if kind == "dup":
        return clean_stamp - dt
    if kind == "back":
        return clean_stamp - n * dt
    if kind == "gap":
        return clean_stamp + n * dt
    if kind == "jump":
        return clean_stamp + n
    return n


def _check(est, stamp, row):
    before = sum(est.counters[k] for k in REFUSED)
    values, alarm, _ = est.advance(stamp, *row)
    assert all(math.isfinite(v) for v in values), (values, stamp, row)
    if sum(est.counters[k] for k in REFUSED) != before:
        assert alarm.level != OK, (alarm, stamp, row)
    return alarm


@pytest.mark.parametrize("kind", kind_names())
@given(events=st.lists(EVENT, min_size=1, max_size=40))
def test_any_input_no_crash_finite_honest_alarm_and_recovery(kind, events):
    _cfg, _, dt = _setup()
    clean = _rows(kind)
    est = _estimator(kind)
    for k in range(WARM):
        _check(est, k * dt, clean[k])
    k = WARM
    for move, *vals in events:
        row = [c if v is None else v for c, v in zip(clean[k], vals)]
        _check(est, _stamp(move, k * dt, dt), row)
        k += 1
    # the bad input stops: clean samples after the estimator's "now"
    start = max(k * dt, est.guard.window.now + dt)
    alarms = [_check(est, start + j * dt, clean[min(k + j, len(clean) - 1)]) for j in range(AFTER)]
    assert all(a.fault_type not in HEALTH for a in alarms[RECOVERY:]), [
        (j, a.fault_type) for j, a in enumerate(alarms) if a.fault_type in HEALTH
    ][-3:]


@pytest.mark.parametrize("fields", [3, 5])
@given(data=st.data())
def test_pairer_any_messages_in_stamp_order(fields, data):
    """The pairer never releases a stamp twice or out of order, nor far ahead of the last one,
    and the bulk path agrees with the per-message calls (the thesis's three inputs, and the
    diagnosis's five)."""
    message = st.tuples(st.integers(0, fields - 1), st.integers(-(2**62), 2**62), ANY_FLOAT)
    messages = data.draw(st.lists(message, max_size=60))
    ahead = 100 * 100_000_000
    one, bulk = Pairer(max_ahead_ns=ahead, fields=fields), Pairer(max_ahead_ns=ahead, fields=fields)
    released = [s[0] for kind, stamp, v in messages for s in one.add(stamp, kind, v)]
    assert released == sorted(set(released))
    kinds = np.array([m[0] for m in messages], np.int8)
    stamps = np.array([m[1] for m in messages], np.int64)
    vals = np.array([m[2] for m in messages], np.float64)
    got = [s for st_, _, _ in bulk.add_messages(kinds, stamps, vals) for s in st_.tolist()]
    assert got == released and bulk.counters == one.counters


@given(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT)
def test_guard_clean_passes_only_plausible_finite_values(rs, acc, pc):
    cfg = _setup()[0]
    g = Guard(GuardSettings.from_config(cfg), {}, "kf")
    out = g.clean(rs, acc, pc)
    for v in out[:3]:
        assert math.isnan(v) or (math.isfinite(v) and abs(v) <= 5.0)
    assert out[3] == sum(1 for v in (rs, acc, pc) if v == v) - sum(1 for v in out[:3] if v == v)
