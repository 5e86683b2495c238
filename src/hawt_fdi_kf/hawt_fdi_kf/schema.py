"""The schema sections of the estimators of this package, ``estimators.kf|window|sls``, and their
cross-field checks (registered with the kinds, :mod:`hawt_fdi_kf.kinds`).

Each detector's knobs nest under the detector's name (:func:`hawt_fdi_common.detectors
.make_detector` reads them). Shared knobs live with the detector that defines them:
``threshold.clear`` and ``threshold.hold`` are also the clearing rule of the ``cusum``,
``cusum_z`` and ``adaptive`` detectors (``derivative`` clears on ``threshold.clear`` after
``derivative.hold``); ``cusum.shift`` and ``cusum.warmup`` are also the adaptive detector's;
``cusum.mtbfa_hours`` is also ``cusum_z``'s. The flat names of before stay as moved keys
(``*_MOVED``): files and ``--set`` overrides that use them are mapped to the new paths.
"""

from __future__ import annotations

import math
from typing import Any

from hawt_common.fields import Field, choice, moved, nonnegative, number, positive, unit_interval
from hawt_common.scenario_yaml import ConfigError
from hawt_fdi_common.schema import ADAPTIVE


def _threshold(watched: str, extra: str = "") -> dict[str, Field]:
    """The threshold detector on a falling sigma-hat (thesis, section 6.1.3)."""
    return {
        "raise": unit_interval(0.8, f"alarm: {watched} below this for hold s [-]"),
        "clear": unit_interval(0.9, f"clear: {watched} above this for hold s [-]{extra}"),
        "hold": nonnegative(0.5, f"hold time of the raise and the clear conditions [s]{extra}"),
    }


def _enabled(what: str) -> Field:
    return Field(bool, False, doc=f"run the {what}")


def _R_scale(rows: str) -> Field:
    return positive(1.0, f"R = R_scale * R_smn (6.12), {rows} [-]")


_MEASUREMENTS = choice(
    "mimo",
    ("siso", "mimo"),
    "measurements: siso the rotor speed, mimo also the tower-top nodding acceleration",
)

# fault-free calibration constants of the gain CUSUM (studies/calibration_kf.py; 60 h at standard
# noise, Psi 2e-4, Q_vw 0.08)
_CUSUM = {
    "shift": positive(1.0 / 3.0, "sigma shift to detect, 1 -> 1 - shift [-] (also adaptive)"),
    # the measured MTBFA is 15-40x larger (hawt_fdi_common.detectors.GainCusumDetector)
    "mtbfa_hours": positive(30.0, "target mean time between false alarms of cusum and cusum_z [h]"),
    "beta": positive(119.0, "regression coefficient of z on the sigma error (calibration) [-]"),
    "z_var": positive(0.236, "variance of z about that regression (calibration) [-]"),
    "mean_vsg": positive(2.0e-4, "mean information per sample E[K_s S K_s^T] (calibration)"),
    "warmup": nonnegative(
        30.0, "time without evidence while the filter settles [s] (also adaptive)"
    ),
    "h": number(
        None,
        lambda v: v > 0,
        "a positive number or null (derived)",
        nullable=True,
        doc="CUSUM threshold; null: derived from mtbfa_hours (Siegmund)",
    ),
}

# the flat names the detector knobs had before they nested under their detector
KF_MOVED = {
    "threshold_raise": "threshold.raise",
    "threshold_clear": "threshold.clear",
    "hold": "threshold.hold",
    "derivative_threshold": "derivative.threshold",
    "derivative_hold": "derivative.hold",
    "cusum_shift": "cusum.shift",
    "cusum_mtbfa_hours": "cusum.mtbfa_hours",
    "cusum_beta": "cusum.beta",
    "cusum_z_var": "cusum.z_var",
    "cusum_mean_vsg": "cusum.mean_vsg",
    "cusum_warmup": "cusum.warmup",
    "cusum_h": "cusum.h",
    "cusum_z_shift": "cusum_z.shift",
    "cusum_lrv": "cusum_z.lrv",
}
THRESHOLD_MOVED = {
    "threshold_raise": "threshold.raise",
    "threshold_clear": "threshold.clear",
    "hold": "threshold.hold",
}

