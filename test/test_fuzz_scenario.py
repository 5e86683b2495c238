"""Fuzzing the scenario documents: any file or tree is a scenario or a clear, named error.

load_scenario + preflight either return a validated scenario or raise ConfigError /
PreflightError whose message starts with the field (or the file, or the ``--set`` override) at
fault; never another exception and never a hang (a SIGALRM guard bounds every case).
"""

from __future__ import annotations

import math
import signal
from contextlib import contextmanager
from pathlib import Path

import pytest
import yaml
from hawt_bringup.preflight import PreflightError, preflight
from hawt_common.config import SCHEMA, ConfigError, load_scenario
from hawt_common.fields import leaves, moved_paths
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

pytestmark = pytest.mark.fuzz
GUARD_S = 20  # a case that takes this long counts as a hang


FIELDS = [path for path, _ in leaves(SCHEMA)]
MOVED = list(moved_paths(SCHEMA))  # old paths of moved fields: mapped to the new ones


def _spec(path: str):
    node = SCHEMA
    for part in path.split("."):
        node = node[part]
    return node


SECTIONS = sorted({p.rsplit(".", 1)[0] for p in FIELDS if "." in p})
NAMES = sorted({part for p in FIELDS for part in p.split(".")})


@contextmanager
def hang_guard():
    def fail(*_):
        raise AssertionError(f"scenario check did not finish within {GUARD_S} s")

    old = signal.signal(signal.SIGALRM, fail)
    signal.alarm(GUARD_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _named(msg: str) -> bool:
    """The message starts with a known field, an unknown field, the file or the override."""
    head = msg.split(":", 1)[0]
    if head.startswith(("scenario", "--set")):
        return True
    if "unknown field" in msg:
        return True
    return head in FIELDS or head in SECTIONS or head in SCHEMA


def check(path: Path | None, overrides: list[str] | None = None) -> dict | None:
    """Run the loader and preflight; assert the outcome is a scenario or a named user error."""
    with hang_guard():
        try:
            cfg = load_scenario(path, overrides)
            preflight(cfg)
        except (ConfigError, PreflightError) as exc:
            assert str(exc) and _named(str(exc)), str(exc)
            event(type(exc).__name__)  # make fuzz shows the outcomes (--hypothesis-show-statistics)
            return None
    event("accepted")
    assert isinstance(cfg, dict) and set(cfg) == set(SCHEMA)
    assert math.isfinite(cfg["duration"]) and cfg["duration"] > 0
    return cfg


FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 1e-308, 5e-324, math.nan, math.inf, -math.inf]),
)
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    FLOATS,
    st.text(max_size=12),
    st.sampled_from(["csv", "abrupt", "incipient", "mimo", "/wt01", "/wt-01", "cusum"]),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(NAMES), inner, max_size=4)
    ),
    max_leaves=12,
)
KEYS = st.one_of(st.sampled_from(NAMES), st.text(max_size=6), st.integers(-3, 3))
TREES = st.recursive(VALUES, lambda inner: st.dictionaries(KEYS, inner, max_size=5), max_leaves=30)

FUZZ_SETTINGS = settings(suppress_health_check=[HealthCheck.function_scoped_fixture])


def _write(tmp_path: Path, data: object) -> Path:
    p = tmp_path / "fuzz.yaml"
    p.write_text(yaml.safe_dump(data, allow_unicode=False))
    return p


@FUZZ_SETTINGS
@given(TREES)
def test_random_yaml_trees(tmp_path, tree):
    check(_write(tmp_path, tree))


@FUZZ_SETTINGS
@given(st.dictionaries(st.sampled_from(FIELDS), VALUES, min_size=1, max_size=4))
def test_random_values_for_schema_fields(tmp_path, fields):
    doc: dict = {}
    for path, value in fields.items():
        node = doc
        *parents, leaf = path.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    check(_write(tmp_path, doc))


@FUZZ_SETTINGS
@given(st.sampled_from(FIELDS), st.one_of(FLOATS, st.integers(-(2**70), 2**70)))
def test_every_numeric_field_accepts_or_names_itself(tmp_path, path, value):
    doc: dict = {}
    node = doc
    *parents, leaf = path.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[leaf] = value
    check(_write(tmp_path, doc))


@FUZZ_SETTINGS
@given(st.binary(max_size=400))
def test_random_bytes(tmp_path, data):
    p = tmp_path / "fuzz.yaml"
    p.write_bytes(data)
    check(p)


@FUZZ_SETTINGS
@given(st.text(max_size=200))
def test_random_text(tmp_path, text):
    p = tmp_path / "fuzz.yaml"
    p.write_text(text, encoding="utf-8", errors="surrogatepass")
    check(p)


@FUZZ_SETTINGS
@given(st.lists(st.tuples(st.sampled_from(FIELDS + MOVED), st.text(max_size=16)), max_size=3))
def test_random_overrides(tuples):
    check(None, [f"{k}={v}" for k, v in tuples])


NUMERIC = [p for p in FIELDS if isinstance(_spec(p).default, float)]
FACTORS = [0.0, -1.0, 1e-6, 0.1, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e6, 1e300, math.nan]


@FUZZ_SETTINGS
@given(st.dictionaries(st.sampled_from(NUMERIC), st.sampled_from(FACTORS), min_size=1, max_size=3))
def test_perturbed_defaults_reach_preflight(tmp_path, factors):
    """Scaled defaults: most documents pass the schema, so preflight sees absurd magnitudes."""
    doc: dict = {"estimators": {k: {"enabled": True} for k in ("kf", "imm_gain", "imm_delay")}}
    for path, factor in factors.items():
        node = doc
        *parents, leaf = path.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = _spec(path).default * factor
    check(_write(tmp_path, doc))


def test_the_default_scenario_passes_the_fuzz_property():
    cfg = load_scenario(None)
    preflight(cfg)
    assert set(cfg) == set(SCHEMA)
