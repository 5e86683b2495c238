"""The schema sections of the IMM banks, ``estimators.imm_gain|imm_delay``, and their cross-field
check (registered with the kinds, :mod:`hawt_fdi_imm.kinds`).

Each detector's knobs nest under the detector's name (:class:`hawt_fdi_imm.estimator
.IMMEstimator` reads them): ``probability`` (1 - mu_nominal against thresholds), ``cusum`` (the
likelihood-ratio CUSUM of the modes) and ``adaptive``. Shared: ``probability.clear`` and
``probability.clear_hold`` are also the clearing rule of the ``cusum`` and ``adaptive``
detectors, ``cusum.warmup`` is also the adaptive detector's. The flat names of before stay as
moved keys (:data:`IMM_MOVED`): files and ``--set`` overrides that use them are mapped.
"""

from __future__ import annotations

import math
from typing import Any

from hawt_common.fields import Field, choice, moved, nonnegative, number, positive, unit_interval
from hawt_common.scenario_yaml import ConfigError
from hawt_fdi_common.schema import ADAPTIVE

# the flat names the detector knobs had before they nested under their detector
IMM_MOVED = {
    "threshold_raise": "probability.raise",
    "threshold_clear": "probability.clear",
    "hold": "probability.hold",
    "clear_hold": "probability.clear_hold",
    "cusum_h": "cusum.h",
    "cusum_warmup": "cusum.warmup",
}


def _probability(raise_: float, clear: float, hold: float) -> dict[str, Field]:
    """The probability rule: the faulty modes' probability 1 - mu_nominal."""
    return {
        "raise": unit_interval(raise_, "1 - mu_nominal above this: WARN, held hold s: ERROR [-]"),
        "clear": unit_interval(
            clear, "clear: 1 - mu_nominal below this for clear_hold s [-] (every detector)"
        ),
        "hold": nonnegative(hold, "hold time of the raise condition [s]"),
        "clear_hold": number(
            None,
            lambda v: v >= 0,
            "a number >= 0 or null (= hold)",
            nullable=True,
            doc="hold time of the clear condition [s] (null: hold; every detector)",
        ),
    }


IMM_GAIN = {
    "enabled": Field(bool, False, doc="run the IMM bank"),
    "values": Field(
        list,
        None,
        nullable=True,
        doc="model set: sigma_j [-] or T_j [s], the nominal among them (null: the kind's default, "
        "hawt_fdi_imm.banks)",
    ),
    "pi11": unit_interval(0.999, "probability of staying in a mode per sample [-]"),
    "transition": Field(
        list,
        None,
        nullable=True,
        doc="full N x N mode transition matrix; overrides pi11 (null: from pi11)",
    ),
    "Q_vw": positive(0.1, "variance of the wind random walk per sample [(m/s)^2]"),
    "R_scale": positive(1.0, "R = R_scale * R_smn (6.12) [-]"),
    "measurements": choice(
        "mimo",
        ("siso", "mimo"),
        "measurements: siso the rotor speed, mimo also the tower-top nodding acceleration",
    ),
    "prob_floor": number(
        1e-6,
        lambda v: 0 < v < 0.1,
        "a number in (0, 0.1)",
        doc="floor of every mode probability, so that a mode can always come back [-]",
    ),
    "likelihood": choice(
        "norm",
        ("norm", "determinant"),
        "|2 pi S| in the likelihood (table 7.1): the thesis's matrix 2-norm, or the determinant",
    ),
    "detector": choice(
        "adaptive",
        ("probability", "cusum", "adaptive"),
        "the fault detector (hawt_fdi_imm.estimator)",
    ),
    "probability": _probability(0.8, 0.3, 0.5),
    "cusum": {
        "h": positive(2.5, "likelihood-ratio CUSUM threshold [nats]"),
        "warmup": nonnegative(
            30.0, "time without evidence after the start (filter start-up) [s] (also adaptive)"
        ),
    },
    # the mode likelihood ratios are far from i.i.d. and Siegmund's ARL is very conservative for
    # them: at a design MTBFA of 0.01 h no false alarm in 12.7 h over 5 envelope points, and the
    # delays of 1000 h fall 3-4x (docs/evaluation/robustness.md, trade-off): a knob chosen on the
    # envelope, not a rate
    "adaptive": dict(
        ADAPTIVE, mtbfa_hours=positive(0.01, "design mean time between false alarms [h]")
    ),
    **moved(IMM_MOVED),
}

# Q_vw 0.1 instead of the thesis's 0.5: measured delays 22-36 s with 0.5, ~10 s with 0.1
IMM_DELAY = dict(
    IMM_GAIN,
    pi11=unit_interval(0.9995, "probability of staying in a mode per sample [-]"),
    Q_vw=positive(0.1, "variance of the wind random walk per sample [(m/s)^2]"),
    probability=_probability(0.9, 0.5, 1.0),
)


def check_imm(section: dict[str, Any], path: str) -> None:
    """A model set of at least two positive numbers; the clear threshold below the raise one."""
    vals = section["values"]
    if vals is not None and (
        len(vals) < 2
        or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < math.inf
            for v in vals
        )
    ):
        raise ConfigError(
            f"{path}.values: expected a list of at least 2 positive numbers, found {vals!r}"
        )
    p = section["probability"]
    if p["clear"] >= p["raise"]:
        raise ConfigError(
            f"{path}.probability.clear: expected below probability.raise ({p['raise']}), "
            f"found {p['clear']!r}"
        )
