"""Pair per-topic messages by exact stamp into :class:`~hawt_fdi_kf.estimator.Sample` objects.

A stamp is released when all three values (rotor speed, nodding acceleration, pitch command) have
arrived; a stamp whose partner never comes is released with NaN for the missing values once a later
stamp is complete (or on :meth:`Pairer.flush`). Released samples are in stamp order. Duplicated
values for a stamp and stamps not newer than the last released one are dropped and counted.
At most ``max_pending`` stamps are kept (the oldest are released incomplete beyond that).
Stamp sanity: a stamp more than ``max_ahead_ns`` after the last released one is dropped
(``dropped_future``) and never moves the pairer's "now", so a few messages stamped far in the
future cannot make every later message "old" (:meth:`Pairer.from_config`: ``guard.future_samples``
sample times, the estimator guard's window).

:meth:`Pairer.add_groups` is the bulk entry of bag replay: it takes the leading run of complete
groups (the values of one stamp next to each other, stamps increasing) of a block of messages at
once, with the result the per-message calls would give.

``fields`` > 3 pairs further inputs after the three (:meth:`Pairer.add`, index 3 on; e.g. the
diagnosis's measured pitch): a stamp is then complete when all of them have arrived, and its
sample is a plain tuple ``(stamp_ns, v0, ..., v_{fields-1})`` rather than a :class:`Sample`
(whose layout it extends).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from hawt_fdi_common.estimator import Sample

_FIELDS = ("rotor_speed", "acc_nodding", "pitch_command")


class Pairer:
    """Pairs the three inputs by exact stamp into samples released in stamp order (module text)."""

    def __init__(
        self, max_pending: int = 100, max_ahead_ns: int | None = None, fields: int = 3
    ) -> None:
        if fields < 3:
            raise ValueError(f"a pairer pairs at least the 3 inputs, found fields={fields}")
        self.fields = fields
        self.max_pending = max_pending
        self.max_ahead_ns = max_ahead_ns  # None: no bound
        self._pending: dict[int, list[float | None]] = {}
        self.last_released: int | None = None
        self.counters = {
            "released": 0,
            "released_incomplete": 0,
            "dropped_duplicate": 0,
            "dropped_old": 0,
            "overflow": 0,
            "dropped_future": 0,
        }

    @classmethod
    def from_config(cls, cfg: dict[str, Any], fields: int = 3) -> Pairer:
        """The pairer of ``fields`` inputs for a validated scenario: stamps at most
        ``guard.future_samples`` sample times ahead of the last released one, and as many
        pending stamps: one topic's burst may lag another's by that much (a link back after a
        cut) before samples go incomplete."""
        dt_ns = int(round(cfg["sample_time"] * 1e9))
        n = cfg["guard"]["future_samples"]
        return cls(max_pending=n, max_ahead_ns=n * dt_ns, fields=fields)

    def add_rotor_speed(self, stamp_ns: int, value: float) -> list[Sample]:
        """Add a measured rotor speed [rad/s]; return the samples this releases."""
        return self._add(stamp_ns, 0, value)

    def add_tower_acceleration(self, stamp_ns: int, nodding: float) -> list[Sample]:
        """Add a measured nodding acceleration [m/s^2]; return the samples this releases."""
        return self._add(stamp_ns, 1, nodding)

    def add_pitch_command(self, stamp_ns: int, value: float) -> list[Sample]:
        """Add a pitch command [rad]; return the samples this releases."""
        return self._add(stamp_ns, 2, value)

    def add(self, stamp_ns: int, index: int, value: float) -> list[Sample]:
        """Add input ``index`` (0 rotor speed, 1 nodding acceleration, 2 pitch command, 3... the
        further fields); return the samples this releases."""
        if not 0 <= index < self.fields:
            raise ValueError(f"input index: expected 0..{self.fields - 1}, found {index}")
        return self._add(stamp_ns, index, value)

    def add_groups(
        self, kinds: np.ndarray, stamps: np.ndarray, values: np.ndarray
    ) -> tuple[int, np.ndarray]:
        """Pair the leading complete groups of a block of messages in one go.

        ``kinds[i]`` is the input index of message i (0 rotor speed, 1 tower acceleration,
        2 pitch command, 3... the further fields) with ``stamps[i]`` and ``values[i]``. With
        nothing pending, the longest prefix made of groups (``fields`` messages with one stamp and
        every kind once, each stamp newer than the one before and than the last released)
        releases exactly what the per-message calls would: one sample per group, in order.
        Returns (``fields`` n messages consumed, an (n, fields) float64 array of the inputs); the
        samples' stamps are ``stamps[0:fields n:fields]``. The caller feeds the remaining
        messages one by one; a prefix it declines (n = 0) is always safe.
        ``counters["released"]`` counts the n samples.
        """
        f = self.fields
        n = len(kinds) // f
        if self._pending or n == 0:
            return 0, np.empty((0, f))
        k = np.asarray(kinds[: f * n]).reshape(n, f)
        st = np.asarray(stamps[: f * n]).reshape(n, f)
        first = st[:, 0]
        ok = (st == first[:, None]).all(axis=1)
        ok &= (1 << k.astype(np.int64)).sum(axis=1) == (1 << f) - 1  # each kind once
        prev = np.empty(n, np.int64)
        prev[0] = np.iinfo(np.int64).min if self.last_released is None else self.last_released
        prev[1:] = first[:-1]
        ok &= first > prev
        if self.max_ahead_ns is not None:
            ok[1:] &= first[1:] - prev[1:] <= self.max_ahead_ns
            if self.last_released is not None:
                ok[0] &= first[0] - prev[0] <= self.max_ahead_ns
        bad = np.flatnonzero(~ok)
        n_ok = int(bad[0]) if len(bad) else n
        if n_ok == 0:
            return 0, np.empty((0, f))
        out = np.empty((n_ok, f))
        out[np.arange(n_ok)[:, None], k[:n_ok]] = np.asarray(
            values[: f * n_ok], dtype=np.float64
        ).reshape(n_ok, f)
        self.counters["released"] += n_ok
        self.last_released = int(first[n_ok - 1])
        return f * n_ok, out

    def add_messages(
        self, kinds: np.ndarray, stamps: np.ndarray, values: np.ndarray
    ) -> Iterator[tuple[np.ndarray, np.ndarray, bool]]:
        """Every message of a block, in order (``kinds``, ``stamps``, ``values`` as for
        :meth:`add_groups`): the runs of complete groups in bulk, anything else one message at a
        time, with the samples the per-message calls would release, in the same order.

        Yields (stamps (n,) int64, samples (n, fields), stepwise): ``stepwise`` True means each
        sample was released by its own message, so after sample i the live node's
        ``counters["released"]`` was ``counters["released"] - n + i + 1`` (the other counters
        unchanged); False means all n came from one message (the counters are the current ones).
        The consumer handles each yield before the next message is paired, as the live node
        does."""
        add, f = self._add, self.fields
        i, m = 0, len(kinds)
        while i < m:
            used, block = self.add_groups(kinds[i:], stamps[i:], values[i:])
            if used:
                yield stamps[i : i + used : f], block, True
                i += used
                continue
            stop = i + f  # one at a time: at least a group's worth, then until nothing is pending
            while i < m and (i < stop or self._pending):
                out = add(int(stamps[i]), int(kinds[i]), float(values[i]))
                if out:
                    yield (
                        np.array([o[0] for o in out], np.int64),
                        np.array([o[1:] for o in out], np.float64),
                        False,
                    )
                i += 1

    def _add(self, stamp_ns: int, i: int, value: float) -> list[Sample]:
        stamp_ns = int(stamp_ns)
        last = self.last_released
        if last is not None:
            if stamp_ns <= last:
                self.counters["dropped_old"] += 1
                return []
            ahead = self.max_ahead_ns
            if ahead is not None and stamp_ns - last > ahead:
                self.counters["dropped_future"] += 1
                return []
        pending = self._pending
        row = pending.get(stamp_ns)
        if row is None:
            row = pending[stamp_ns] = [None] * self.fields
        elif row[i] is not None:
            self.counters["dropped_duplicate"] += 1
            return []
        row[i] = float(value)
        if None not in row:
            if len(pending) == 1:  # the usual case: the only pending stamp is complete
                del pending[stamp_ns]
                self.counters["released"] += 1
                self.last_released = stamp_ns
                return [self._sample(stamp_ns, row)]
            out = self._release_upto(stamp_ns)
        else:
            out = []
        if len(pending) > self.max_pending:
            self.counters["overflow"] += 1
            out += self._release_upto(min(pending))
        return out

    def _release_upto(self, stamp_ns: int) -> list[Sample]:
        out = []
        c = self.counters
        for st in sorted(s for s in self._pending if s <= stamp_ns):
            row = self._pending.pop(st)
            if None in row:
                c["released_incomplete"] += 1
                row = [math.nan if v is None else v for v in row]
            out.append(self._sample(st, row))
            c["released"] += 1
            self.last_released = st
        return out

    def _sample(self, stamp_ns: int, row: list) -> Sample:
        if self.fields == 3:
            return Sample(stamp_ns, row[0], row[1], row[2])
        return (stamp_ns, *row)  # type: ignore[return-value]  # Sample's layout, extended

    def flush(self) -> list[Sample]:
        """Release every pending stamp (incomplete ones with NaN)."""
        if not self._pending:
            return []
        return self._release_upto(max(self._pending))

    @property
    def pending(self) -> int:
        """Number of stamps waiting for a partner."""
        return len(self._pending)
