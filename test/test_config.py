"""Scenario validation: bad files are refused before anything starts, naming the field."""

from __future__ import annotations

import subprocess
import sys

import pytest
from hawt_common.config import ConfigError, load_scenario
from hawt_plant_sim.faults import FaultSchedule


@pytest.mark.parametrize(
    "overrides, field",
    [
        (["faults.gain.kind=abrub"], "faults.gain.kind"),
        (["noise.std_rotor_speed=-1"], "noise.std_rotor_speed"),
        (["duration=.nan"], "duration"),
        (["turbine.m_t=heavy"], "turbine.m_t"),
        (["estimators.kf.threshold.clear=0.7"], "estimators.kf.threshold.clear"),
        (["wind.source=csv"], "wind.csv"),
        (["seed=true"], "seed"),
    ],
)
def test_bad_field_is_named(overrides, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_scenario(None, overrides)


def test_unknown_field_and_bad_yaml(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("noise: {enabeld: true}\n")
    with pytest.raises(ConfigError, match=r"noise\.enabeld: unknown field"):
        load_scenario(p)
    p.write_text("duration: [1, \n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scenario(p)
    with pytest.raises(ConfigError, match="cannot read"):
        load_scenario(tmp_path / "missing.yaml")


def test_defaults_and_overrides():
    cfg = load_scenario(None, ["faults.gain.value=0.5", "duration=10"], seed=7)
    assert cfg["faults"]["gain"]["value"] == 0.5 and cfg["duration"] == 10.0 and cfg["seed"] == 7
    assert cfg["turbine"]["m_t"] == 4.9e5  # erratum applied
    with pytest.raises(ConfigError, match="unknown field"):
        load_scenario(None, ["faults.gain.valeu=0.5"])


def test_fault_schedules():
    ab = FaultSchedule("abrupt", 1.0, 2 / 3, 10.0, 60.0, 20.0)
    assert ab.at(9.9) == 1.0 and ab.at(10.0) == 2 / 3
    inc = FaultSchedule("incipient", 1.0, 0.5, 10.0, 20.0, 0.0)
    assert inc.at(20.0) == pytest.approx(0.75) and inc.at(100.0) == 0.5
    it = FaultSchedule("intermittent", 0.2, 0.4, 10.0, 0.0, 15.0, period=30.0)
    assert it.at(12.0) == 0.4 and it.at(16.0) == 0.2 and it.at(41.0) == 0.4


def test_cli_refuses_bad_file_without_traceback(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("faults: {gain: {kind: sudden}}\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hawt_bringup.cli",
            "simulate",
            "--scenario",
            str(p),
            "--out",
            str(tmp_path / "o.npz"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2
    assert "faults.gain.kind" in r.stderr and "Traceback" not in r.stderr


def test_yaml12_floats_in_files_and_overrides(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("estimators:\n  kf: {Psi: 2e-4, Q_vw: 5}\n")
    cfg = load_scenario(p, ["estimators.kf.R_scale=1e-2"])
    assert cfg["estimators"]["kf"]["Psi"] == 2e-4 and cfg["estimators"]["kf"]["R_scale"] == 0.01
    assert cfg["seed"] == 1 and isinstance(cfg["seed"], int)
