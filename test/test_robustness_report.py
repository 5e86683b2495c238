"""The robustness report states every target as met or missed by how much."""

import lab_paths  # noqa: F401  (studies/ on sys.path)
from robustness_report import report


def _row(variant, scenario, est, fa=0, hours=10.0, median=None, missed=0, runs=20):
    d = {"median": median, "p90": median, "n": runs}
    return {
        "variant": variant, "scenario": scenario, "estimator": est, "runs": runs,
        "false_alarms": fa, "fault_free_hours": hours, "relevant": True, "delay": d,
        "missed": missed, "id_error": {"median": 0.01},
    }  # fmt: skip


def test_targets_met_and_missed_by_how_much():
    summary = [
        _row("default", "fault_free", "kf", fa=0),
        _row("default", "fault_free", "imm_gain", fa=3, hours=10.0),
        _row("default", "gain_abrupt_0.67", "kf", hours=0.0, median=2.5),
        _row("default", "gain_abrupt_0.67", "imm_gain", hours=0.0, median=5.0),
        _row("gusty", "fault_free", "kf", fa=0),
        _row("gusty", "gain_abrupt_0.67", "kf", hours=0.0, median=8.0, missed=1),
    ]
    meta = {
        "campaign_file": "x.yaml", "jobs": 2, "seeds": 20, "wall_time_s": 60.0,
        "cpu_time_s": 120.0, "variants": {"default": {"overrides": []},
                                          "gusty": {"overrides": ["wind.eog_period=300"]}},
    }  # fmt: skip
    text = report({"meta": meta, "summary": summary})
    assert "| default | kf | FA/h <= 0.1 | 0 | met |" in text
    assert "| default | imm_gain | FA/h <= 0.1 | 0.3 | missed by 0.2/h |" in text
    assert "| default | kf | gain_abrupt_0.67 median <= 3 s, 0 missed | 2.5 | met |" in text
    assert "missed by 3 s" in text  # the gain IMM: 5 s against 2 s at the default point
    assert "missed (1 of 20 runs not detected)" in text  # a missed run fails the target
    assert "## gusty: `wind.eog_period=300`" in text
