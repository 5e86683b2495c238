"""Moved schema paths (the detector knobs nested under their detector): every old path, in a
scenario file or a ``--set`` override, is mapped to its new path, never silently ignored; the
old and the new path together are refused naming the new one; the new paths validate."""

from __future__ import annotations

import pytest
import yaml
from hawt_common.config import ConfigError, defaults, load_scenario, schema
from hawt_common.fields import leaves, moved_paths

MOVED = moved_paths(schema())
FIELDS = dict(leaves(schema()))


def _get(cfg: dict, path: str):
    for part in path.split("."):
        cfg = cfg[part]
    return cfg


def _nest(path: str, value) -> dict:
    doc: dict = {}
    node = doc
    *parents, leaf = path.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[leaf] = value
    return doc


def _other_value(new: str):
    """A valid value of the field at ``new`` that is not its default."""
    value = _get(defaults(), new)
    if value is None:  # cusum.h (derived) and clear_hold (= hold): any positive number
        return 7.5
    if new.rsplit(".", 1)[-1] in ("raise", "clear"):
        return round(value - 0.05, 6)  # raise and clear stay ordered
    return 1.0 if value == 0 else value * 1.5 if value > 0 else value * 0.5


def test_the_moved_table_is_the_issues():
    kf = {k.removeprefix("estimators.kf."): v for k, v in MOVED.items() if ".kf." in k}
    assert kf["cusum_h"] == "estimators.kf.cusum.h"
    assert kf["hold"] == "estimators.kf.threshold.hold"
    assert kf["derivative_threshold"] == "estimators.kf.derivative.threshold"
    assert MOVED["estimators.imm_gain.clear_hold"] == "estimators.imm_gain.probability.clear_hold"
    assert len(MOVED) == 32  # 14 KF, 3 window, 3 SLS, 6 per IMM bank


@pytest.mark.parametrize("old", sorted(MOVED))
def test_every_moved_path_is_a_field_of_the_schema(old):
    assert MOVED[old] in FIELDS, f"{old}: moved to {MOVED[old]}, which is not a field"
    assert old not in FIELDS


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_override_is_mapped_to_the_new_path(old):
    new = MOVED[old]
    value = _other_value(new)
    cfg = load_scenario(None, [f"{old}={value}"])
    assert _get(cfg, new) == value
    assert old.rsplit(".", 1)[-1] not in _get(cfg, old.rsplit(".", 1)[0])  # no stale key
    assert cfg == load_scenario(None, [f"{new}={value}"])


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_path_in_a_file_is_mapped_to_the_new_path(tmp_path, old):
    new = MOVED[old]
    value = _other_value(new)
    p = tmp_path / "old.yaml"
    p.write_text(yaml.safe_dump(_nest(old, value)))
    cfg = load_scenario(p)
    assert _get(cfg, new) == value
    assert cfg == load_scenario(None, [f"{new}={value}"])
    # an override of the new path wins over the file's old one
    assert _get(load_scenario(p, [f"{new}={value}"]), new) == value


@pytest.mark.parametrize("old", sorted(MOVED))
def test_the_old_and_the_new_path_together_are_refused_naming_the_new(tmp_path, old):
    new = MOVED[old]
    doc = _nest(old, _get(defaults(), new))
    node = _get(doc, old.rsplit(".", 1)[0])
    *parents, leaf = new.removeprefix(old.rsplit(".", 1)[0] + ".").split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[leaf] = _get(defaults(), new)
    p = tmp_path / "both.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert msg.startswith(f"{new}: ") and old in msg, msg


def test_an_old_path_keeps_its_meaning_in_the_detectors():
    """The old flat knobs reach the same detector arguments as the new nested ones."""
    from hawt_fdi_common.detectors import make_detector
    from hawt_fdi_imm.estimator import IMMEstimator

    old = ["estimators.kf.detector=cusum", "estimators.kf.cusum_h=9.0", "estimators.kf.hold=2.0"]
    kf = load_scenario(None, old)["estimators"]["kf"]
    d = make_detector(kf, 0.1)
    assert d.h == 9.0 and d.cusum.hold.clear_hold == 2.0
    old = ["estimators.imm_gain.threshold_raise=0.7", "estimators.imm_gain.clear_hold=0.25"]
    est = IMMEstimator.from_config(load_scenario(None, old), "gain")
    assert est.threshold_raise == 0.7 and est.clear_hold == 0.25


@pytest.mark.parametrize(
    "override, field",
    [
        ("estimators.kf.threshold.clear=0.7", "estimators.kf.threshold.clear"),
        ("estimators.kf.threshold_clear=0.7", "estimators.kf.threshold.clear"),
        ("estimators.kf.cusum.h=-1", "estimators.kf.cusum.h"),
        ("estimators.imm_delay.probability.clear=0.95", "estimators.imm_delay.probability.clear"),
        ("estimators.kf.threshold.rise=0.5", "estimators.kf.threshold.rise"),
    ],
)
def test_bad_values_name_the_new_path(override, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_scenario(None, [override])


def test_the_new_paths_validate():
    sets = [
        "estimators.kf.threshold.raise=0.75",
        "estimators.kf.threshold.clear=0.85",
        "estimators.kf.derivative.threshold=-2.0",
        "estimators.kf.cusum.mtbfa_hours=100",
        "estimators.kf.cusum_z.lrv=0.5",
        "estimators.imm_gain.probability.clear_hold=1.0",
        "estimators.imm_delay.cusum.warmup=10",
        "estimators.window.threshold.hold=1.0",
        "estimators.sls.threshold.raise=0.7",
    ]
    cfg = load_scenario(None, sets)
    e = cfg["estimators"]
    assert e["kf"]["threshold"] == {"raise": 0.75, "clear": 0.85, "hold": 0.5}
    assert e["kf"]["derivative"]["threshold"] == -2.0 and e["kf"]["cusum_z"]["lrv"] == 0.5
    assert e["imm_gain"]["probability"]["clear_hold"] == 1.0
    assert e["imm_delay"]["cusum"]["warmup"] == 10.0
    assert e["window"]["threshold"]["hold"] == 1.0 and e["sls"]["threshold"]["raise"] == 0.7


def test_an_old_snapshot_of_a_campaign_report_reads_with_the_new_paths():
    from hawt_analysis.report_campaign import Rules

    flat = {
        "kf": {"detector": "threshold", "threshold_raise": 0.7, "hold": 1.0},
        "imm_gain": {"detector": "probability", "threshold_raise": 0.9, "hold": 0.5},
        "imm_delay": {"detector": "cusum", "cusum_h": 3.0, "threshold_clear": 0.4, "hold": 1.0},
    }
    rules = Rules(flat)
    assert rules.defaults == {"kf": (0.7, 1.0), "imm_gain": (0.9, 0.5)}
    assert rules.cfg["imm_delay"]["cusum"]["h"] == 3.0
