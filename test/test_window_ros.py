"""The window estimator node: live outputs equal bag replay's byte for byte; topics registered."""

from __future__ import annotations

import numpy as np
import pytest
from hawt_analysis.replay import replay
from hawt_bag.summary import topic_series
from hawt_bringup.graph_topics import output_topics, sync_topics
from hawt_common.config import load_scenario

from hawt_bag import BagReader
from hawt_bringup.launch import estimator_specs

# live_bag: test/conftest.py, one launch with every estimator for the replay tests


@pytest.mark.slow
def test_window_node_and_topics_are_registered_only_when_enabled():
    off = load_scenario(None, [])
    on = load_scenario(None, ["estimators.window.enabled=true"])
    assert "window_estimator" not in [s.name for s in estimator_specs(off)]
    assert "window_estimator" in [s.name for s in estimator_specs(on)]
    names = {t.name for t in output_topics(on)} - {t.name for t in output_topics(off)}
    assert names == {
        "fdi/window/pitch_gain",
        "fdi/window/wind_speed",
        "fdi/window/innovation",
        "fdi/window/alarm",
    }
    assert "fdi/window/innovation" in {t.name for t in sync_topics(on)}


@pytest.mark.slow
def test_window_replay_equals_live_to_the_last_bit(live_bag, tmp_path):
    cfg, bag = live_bag
    st = replay(bag, "window", cfg, tmp_path / "out")
    assert st.samples == 400
    _, sig = topic_series(bag, "fdi/window/pitch_gain")
    assert len(sig) == 400 and np.all(np.isfinite(sig))
    assert abs(np.mean(sig[100:200]) - 1.0) < 0.15  # before the fault at 20 s
    with BagReader(bag) as live, BagReader(tmp_path / "out") as rep:
        for topic in (
            "/wt01/fdi/window/pitch_gain",
            "/wt01/fdi/window/wind_speed",
            "/wt01/fdi/window/innovation",
        ):
            a = [(t, d) for _, _, t, d in live.messages([topic])]
            b = [(t, d) for _, _, t, d in rep.messages([topic])]
            assert len(a) == 400 and a == b, topic
        alarms = [d for _, _, _, d in live.messages(["/wt01/fdi/window/alarm"])]
        assert alarms  # latched, published on change and once per second
