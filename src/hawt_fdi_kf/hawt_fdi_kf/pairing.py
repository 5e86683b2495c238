"""Pair per-topic messages by exact stamp into :class:`~hawt_fdi_kf.estimator.Sample` objects.

A stamp is released when all three values (rotor speed, nodding acceleration, pitch command) have
arrived; a stamp whose partner never comes is released with NaN for the missing values once a later
stamp is complete (or on :meth:`Pairer.flush`). Released samples are in stamp order. Duplicated
values for a stamp and stamps not newer than the last released one are dropped and counted.
At most ``max_pending`` stamps are kept (the oldest are released incomplete beyond that).
"""

from __future__ import annotations

import math

from hawt_fdi_kf.estimator import Sample

_FIELDS = ("rotor_speed", "acc_nodding", "pitch_command")


class Pairer:
    def __init__(self, max_pending: int = 100) -> None:
        self.max_pending = max_pending
        self._pending: dict[int, list[float | None]] = {}
        self.last_released: int | None = None
        self.counters = {"released": 0, "released_incomplete": 0, "dropped_duplicate": 0, "dropped_old": 0, "overflow": 0}

    def add_rotor_speed(self, stamp_ns: int, value: float) -> list[Sample]:
        return self._add(stamp_ns, 0, value)

    def add_tower_acceleration(self, stamp_ns: int, nodding: float) -> list[Sample]:
        return self._add(stamp_ns, 1, nodding)

    def add_pitch_command(self, stamp_ns: int, value: float) -> list[Sample]:
        return self._add(stamp_ns, 2, value)

    def _add(self, stamp_ns: int, i: int, value: float) -> list[Sample]:
        stamp_ns = int(stamp_ns)
        last = self.last_released
        if last is not None and stamp_ns <= last:
            self.counters["dropped_old"] += 1
            return []
        pending = self._pending
        row = pending.get(stamp_ns)
        if row is None:
            row = pending[stamp_ns] = [None, None, None]
        elif row[i] is not None:
            self.counters["dropped_duplicate"] += 1
            return []
        row[i] = float(value)
        if None not in row:
            if len(pending) == 1:  # the usual case: the only pending stamp is complete
                del pending[stamp_ns]
                self.counters["released"] += 1
                self.last_released = stamp_ns
                return [Sample(stamp_ns, row[0], row[1], row[2])]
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
            out.append(Sample(st, row[0], row[1], row[2]))
            c["released"] += 1
            self.last_released = st
        return out

    def flush(self) -> list[Sample]:
        """Release every pending stamp (incomplete ones with NaN)."""
        if not self._pending:
            return []
        return self._release_upto(max(self._pending))

    @property
    def pending(self) -> int:
        return len(self._pending)
