"""End to end: the small campaign through `hawt evaluate`, results.json + report.md + figures."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pytest
import yaml

from hawt_analysis import evaluate

REPO = Path(__file__).resolve().parents[1]
SMALL = REPO / "ros2_ws" / "config" / "campaign_small.yaml"


def _parser() -> argparse.ArgumentParser:
    from hawt_analysis import report_bag

    p = argparse.ArgumentParser(prog="hawt")
    sub = p.add_subparsers(dest="command", required=True)
    evaluate.register(sub)
    report_bag.register(sub)
    return p


def test_plan_of_the_default_campaign():
    camp = evaluate.load_campaign(REPO / "ros2_ws" / "config" / "campaign.yaml")
    jobs = evaluate.plan(camp)
    std = [j for j in jobs if j["variant"] == "standard"]
    by_sc = {}
    for j in std:
        by_sc.setdefault(j["scenario"], []).append(j["seed"])
    assert all(len(s) >= 20 for s in by_sc.values())
    ff = [j for j in std if j["scenario"] == "fault_free"]
    hours = sum(float(j["overrides"][-1].split("=")[1]) for j in ff) / 3600.0
    assert hours >= 50.0 and set(ff[0]["estimators"]) == {"kf", "imm_gain", "imm_delay"}
    assert {j["scenario"] for j in jobs if j["variant"] == "no_noise"} == set(by_sc)


@pytest.mark.slow
def test_small_campaign_end_to_end(tmp_path, capsys):
    # the small campaign on a base whose delay bank keeps the probability rule (the adaptive
    # default is not a swept rule): the offline sweep is checked against that estimator's alarms
    base = yaml.safe_load((SMALL.parent / "default.yaml").read_text())
    base["estimators"]["imm_delay"]["detector"] = "probability"
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    camp = yaml.safe_load(SMALL.read_text())
    camp["base"] = "base.yaml"
    (tmp_path / "small.yaml").write_text(yaml.safe_dump(camp))
    out = tmp_path / "out"
    args = _parser().parse_args(["evaluate", str(tmp_path / "small.yaml"), "--out", str(out),
                                 "--jobs", "2"])  # fmt: skip
    tmp_path = out
    assert args.func(args) == 0
    doc = json.loads((tmp_path / "results.json").read_text())
    for f in (
        "report.md",
        "tradeoff.png",
        "delays.png",
        "run_gain_abrupt_0.67.png",
        "run_delay_abrupt_0.4.png",
        "run_fault_free.png",
    ):
        assert (tmp_path / f).stat().st_size > 0, f
    rows = {(r["scenario"], r["variant"], r["estimator"]): r for r in doc["summary"]}
    kf = rows[("gain_abrupt_0.67", "standard", "kf")]
    assert kf["runs"] == 2 and kf["missed"] == 0 and 0.0 < kf["median_delay"] < 30.0
    assert rows[("delay_abrupt_0.4", "standard", "imm_delay")]["runs"] == 2
    assert ("fault_free", "no_noise", "imm_gain") in rows
    inter = rows[("gain_intermittent", "standard", "imm_gain")]
    assert "clear_time" in inter
    # the offline sweep at the configured rule (when on the grid) reproduces the estimators'
    # own alarms
    est_cfg = doc["meta"]["estimator_config"]
    checked = 0
    for name in ("kf", "imm_gain", "imm_delay"):
        if name == "kf" and est_cfg["kf"]["detector"] != "threshold":
            continue
        if name != "kf" and est_cfg[name].get("detector") != "probability":
            continue  # the CUSUM is not the swept probability rule
        sw = doc["sweep"][name]
        rule = est_cfg[name]["threshold" if name == "kf" else "probability"]
        thr, hold = rule["raise"], rule["hold"]
        if (
            thr not in sw["thresholds"]
            or hold not in sw["holds"]
            or (name == "kf" and not math.isclose(rule["clear"], thr + 0.1))
        ):
            continue
        i, j = sw["thresholds"].index(thr), sw["holds"].index(hold)
        for run in doc["runs"]:
            m = run["estimators"].get(name)
            if m and run["fault"] is not None:
                d_sweep, d_live = m["sweep"]["delay"][i][j], m["delay"]
                assert (d_sweep is None and d_live is None) or math.isclose(
                    d_sweep, d_live, abs_tol=1e-9
                )
                checked += 1
    assert checked > 0
    sw = doc["sweep"]["imm_gain"]
    assert len(sw["median_delay"]) == 2 and len(sw["median_delay"][0]) == 2
    statuses = {(t["estimator"], t["metric"]): t["status"] for t in doc["targets"]}
    assert statuses[("kf", "false_alarms")] in ("not verified", "missed")  # 0.1 h < 50 h required
    report = (tmp_path / "report.md").read_text()
    assert "## Targets" in report and "tradeoff.png" in report
    out = capsys.readouterr()
    assert "ETA" in out.err and "median_delay" in out.out


def test_bad_campaign(tmp_path, capsys):
    bad = tmp_path / "c.yaml"
    bad.write_text("scenarios: {a: {estimators: [nope]}}\n")
    with pytest.raises(evaluate.CampaignError, match="estimators"):
        evaluate.load_campaign(bad)
    from hawt_bringup.cli import main

    assert main(["evaluate", str(bad), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("hawt evaluate: scenarios.a.estimators: expected")


@pytest.mark.slow
def test_report_of_a_bag(tmp_path):
    from hawt_common.config import load_scenario

    from hawt_bringup.launch import launch

    cfg = load_scenario(
        None,
        [
            "duration=30",
            "faults.gain.start=15",
            "estimators.kf.enabled=true",
            "estimators.imm_gain.enabled=true",
        ],
    )
    launch(cfg, record=tmp_path / "bag", in_process=True)
    args = _parser().parse_args(["report", str(tmp_path / "bag"), "--out", str(tmp_path / "rep")])
    assert args.func(args) == 0
    assert "Fault and alarms" in (tmp_path / "rep" / "report.md").read_text()
    assert (tmp_path / "rep" / "bag_estimates.png").stat().st_size > 0


def test_targets_against_constructed_aggregate():
    from hawt_analysis.aggregate import median_with_missed
    from hawt_analysis.targets import check_targets

    assert median_with_missed([1.0, math.nan, 3.0]) == 3.0  # the missed one counts as latest
    assert median_with_missed([1.0, math.nan]) == math.inf  # half missed: not measurable
    agg = {
        "table": [
            {
                "estimator": "kf",
                "scenario": "g",
                "variant": "standard",
                "runs": 3,
                "missed": 1,
                "median_delay": 3.0,
            },
        ],
        "false_alarm_totals": {"kf": {"false_alarms": 0, "fault_free_hours": 10.0}},
    }
    camp = {
        "targets": [
            {
                "estimator": "kf",
                "scenario": "g",
                "metric": "median_delay",
                "op": "<=",
                "value": 2.0,
            },
            {"estimator": "kf", "scenario": "g", "metric": "missed", "op": "<=", "value": 1},
            {"estimator": "kf", "metric": "false_alarms", "value": 0, "min_hours": 50.0},
            {"estimator": "kf", "metric": "false_alarms", "value": 0, "min_hours": 5.0},
            {"estimator": "imm_gain", "scenario": "g", "metric": "missed", "value": 0},
        ]
    }
    got = [(t["status"], t["measured"]) for t in check_targets(camp, agg)]
    assert got[0] == ("missed", 3.0) and got[1] == ("met", 1.0)
    assert got[2] == ("not verified", 0.0) and got[3] == ("met", 0.0)
    assert got[4][0] == "missed" and math.isnan(got[4][1])  # not run
