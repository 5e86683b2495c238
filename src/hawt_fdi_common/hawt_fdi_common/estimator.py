"""The estimator interface every FDI estimator implements, and its sample and output types.

Node, bag replay, evaluation and the thesis experiments drive an estimator only through this
interface (:func:`hawt_fdi_common.run.run_estimator` offline, :class:`EstimatorNode` live), so
they run the same arithmetic and give the same numbers to the last bit.
"""

from __future__ import annotations

import copy
from typing import Any, NamedTuple, Protocol

from hawt_fdi_common.alarm import AlarmState
from hawt_fdi_common.inputs import CORE_INPUTS, Input, probe_value

# The input and health counters: ONE set of names for every estimator (KF, IMMs, window); the
# node publishes them on /diagnostics next to the pairer's counters.
COUNTERS = (
    "samples",  # samples given to advance()
    "updates",  # samples with a measurement update
    "skipped_updates",  # samples without one (no valid row, S not positive definite, gated,
    # refused stamp)
    "rows_skipped",  # missing, non-finite or implausible measurement rows
    "command_held",  # non-finite or implausible command: the last valid one is used
    "stale_samples",  # stamp not after the last accepted one: refused
    "gap_predictions",  # prediction-only cycles bridging a stamp gap (IMM only)
    "resets",  # filter re-initialised (divergence, clock re-synchronisation, long gap)
    "non_finite_outputs",  # ... of which because its outputs were not finite
    "rejected_inputs",  # values outside the physical bounds of guard.* (hawt_fdi_common.guard)
    "missing_inputs",  # inputs the estimator uses that were NaN (absent): skipped, alarm shown
    "rejected_stamps",  # stamps refused: old, duplicated, or too far in the future
    "gated",  # updates refused by the chi-square gate on the normalized innovation
    "diverged",  # divergence detected (non-finite, states out of bounds, persistent gating)
    "resyncs",  # clock jumps accepted after guard.resync_samples consistent stamps
    "input_gaps",  # gaps in the stamps: samples lost on the way (a cut link; guard item 5)
    "gap_samples",  # ... the samples they miss
)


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

    kind: str  # its registered kind, one spelling everywhere (hawt_fdi_common.registry)
    output_keys: tuple[str, ...]  # the order of the values :meth:`advance` returns
    counters: dict[str, int]  # input and health counters (names in :data:`COUNTERS`)

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> Estimator:
        """Build the estimator from a validated scenario (the IMM also takes its bank kind,
        ``from_config(cfg, kind="gain" | "delay")``; :func:`hawt_fdi_common.run.make_estimator`
        builds any registered kind by name)."""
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


def output_of(estimator: Estimator, sample: Sample) -> Output:
    """:meth:`Estimator.advance` on ``sample``, wrapped into an :class:`Output` (every
    estimator's :meth:`~Estimator.step`)."""
    values, alarm, updated = estimator.advance(*sample)
    return Output(int(sample[0]), dict(zip(estimator.output_keys, values)), alarm, updated)


def warm_up(estimator: Estimator, inputs: tuple[Input, ...] = CORE_INPUTS) -> None:
    """Load the estimator's compiled (numba) code now, by stepping a copy of it twice with
    plausible ``inputs`` (its kind's, :mod:`hawt_fdi_common.inputs`), so that its first real
    sample costs what every sample costs (the nodes call it before subscribing; a cached load
    takes about 0.2 s, a cold compile much longer)."""
    probe = copy.deepcopy(estimator)
    omega, theta = getattr(estimator, "Omega_bar", 1.0), getattr(estimator, "theta_bar", 0.0)
    row = [probe_value(i, omega, theta) for i in inputs]
    for k in (1, 2):
        probe.advance(k * 100_000_000, *row)
