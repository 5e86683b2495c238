"""Raise/clear logic with hold times, shared by the threshold, CUSUM and probability detectors."""

from __future__ import annotations

from hawt_fdi_common.alarm import ERROR, OK, WARN

EPS_T = 1e-6  # [s] tolerance of hold-time comparisons on sample times (k * Ts in floats)


class HoldHysteresis:
    """Raise after a condition held ``raise_hold_s``, clear after another held ``clear_hold_s``.

    ``update(t, raise_condition, clear_condition) -> level``: OK -> WARN on the first sample with
    the raise condition (``onset_time`` = that t), WARN -> ERROR once it has held for
    ``raise_hold_s`` (t - onset >= hold), WARN -> OK if it stops before. In ERROR the level stays
    until the clear condition has held ``clear_hold_s``, then OK (onset reset). Times are the
    sample times passed in, so missing samples do not stretch the hold.

    Example:
        >>> hh = HoldHysteresis(raise_hold_s=0.2, clear_hold_s=0.1)
        >>> [hh.update(t, True, False) for t in (0.0, 0.1, 0.2)]
        [1, 1, 2]
        >>> [hh.update(t, False, True) for t in (0.3, 0.4)]
        [2, 0]
    """

    def __init__(self, raise_hold_s: float, clear_hold_s: float) -> None:
        self.raise_hold = max(0.0, float(raise_hold_s))
        self.clear_hold = max(0.0, float(clear_hold_s))
        self.reset()

    def reset(self) -> None:
        """Level OK, no onset."""
        self.level = OK
        self.onset_time: float | None = None
        self._clear_since: float | None = None

    def update(self, t: float, raise_condition: bool, clear_condition: bool) -> int:
        """One sample at time ``t`` [s]; returns the level."""
        if self.level == ERROR:
            if not clear_condition:
                self._clear_since = None
                return ERROR
            if self._clear_since is None:
                self._clear_since = t
            if t - self._clear_since >= self.clear_hold - EPS_T:
                self.reset()
            return self.level
        if raise_condition:
            if self.onset_time is None:
                self.onset_time = t
            held = t - self.onset_time >= self.raise_hold - EPS_T
            self.level = ERROR if held else WARN
            self._clear_since = None
        else:
            self.level = OK
            self.onset_time = None
        return self.level
