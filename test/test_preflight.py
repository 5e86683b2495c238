"""Every check of a scenario runs before anything starts; a failed check creates nothing."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from hawt_bringup.preflight import PreflightError, preflight
from hawt_common.config import ConfigError, load_scenario
from hawt_controller.stability import closed_loop_cases, unstable_cases

from hawt_bringup.launch import launch

BAD_TRANSITION = "estimators.imm_gain.transition=[[0.5, 0.6], [0.5, 0.5]]"


def checked(path=None, overrides=()):
    cfg = load_scenario(path, list(overrides))
    preflight(cfg)
    return cfg


def test_default_scenario_passes_and_its_loop_is_stable():
    cfg = checked()
    cases = closed_loop_cases(cfg)
    assert [c.label for c in cases] == ["nominal", "faults.gain"]
    assert all(0.9 < c.radius < 1.0 for c in cases)


@pytest.mark.parametrize(
    "overrides, error, field",
    [
        (["turbine.J_r=0"], ConfigError, "turbine.J_r"),
        (["turbine.rho=-1.125"], ConfigError, "turbine.rho"),
        (["turbine.tau_g=0"], ConfigError, "turbine.tau_g"),
        (["turbine.k_d=-1"], ConfigError, "turbine.k_d"),
        (["turbine.m_t=1e400"], ConfigError, "turbine.m_t"),
        (["duration=1e12"], ConfigError, "duration: .*memory budget 4 GiB"),
        (["sample_time=1e-9"], ConfigError, "sample_time"),
        (["sample_time=1.7e299"], ConfigError, "sample_time"),  # found by the fuzzer
        (["namespace=/wt-01"], ConfigError, "namespace"),
        (["namespace=/wt01/"], ConfigError, "namespace"),
        (["namespace=/1wt"], ConfigError, "namespace"),
        (["controller.pitch_max=-1"], ConfigError, "controller.pitch_max"),
        (["controller.pitch_min=0.2"], ConfigError, "turbine.theta_p"),
        (["controller.rotor_speed_max=1.0"], ConfigError, "controller.rotor_speed_max"),
        (["controller.antiwindup_time=0.01"], ConfigError, "controller.antiwindup_time"),
        (["seed=100000000000000000000"], ConfigError, "seed"),
        (["estimators.imm_gain.values=[1.0, .inf]"], ConfigError, "estimators.imm_gain.values"),
        (["controller.K_PD=1e10"], PreflightError, "controller: expected a stable closed loop"),
        (["controller.K_PD=0"], PreflightError, "controller: expected a stable closed loop"),
        (["faults.gain.value=0.05"], PreflightError, r"faults\.gain \(sigma 0\.05"),
        ([BAD_TRANSITION], PreflightError, "estimators.imm_gain.transition"),
        (
            ["estimators.imm_gain.enabled=true", "estimators.imm_gain.values=[0.5, 0.3]"],
            PreflightError,
            "estimators.imm_gain.values",
        ),
        (["wind.source=csv", "wind.csv=/nonexistent/wind.csv"], PreflightError, "wind.csv"),
        (["wind.mean=1e300"], ConfigError, "wind.mean"),
        (
            ["estimators.kf.enabled=true", "estimators.kf.cusum.shift=1e9"],
            PreflightError,
            "estimators.kf: expected parameters the estimator can be built from",
        ),
    ],
)
def test_probe_is_refused_naming_the_field(overrides, error, field):
    if error is PreflightError and "imm_gain" in field:
        overrides = ["estimators.imm_gain.enabled=true", *overrides]
    pattern = field if any(ch in field for ch in "*\\") else re.escape(field)
    with pytest.raises(error, match=pattern):
        checked(None, overrides)


def test_unstable_loop_is_accepted_when_intended():
    cfg = checked(None, ["controller.K_PD=1e10", "controller.allow_unstable=true"])
    assert unstable_cases(cfg)


def test_incipient_drift_checks_the_values_on_the_way():
    cfg = load_scenario(None, ["faults.delay.kind=incipient", "faults.delay.value=1.0"])
    delays = [c.delay for c in closed_loop_cases(cfg) if c.label == "faults.delay"]
    assert len(delays) == 6 and delays[-1] == 1.0 and delays[0] > 0.2


@pytest.mark.parametrize(
    "text, match",
    [
        ("0,14\n1,14\n", "cover"),
        ("time,wind\n0,14\nx,15\n", "numeric|numbers"),
        ("0,14,1\n400,15,1\n", "2 columns"),
        ("0,14\n400,-1\n", "positive"),
    ],
)
def test_malformed_wind_csv_is_found_in_preflight(tmp_path, text, match):
    p = tmp_path / "wind.csv"
    p.write_text(text)
    with pytest.raises(PreflightError, match=f"wind.csv: .*({match})"):
        checked(None, ["wind.source=csv", f"wind.csv={p}"])


def test_binary_wind_csv_is_a_clear_error(tmp_path):
    p = tmp_path / "wind.csv"
    p.write_bytes(b"\xff\xfe\x00\x81garbage\x9c")
    with pytest.raises(PreflightError, match="wind.csv"):
        checked(None, ["wind.source=csv", f"wind.csv={p}"])


def test_binary_garbage_and_duplicate_keys_are_refused(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_bytes(b"duration: 10\n\xff\xd8\xff\xe0\x00\x10JFIF")
    with pytest.raises(ConfigError, match="expected UTF-8 text, found byte 0xff at offset 13"):
        load_scenario(p)
    p.write_text("duration: 10\nnoise:\n  enabled: true\nduration: 20\n")
    with pytest.raises(ConfigError, match="duplicate key 'duration' \\(first at line 1\\)"):
        load_scenario(p)
    p.write_text("faults:\n  gain: {kind: abrupt, kind: none}\n")
    with pytest.raises(ConfigError, match="duplicate key 'kind'"):
        load_scenario(p)
    p.write_text("base: &b {kind: abrupt}\n")  # anchors and merges still work (unknown field)
    with pytest.raises(ConfigError, match="base: unknown field"):
        load_scenario(p)
    p.write_text("1: 2\nduration: 10\n")
    with pytest.raises(ConfigError, match="1: unknown field"):
        load_scenario(p)
    p.write_text("[" * 5000 + "]" * 5000)
    with pytest.raises(ConfigError, match="scenario"):
        load_scenario(p)
    p.write_bytes(b"#" * (2 << 20))
    with pytest.raises(ConfigError, match="at most 1048576 bytes"):
        load_scenario(p)


def test_merge_keys_are_not_duplicates(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(
        "faults:\n  gain: &g {kind: abrupt, start: 100.0}\n  delay: {<<: *g, kind: none}\n"
    )
    assert load_scenario(p)["faults"]["delay"]["start"] == 100.0


@pytest.mark.parametrize(
    "overrides",
    [
        ["controller.K_PD=1e10"],
        [BAD_TRANSITION, "estimators.imm_gain.enabled=true"],
        ["wind.source=csv", "wind.csv=/nonexistent/wind.csv"],
    ],
)
def test_failed_check_creates_no_bag_directory(tmp_path, overrides):
    cfg = load_scenario(None, overrides)
    bag = tmp_path / "bags" / "run1"
    with pytest.raises(PreflightError):
        launch(cfg, record=bag)
    assert not (tmp_path / "bags").exists()


HAWT_LAUNCH = [sys.executable, "-m", "hawt_bringup.cli", "launch"]


@pytest.mark.slow
def test_cli_launch_refuses_without_traceback_or_directory(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("controller: {K_PD: 1.0e10}\n")
    bag = tmp_path / "bag"
    r = subprocess.run(
        [*HAWT_LAUNCH, "--scenario", str(p), "--record", str(bag)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert "controller" in r.stderr and "Traceback" not in r.stderr
    assert not bag.exists()
    p.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    r = subprocess.run(
        [*HAWT_LAUNCH, "--scenario", str(p), "--record", str(bag)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "UTF-8" in r.stderr and "Traceback" not in r.stderr
    assert not bag.exists()