KF = {
    "enabled": _enabled("augmented Kalman filter (6.1)"),
    "config": choice(
        "wind_sigma",
        ("wind", "wind_sigma"),
        "augmented state: the wind (6.10), or the wind and the pitch gain sigma (6.14)",
    ),
    "measurements": _MEASUREMENTS,
    "Q_vw": positive(0.08, "variance of the wind random walk per sample (6.9) [(m/s)^2]"),
    "Psi": positive(2.0e-4, "variance of the sigma random walk per sample (6.13) [-]"),
    "R_scale": _R_scale("the measurement noise covariance of the filter"),
    "P0_x": nonnegative(1.0e-6, "initial covariance of each plant state"),
    "P0_vw": nonnegative(1.0, "initial variance of the wind state [(m/s)^2]"),
    "P0_sigma": nonnegative(1.0e-2, "initial variance of sigma [-]"),
    # default: the adaptive CUSUM (hawt_fdi_common.detectors)
    "detector": choice(
        "adaptive",
        ("adaptive", "threshold", "derivative", "cusum", "cusum_z"),
        "the fault detector on sigma-hat (hawt_fdi_common.detectors)",
    ),
    # design MTBFA 10^4 h: against 10^3 h it costs 0.1-0.3 s of delay and removes the gust and
    # doubled-noise false alarms (docs/evaluation/robustness.md, trade-off)
    "adaptive": dict(
        ADAPTIVE, mtbfa_hours=positive(1.0e4, "design mean time between false alarms [h]")
    ),
    "threshold": _threshold("sigma-hat", " (also the clearing rule of the other detectors)"),
    "derivative": {
        "threshold": number(
            -1.0,
            lambda v: v < 0,
            "a negative number [1/s]",
            doc="alarm: d sigma-hat/dt (6.16) below this [1/s]",
        ),
        "hold": nonnegative(0.0, "hold time of the raise and the clear conditions [s]"),
    },
    "cusum": _CUSUM,
    "cusum_z": {
        "shift": positive(1.0, "shift of the normalized sigma increment to detect [-]"),
        "lrv": positive(0.25, "long-run variance of that increment (fault-free calibration)"),
    },
    **moved(KF_MOVED),
}

# plant states' diagonal of Q (6.42), shared by the window KF and SLS
_Q_DIAG = Field(
    list,
    [1.5e-3, 1.5e-3, 7.0e-5, 5.5e-4, 2.1e-3, 4.5e-7, 8.2e-7, 1.5e-7, 1.2e-7, 2.2e-8],
    lambda v: all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and 0 < x < math.inf for x in v
    ),
    "a list of positive numbers, one per plant state (6.42)",
    doc="Q = q * diag(Q_diag) on the plant states (6.42), one per plant state",
)

# estimators.window: the Kalman filter over a moving window (section 6.3, hawt_fdi_kf.window);
# defaults: the first experiment of 6.3.2 (w = 25, q = 1e-3, Q_vw = 0.1, R = R_smn)
WINDOW = {
    "enabled": _enabled("Kalman filter over a moving window (6.3)"),
    # w = 1 diverges (sigma-hat fits each innovation, the prior feeds it back)
    "w": Field(
        int,
        25,
        lambda v: 2 <= v <= 5000,
        "an integer window size in [2, 5000] samples",
        doc="window length [samples]",
    ),
    "q": positive(1.0e-3, "scale of Q on the plant states (6.42) [-]"),
    "Q_diag": _Q_DIAG,
    "Q_vw": positive(0.1, "variance of the wind random walk per sample [(m/s)^2]"),
    "R_scale": _R_scale("MIMO: rotor speed and nodding acceleration"),
    "filter_gain": unit_interval(0.02, "low-pass (6.43) of sigma-hat that the alarm watches [-]"),
    "threshold": _threshold("the filtered sigma-hat"),
    **moved(THRESHOLD_MOVED),
}

# estimators.sls: the nonlinear window problem solved by separable least squares (section 6.4,
# hawt_fdi_kf.sls); defaults: the experiment of 6.4.2 (w = 30, q = 1, Q_vw = 1.4, Q_c = 1e-3)
SLS = {
    "enabled": _enabled("separable least squares over a moving window (6.4)"),
    "w": Field(
        int,
        30,
        lambda v: 2 <= v <= 1000,
        "an integer window size in [2, 1000] samples",
        doc="window length [samples]",
    ),
    "q": positive(1.0, "scale of Q on the plant states (6.42) [-]"),
    "Q_diag": _Q_DIAG,
    "Q_vw": positive(1.4, "variance of the wind random walk per sample [(m/s)^2]"),
    "Q_c": positive(1.0e-3, "controller state noise (6.47)"),
    "R_scale": _R_scale("MIMO"),
    # the thesis's 0 < sigma < 1.2
    "sigma_min": number(0.0, doc="lower bound of the sigma search (6.56) [-]"),
    "sigma_max": positive(1.2, "upper bound of the sigma search (6.56) [-]"),
    "search_width": positive(0.2, "half-width of the bracket around the last sigma-hat [-]"),
    "xatol": positive(1.0e-4, "tolerance on sigma-hat of minimize_scalar(method='bounded') [-]"),
    # beyond the thesis: (6.51) leaves the command out
    "command_row": Field(
        bool,
        False,
        doc="read the controller state from the command, -C_bar x_bar = u + D_bar e (4.2), as "
        "a third measurement row",
    ),
    "command_R": positive(1.0e-8, "variance of the command row [rad^2]"),
    "filter_gain": unit_interval(0.02, "low-pass (6.43) of sigma-hat that the alarm watches [-]"),
    "threshold": _threshold("the filtered sigma-hat"),
    **moved(THRESHOLD_MOVED),
}


def check_threshold(section: dict[str, Any], path: str) -> None:
    """The clear threshold above the raise threshold (the alarm watches sigma-hat fall)."""
    th = section["threshold"]
    if th["clear"] <= th["raise"]:
        raise ConfigError(
            f"{path}.threshold.clear: expected above threshold.raise ({th['raise']}), "
            f"found {th['clear']!r}"
        )


check_kf = check_threshold  # the KF's cross-field check (hawt_fdi_kf.kinds)
