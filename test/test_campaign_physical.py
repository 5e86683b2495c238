"""The campaign's plant axes and its per-operating-point report (issue 20): the axes' cells, the
bias / false-alarm / delay bookkeeping per bin of the local mean wind on constructed inputs, the
targets per cell, and physical_small.yaml end to end."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hawt_analysis.axes import AxesError, expand
from hawt_analysis.op_points import measure, op_rows, run_bins
from hawt_analysis.targets import check_targets

from hawt_analysis import evaluate

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "ros2_ws" / "config"
AXES = {
    "actuator": {"pade": {"overrides": ["actuator.model=pade"]},
                 "transport": {"overrides": ["actuator.model=transport"]}},
    "wind": {"w14": {"overrides": ["wind.mean=14.53"]}, "w18": {"overrides": ["wind.mean=18"]}},
}  # fmt: skip


def test_axes_are_the_product_minus_the_exclusions():
    cells = expand(AXES, [{"actuator": "pade", "wind": ["w18"]}])
    assert list(cells) == [
        "actuator=pade,wind=w14",
        "actuator=transport,wind=w14",
        "actuator=transport,wind=w18",
    ]
    c = cells["actuator=transport,wind=w18"]
    assert c["overrides"] == ["actuator.model=transport", "wind.mean=18"]
    assert c["axes"] == {"actuator": "transport", "wind": "w18"}
    with pytest.raises(AxesError, match="unknown level 'w20'"):
        expand(AXES, [{"wind": "w20"}])
    with pytest.raises(AxesError, match="unknown axis 'rotor'"):
        expand(AXES, [{"rotor": "linear"}])


def test_scenarios_run_on_the_cells_only_when_they_say_so(tmp_path):
    camp = {
        "base": str(CONFIG / "default.yaml"),
        "seeds": 2,
        "variants": {"standard": {"overrides": []}},
        "axes": AXES,
        "scenarios": {
            "plain": {"estimators": ["kf"]},
            "both": {"estimators": ["kf"], "axes": True},
            "cells_only": {"estimators": ["kf"], "axes": True, "variants": []},
        },
    }
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(camp))
    jobs = evaluate.plan(evaluate.load_campaign(tmp_path / "c.yaml"))
    per = {
        sc: sorted({j["variant"] for j in jobs if j["scenario"] == sc}) for sc in camp["scenarios"]
    }
    assert per["plain"] == ["standard"]
    assert len(per["both"]) == 5 and "standard" in per["both"]
    assert len(per["cells_only"]) == 4 and "standard" not in per["cells_only"]
    j = next(j for j in jobs if j["variant"] == "actuator=transport,wind=w18")
    assert j["overrides"][:2] == ["actuator.model=transport", "wind.mean=18"]
    assert "op_bin_width" not in j  # no operating_points section: no per-bin metrics


def test_a_campaign_without_axes_plans_as_before():
    camp = evaluate.load_campaign(CONFIG / "robustness_small.yaml")
    jobs = evaluate.plan(camp)
    assert camp["cells"] == [] and len(jobs) == 5 * 7 * 6
    assert all("op_bin_width" not in j for j in jobs)
    assert {j["variant"] for j in jobs} == set(camp["variants"])


def _trace():
    """100 s at 0.1 s; local mean 13.5 m/s before t = 50 s, 14.5 after; the estimate reads 1.2
    before, 0.9 after (NaN for the first 2 s after the step); one alarm at t = 70 s."""
    t = np.round(np.arange(1000) * 0.1, 10)
    wind = np.where(t < 50.0, 13.5, 14.5)
    est = np.where(t < 50.0, 1.2, 0.9)
    est[(t >= 50.0) & (t < 52.0)] = np.nan
    level = np.where((t >= 70.0) & (t < 75.0), 2, 0)
    return t, est, level, wind


def test_bias_and_false_alarms_per_bin():
    t, est, level, wind = _trace()
    r = run_bins(t, est, 1.0, level, wind, None, 10.0, 0.1, 1.0)
    b13, b14 = r["bins"]["13"], r["bins"]["14"]
    assert b13["n"] == 400 and b14["n"] == 500  # warm-up: t < 10 s left out
    assert b13["err_sum"] / b13["err_n"] == pytest.approx(0.2)
    assert b14["err_n"] == 480 and b14["err_sum"] / b14["err_n"] == pytest.approx(-0.1)
    assert (b13["false_alarms"], b14["false_alarms"]) == (0, 1)
    assert b14["hours"] == pytest.approx(50.0 / 3600.0)
    # a fault at 60 s: the time from the onset on is not fault-free; its alarm is no false one
    f = run_bins(t, est, 1.0, level, wind, 60.0, 10.0, 0.1, 1.0)
    assert f["onset_bin"] == 14 and f["bins"]["14"]["n"] == 100
    assert f["bins"]["14"]["false_alarms"] == 0


def _results():
    """A fault-free run of the trace and three gain-fault runs with their onsets at 14.5 m/s
    (delays 4 s, missed, 6 s) for one cell, in the form campaign_job writes."""
    t, est, level, wind = _trace()
    ff = run_bins(t, est, 1.0, level, wind, None, 10.0, 0.1, 1.0)
    runs = [{"scenario": "ff", "variant": "cell", "seed": 1, "fault": None,
             "estimators": {"kf": {"op": ff, "false_alarms": 1}}}]  # fmt: skip
    for seed, d in enumerate((4.0, math.nan, 6.0), start=2):
        op = run_bins(t, est, 1.0, np.zeros_like(level), wind, 60.0, 10.0, 0.1, 1.0)
        m = {"op": op, "delay": d, "relevant": True}
        runs.append({"scenario": "gain", "variant": "cell", "seed": seed,
                     "fault": {"param": "gain"}, "estimators": {"kf": m}})  # fmt: skip
    camp = {
        "operating_points": {"bin_width": 1.0},
        "variants": {"cell": {"overrides": [], "axes": {"actuator": "transport"}}},
        "cells": ["cell"],
    }
    return camp, runs


def test_rows_pool_the_runs_per_bin():
    camp, runs = _results()
    rows = {r["bin"][0]: r for r in op_rows(camp, runs)}
    assert set(rows) == {13.0, 14.0} and rows[14.0]["axes"] == {"actuator": "transport"}
    assert rows[13.0]["wind"] == pytest.approx(13.5)
    kf13, kf14 = rows[13.0]["estimators"]["kf"], rows[14.0]["estimators"]["kf"]
    assert kf13["bias"] == pytest.approx(0.2)
    # 14 m/s: fault-free run 480 finite samples at -0.1; fault runs 80 each (52 <= t < 60)
    assert kf14["bias"] == pytest.approx(-0.1)
    hours14 = (500 + 3 * 100) * 0.1 / 3600.0
    assert kf14["false_alarms_per_hour"] == pytest.approx(1 / hours14)
    g = kf14["faults"]["gain"]
    assert (g["runs"], g["missed"], g["median_delay"]) == (3, 1, 6.0)  # the miss counts as late
    assert "gain" not in kf13["faults"]


def test_cell_targets_measured_on_the_rows():
    camp, runs = _results()
    rows = op_rows(camp, runs)
    tg = {"estimator": "kf", "op": "<=", "cells": {"actuator": "transport"}}
    assert measure({**tg, "metric": "bias", "value": 0.1}, rows)[0] == pytest.approx(0.2)
    camp["targets"] = [
        {**tg, "metric": "bias", "value": 0.25},
        {**tg, "metric": "bias", "value": 0.1},
        {**tg, "metric": "median_delay", "scenario": "gain", "value": 10.0},
        {**tg, "metric": "missed", "scenario": "gain", "value": 0},
        {**tg, "metric": "false_alarms_per_hour", "value": 0.1, "min_hours": 10.0},
        {**tg, "metric": "bias", "value": 0.1, "cells": {"actuator": "pade"}},  # no such cell
    ]
    got = check_targets(camp, {"operating_points": rows})
    assert [(g["status"], g["variant"]) for g in got[:2]] == [("met", "cell"), ("missed", "cell")]
    assert got[2]["measured"] == 6.0 and got[2]["status"] == "met"
    assert got[3]["measured"] == 1.0 and got[3]["status"] == "missed"
    assert got[4]["status"] == "missed" and "1 in" in got[4]["note"]
    assert len(got) == 5


def test_physical_small_end_to_end(tmp_path):
    doc = evaluate.evaluate(CONFIG / "physical_small.yaml", tmp_path, jobs=1, progress=False)
    cells = evaluate.load_campaign(CONFIG / "physical_small.yaml")["cells"]
    assert {r["variant"] for r in doc["operating_points"]} == set(cells)
    assert json.loads((tmp_path / "results.json").read_text())["operating_points"]
    assert (tmp_path / "operating_points.png").stat().st_size > 0
    report = (tmp_path / "report.md").read_text()
    section = report.split("## Per operating point")[1].split("### Targets per cell")[0]
    lines = [ln for ln in section.splitlines() if ln.startswith("| ")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header[:5] == ["actuator", "rotor", "wind", "estimator_model", "bin m/s"]
    assert {"kf bias", "imm_gain bias", "kf FA/h", "imm_gain FA/h", "imm_delay FA/h"} <= set(header)
    rows = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[1:]]
    ramp = [r for r in rows if r[2] == "ramp_13_20"]
    assert len({r[4] for r in ramp}) >= 5  # the ramp crosses the bins
    for r in rows:
        for col in ("kf bias", "imm_gain bias", "kf FA/h"):
            v = float(r[header.index(col)])
            assert math.isfinite(v), (r, col)
    design = next(r for r in rows if r[2] == "mean_14.53" and r[1] == "nonlinear")
    for col in header:
        if col.startswith(("kf delay", "imm_gain delay", "imm_delay delay")):
            assert re.fullmatch(r"(inf|[0-9.e+-]+) \([01]/1\)", design[header.index(col)])
    assert "### Targets per cell" in report and "operating_points.png" in report
    assert any(t["status"] in ("met", "missed") for t in doc["targets"] if "cells" in t)


def test_report_rows_of_constructed_results(tmp_path):
    from hawt_analysis.report_physical import physical_section

    camp, runs = _results()
    camp["targets"] = [{"estimator": "kf", "metric": "bias", "op": "<=", "value": 0.1,
                        "cells": {}}]  # fmt: skip
    rows = op_rows(camp, runs)
    doc = {
        "meta": {"axes": {"actuator": {"transport": {}}},
                 "operating_points": {"faults": {"gain": "gain"}}},
        "operating_points": json.loads(json.dumps(evaluate.json_safe(rows))),  # as results.json
        "targets": check_targets(camp, {"operating_points": rows}),
    }  # fmt: skip
    text = "\n".join(physical_section(doc, tmp_path))
    assert "| transport | [13, 14) | 13.5 |" in text
    row14 = next(ln for ln in text.splitlines() if ln.startswith("| transport | [14, 15)"))
    cells = [c.strip() for c in row14.strip("|").split("|")]
    assert cells[4] == "-0.1" and cells[6] == "6 (1/3)" and cells[-1] == "met"
    assert "**missed**: kf abs bias <= 0.1" in text  # the 13 m/s bin reads 0.2
    assert "| transport | 0.2 (missed) |" in text
    assert (tmp_path / "operating_points.png").stat().st_size > 0
