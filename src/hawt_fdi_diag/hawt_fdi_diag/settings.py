"""The knobs of the diagnosis, defaults and meanings in one place: the schema section
``estimators.diagnosis`` (:mod:`hawt_fdi_diag.schema`) is made from this dataclass."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any


def _knob(default: float, doc: str) -> Any:
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True)
class DiagnoserSettings:
    """Windows, memories and rates of the diagnosis (:mod:`hawt_fdi_diag.diagnoser`)."""

    mtbfa_hours: float = _knob(1e4, "per test: the thresholds' mean time between false alarms [h]")
    pitch_window: int = _knob(50, "samples of the pitch path's gain and structure tests")
    speed_window: int = _knob(5, "samples of the rotor-generator speed test")
    stuck_samples: int = _knob(8, "samples of a reading that does not move: stuck")
    dropout_samples: int = _knob(10, "samples of a missing reading: that sensor's fault")
    acc_block: int = _knob(100, "samples per block mean of the nodding acceleration")
    acc_blocks: int = _knob(3, "block means in the accelerometer offset's chi-square test")
    acc_warmup: int = _knob(6, "blocks learned before the accelerometer offset is tested")
    memory: float = _knob(6000.0, "samples of the learned noise levels")
    hp_tau: float = _knob(300.0, "samples: the pitch's operating point (high-pass)")
    agree_factor: float = _knob(2.0, "sigma-hat this many times nearer g than 1 (or 1 than g)")
    agree_samples: int = _knob(10, "... for this many samples in a row")
    gain_hold: float = _knob(7.5, "s the gain anomaly lasts before it is the actuator's: longer "
                             "than a switched delay's transient takes to cross the window [s]")
    sensor_wait: float = _knob(30.0, "sigma-hat near 1 this long: the pitch sensor [s]")
    delay_step: float = _knob(0.2, "the delay fault's delay, added to the nominal [s]")
    step_sigmas: float = _knob(6.0, "a pitch reading's one-sample jump no actuator makes [sigma]")
    structure_gain_band: float = _knob(0.15, "a delay or dynamics fault keeps the gain this near 1")
    gain_clear: float = _knob(10.0, "s without a gain anomaly before a structure is named [s]")
    structure_hold: float = _knob(5.0, "s the structural CUSUM stays above its threshold [s]")

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> DiagnoserSettings:
        """The settings of a validated scenario (``estimators.diagnosis``)."""
        section = cfg["estimators"]["diagnosis"]
        return cls(**{f.name: section[f.name] for f in fields(cls)})
