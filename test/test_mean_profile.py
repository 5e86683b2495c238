"""wind.mean_profile: a moving mean wind, with turbulence scaled by the local mean."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_common.config import load_scenario
from hawt_common.scenario_yaml import ConfigError
from hawt_plant_sim.wind import initial_mean_wind, mean_profile, synthetic_wind, wind_series


def test_empty_profile_is_todays_wind() -> None:
    cfg = load_scenario(None, ["duration=120", "seed=3"])
    w, t = cfg["wind"], cfg["turbine"]
    old = synthetic_wind(1200, 0.1, w, 3, t["R_b"], t["Omega_r"])
    assert np.array_equal(wind_series(cfg), old)  # bit-identical
    assert initial_mean_wind(cfg) == 14.53


def test_piecewise_linear_with_steps() -> None:
    w = {"mean": 14.53, "mean_profile": [[10, 13], [20, 15], [20, 19], [30, 19]]}
    t = np.array([0, 10, 15, 19.99, 20, 25, 40])
    assert np.allclose(mean_profile(t, w), [13, 13, 14, 14.998, 19, 19, 19])


def test_turbulence_scales_with_the_local_mean() -> None:
    sets = ["duration=3600", "wind.turbulence_intensity=0.1", "wind.mean=14.53"]
    base = load_scenario(None, sets)
    ramp = load_scenario(None, [*sets, "wind.mean_profile=[[0,14.53],[1800,14.53],[1800,29.06]]"])
    v0, v1 = wind_series(base), wind_series(ramp)
    half = 18000
    assert np.array_equal(v0[:half], v1[:half])
    turb0 = v0[half:] - 14.53
    assert np.allclose(v1[half:] - 29.06, 2.0 * turb0)
    assert np.std(v1[half:]) / 29.06 == pytest.approx(np.std(v0[half:]) / 14.53, rel=1e-9)


def test_diurnal_day_and_refusals() -> None:
    day = [[h * 3600.0, round(16.0 + 4.0 * math.sin(2 * math.pi * h / 24), 6)] for h in range(25)]
    cfg = load_scenario(None, ["duration=600", f"wind.mean_profile={day}"])
    assert cfg["wind"]["mean_profile"][6] == [21600.0, pytest.approx(20.0)]
    for bad, match in [
        ("[[0,13],[-1,14]]", "expected a time >= 0"),
        ("[[10,13],[5,14]]", "non-decreasing order"),
        ("[[5,13],[5,14],[5,15]]", "at most two points"),
        ("[[0,0]]", r"mean wind in \(0, 100\]"),
        ("[3]", "expected a point"),
    ]:
        with pytest.raises(ConfigError, match=match):
            load_scenario(None, [f"wind.mean_profile={bad}"])
    with pytest.raises(ConfigError, match="a profile shapes the synthetic wind only"):
        load_scenario(None, ["wind.source=csv", "wind.csv=x.csv", "wind.mean_profile=[[0,13]]"])
