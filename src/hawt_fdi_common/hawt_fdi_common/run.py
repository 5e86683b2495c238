"""Run an estimator over a recorded or simulated run: the one loop of replay, evaluation,
calibration and the thesis experiments.

:func:`make_estimator` builds an estimator by its registered kind; :func:`run_estimator` steps
it with :meth:`Estimator.advance` over every sample of a
:class:`~hawt_controller.closed_loop.Run` or of blocks of paired samples (as bag replay reads
them) and collects the outputs as arrays. The
live node steps the same estimator through :meth:`Estimator.step`, which only wraps
:meth:`Estimator.advance`, so the numbers agree to the last bit.

Example:
    >>> from hawt_common.config import load_scenario
    >>> from hawt_controller.closed_loop import simulate
    >>> cfg = load_scenario(None, ["duration=20"])
    >>> out = run_estimator(make_estimator("kf", cfg), simulate(cfg))
    >>> out.values.shape
    (200, 6)
    >>> bool(0.8 < out.column("pitch_gain")[-1] < 1.2)
    True
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hawt_fdi_common import registry
from hawt_fdi_common.alarm import AlarmState
from hawt_fdi_common.estimator import Estimator
from hawt_fdi_common.inputs import CORE_INPUTS, Input

# a simulated run: hawt_controller.closed_loop.Run (its signals by name and stamps_ns)
Run = Any

# on_sample(index, stamp_ns, values, alarm, updated): a per-sample hook (alarm throttling in
# replay, likelihood ratios in the calibration)
SampleHook = Callable[[int, int, tuple[float, ...], AlarmState, bool], None]


def make_estimator(kind: str, cfg: dict[str, Any]) -> Estimator:
    """The estimator of the registered ``kind`` (:mod:`hawt_fdi_common.registry`) built from the
    scenario; :class:`~hawt_fdi_common.registry.RegistryError` for a kind that does not exist."""
    return registry.get(kind).make_estimator(cfg)


@dataclass
class EstimatorRun:
    """The outputs of an estimator over a run, one row per sample."""

    output_keys: tuple[str, ...]
    stamps_ns: np.ndarray  # int64
    values: np.ndarray  # (n, len(output_keys)) float64, in output_keys order
    level: np.ndarray  # int8 alarm level per sample
    updated: np.ndarray  # bool: the measurement update ran
    counters: dict[str, int] = field(default_factory=dict)

    @property
    def time(self) -> np.ndarray:
        """Sample times [s]."""
        return self.stamps_ns * 1e-9

    def column(self, key: str) -> np.ndarray:
        """The output ``key`` over the run."""
        return self.values[:, self.output_keys.index(key)]


def run_blocks(
    run: Run, inputs: tuple[Input, ...] = CORE_INPUTS
) -> Iterable[tuple[np.ndarray, np.ndarray]]:
    """A simulated run as one block of (stamps, rows of ``inputs``: by default rotor speed,
    acceleration and command); the run's signals carry the inputs' names."""
    rows = np.column_stack([run[i.name] for i in inputs])
    yield np.asarray(run.stamps_ns, dtype=np.int64), rows


def run_estimator(
    estimator: Estimator,
    source: Run | Iterable[tuple[np.ndarray, np.ndarray]],
    on_sample: SampleHook | None = None,
) -> EstimatorRun:
    """Step ``estimator`` over every sample of ``source`` and collect its outputs.

    ``source``: a simulated :class:`Run`, or blocks of paired samples ``(stamps_ns (n,),
    rows (n, k))`` with rows of the estimator's k absolute inputs in its kind's order
    (:attr:`~hawt_fdi_common.registry.EstimatorKind.inputs`; the three of a simulated run are
    rotor speed, nodding acceleration and pitch command).
    """
    if hasattr(source, "stamps_ns"):
        blocks = run_blocks(source, registry.get(estimator.kind).inputs)
    else:
        blocks = source
    advance = estimator.advance
    stamps: list[int] = []
    rows: list[tuple[float, ...]] = []
    levels: list[int] = []
    updated: list[bool] = []
    add_row, add_level, add_updated = rows.append, levels.append, updated.append
    for block_stamps, block_rows in blocks:
        st = block_stamps.tolist()
        samples = zip(st, *np.asarray(block_rows).T.tolist())
        for i, sample in enumerate(samples, len(stamps)):
            values, alarm, ok = advance(*sample)
            if on_sample is not None:
                on_sample(i, sample[0], values, alarm, ok)
            add_row(values)
            add_level(alarm.level)
            add_updated(ok)
        stamps += st
    keys = tuple(estimator.output_keys)
    return EstimatorRun(
        keys,
        np.array(stamps, dtype=np.int64),
        np.array(rows, dtype=np.float64).reshape(len(rows), len(keys)),
        np.array(levels, dtype=np.int8),
        np.array(updated, dtype=bool),
        dict(estimator.counters),
    )
