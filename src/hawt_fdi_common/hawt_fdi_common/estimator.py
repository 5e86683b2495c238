"""The estimator interface every FDI estimator implements, and its sample and output types.

Node, bag replay, evaluation and the thesis experiments drive an estimator only through this
interface (:func:`hawt_analysis.run.run_estimator` offline, :class:`EstimatorNode` live), so
they run the same arithmetic and give the same numbers to the last bit.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

from hawt_fdi_common.alarm import AlarmState


class Sample(NamedTuple):
    """One paired sample, absolute values as on the topics (NaN = missing/bad).

    Immutable; a NamedTuple rather than a frozen dataclass because it is built once per sample on
    the replay hot path (a frozen dataclass costs a microsecond per construction)."""

    stamp_ns: int
    rotor_speed: float  # rad/s
    acc_nodding: float  # m/s^2
    pitch_command: float  # rad; NaN -> the last valid command is used


class Output(NamedTuple):
    """One estimator output (immutable, see :class:`Sample` for the choice of NamedTuple)."""

    stamp_ns: int
    values: dict[str, float]
    alarm: AlarmState
    updated: bool  # False if the measurement update was skipped


class Estimator(Protocol):
    """A streaming estimator: one paired :class:`Sample` in, values and an alarm out."""

    kind: str  # the estimator kind, one spelling everywhere: 'kf', 'imm_gain', 'imm_delay'
    output_keys: tuple[str, ...]  # the order of the values :meth:`advance` returns
    counters: dict[str, int]  # input and health counters (names in :data:`COUNTERS`)

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> Estimator:
        """Build the estimator from a validated scenario."""
        ...

    def advance(
        self, stamp: int, rotor_speed: float, acc_nodding: float, pitch_command: float
    ) -> tuple[tuple[float, ...], AlarmState, bool]:
        """One sample: (values in :attr:`output_keys` order, the alarm, whether it updated)."""
        ...

    def step(self, sample: Sample) -> Output:
        """:meth:`advance` wrapped into an :class:`Output` (the node's entry)."""
        ...

    def reset(self) -> None:
        """Re-initialise the filter and the detector."""
        ...
