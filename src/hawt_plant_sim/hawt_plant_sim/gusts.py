"""Deterministic wind events added on top of the turbulence: IEC gusts, steps and ramps.

The extreme operating gust (EOG) is the one of IEC 61400-1 ed. 3 (2005), section 6.3.2.2:

    V(z, t) = V(z) - 0.37 V_gust sin(3 pi t / T) (1 - cos(2 pi t / T))   for 0 <= t <= T,
    V(z, t) = V(z)                                                       otherwise,

with T = 10.5 s and, at hub height,

    V_gust = min{ 1.35 (V_e1 - V_hub) ; 3.3 sigma_1 / (1 + 0.1 D / Lambda_1) },

where V_e1 = 0.8 V_e50 = 0.8 * 1.4 V_ref (the one-year extreme, 6.3.2.1), sigma_1 = I_ref
(0.75 V_hub + 5.6 m/s) (normal turbulence model, 6.3.1.3), D the rotor diameter and Lambda_1 =
0.7 z_hub for z_hub <= 60 m, else 42 m (6.3.1). Here V_hub is ``wind.mean``, z_hub the tower
height ``turbine.L_t``, D = 2 ``turbine.R_b`` and the turbine class is ``wind.eog_V_ref`` and
``wind.eog_I_ref`` (class IB by default: 50 m/s, 0.14). The gust is uniform over the rotor, so
it is added to the rotor-effective wind as it is (no rotor averaging). An event's ``amplitude``,
if given, replaces V_gust; its ``duration`` replaces T.

A step adds ``amplitude`` [m/s] to the mean wind from ``start`` on; a ramp adds it linearly over
``duration`` s from ``start`` and holds it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

EOG_PERIOD = 10.5  # T [s], IEC 61400-1 ed. 3, 6.3.2.2


def eog_magnitude(
    v_hub: float, v_ref: float, i_ref: float, rotor_diameter: float, hub_height: float
) -> float:
    """V_gust [m/s] of the IEC 61400-1 ed. 3 EOG (6.3.2.2) at hub wind speed ``v_hub``."""
    v_e1 = 0.8 * 1.4 * v_ref
    sigma_1 = i_ref * (0.75 * v_hub + 5.6)
    lambda_1 = 0.7 * hub_height if hub_height <= 60.0 else 42.0
    return min(1.35 * (v_e1 - v_hub), 3.3 * sigma_1 / (1.0 + 0.1 * rotor_diameter / lambda_1))


def eog_shape(t: np.ndarray, v_gust: float, period: float = EOG_PERIOD) -> np.ndarray:
    """V(t) - V of the EOG [m/s], t measured from the gust's start (0 outside [0, T])."""
    x = np.clip(t / period, 0.0, 1.0)
    dv = -0.37 * v_gust * np.sin(3.0 * math.pi * x) * (1.0 - np.cos(2.0 * math.pi * x))
    return np.where((t >= 0.0) & (t <= period), dv, 0.0)


def scheduled_events(cfg: dict[str, Any]) -> list[dict[str, Any]]:
    """``wind.events`` plus an EOG every ``wind.eog_period`` s (the first at eog_period)."""
    w = cfg["wind"]
    events = list(w["events"])
    period = w["eog_period"]
    if period is not None:
        k = 1
        while k * period + EOG_PERIOD <= cfg["duration"] + 1e-9:
            events.append({"kind": "eog", "start": k * period, "amplitude": None, "duration": None})
            k += 1
    return events


def event_series(t: np.ndarray, cfg: dict[str, Any]) -> np.ndarray:
    """Sum of the scenario's deterministic wind events at times ``t`` [m/s] (deviation)."""
    w, tb = cfg["wind"], cfg["turbine"]
    out = np.zeros_like(t, dtype=float)
    for ev in scheduled_events(cfg):
        tau = t - ev["start"]
        if ev["kind"] == "eog":
            v_gust = ev["amplitude"]
            if v_gust is None:
                v_gust = eog_magnitude(
                    w["mean"], w["eog_V_ref"], w["eog_I_ref"], 2.0 * tb["R_b"], tb["L_t"]
                )
            out += eog_shape(tau, v_gust, ev["duration"] or EOG_PERIOD)
        elif ev["kind"] == "step":
            out += np.where(tau >= 0.0, ev["amplitude"], 0.0)
        else:  # ramp
            out += ev["amplitude"] * np.clip(tau / ev["duration"], 0.0, 1.0)
    return out
