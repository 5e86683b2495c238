"""External excitation of the closed loop: a seeded random binary signal (beyond the thesis).

The thesis (5.3) shows that without an external signal closed-loop identification finds the
inverse controller. ``controller.excitation`` adds a random binary signal r(k) = +-amplitude to
the PI output (before the pitch limits, :meth:`hawt_controller.pi.PIController.step`). Time is
cut into blocks of ``hold`` = ceil(min_hold / Ts) samples; block j = floor(k / hold) takes the
sign of the top bit of a SplitMix64 hash of (seed, j) (Steele, Lea & Flood 2014): a pure
function of the sample's stamp, so the node (stamps from the plant) and the offline loop
(sample index) give the same bits, a restarted controller continues the same sequence, and a
stamp far in the future costs nothing. Consecutive blocks can share a sign, so every level is
held for at least ``min_hold``; the bits are independent and equiprobable, so the spectrum is
that of a random binary signal with clock period hold * Ts: flat to within 3 dB up to
about 2.8 / (hold Ts) rad/s (first zero at 2 pi / (hold Ts)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hawt_common.config import sample_time_ns

_M64 = (1 << 64) - 1


def splitmix64(x: int) -> int:
    """The SplitMix64 finalizer of ``x`` (mod 2^64): a bijective 64-bit hash."""
    z = (x + 0x9E3779B97F4A7C15) & _M64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
    return z ^ (z >> 31)


@dataclass(frozen=True)
class Excitation:
    """r(stamp) [rad]: +-amplitude per block of ``hold_ns``; amplitude 0 is no excitation."""

    amplitude: float
    hold_ns: int  # block length [ns], a whole number of samples
    seed: int

    @property
    def enabled(self) -> bool:
        """True if the signal is not identically zero."""
        return self.amplitude != 0.0

    def at(self, stamp_ns: int) -> float:
        """r at the sample stamped ``stamp_ns`` [ns]; 0.0 when disabled."""
        if not self.enabled:
            return 0.0
        j = stamp_ns // self.hold_ns
        bit = splitmix64(splitmix64(self.seed) ^ (j & _M64)) >> 63
        return self.amplitude if bit else -self.amplitude


def excitation_from_config(cfg: dict[str, Any]) -> Excitation:
    """The scenario's ``controller.excitation`` (amplitude 0 when ``kind`` is ``none``)."""
    e = cfg["controller"]["excitation"]
    dt_ns = sample_time_ns(cfg)
    hold = max(1, math.ceil(e["min_hold"] / cfg["sample_time"] - 1e-9))
    amplitude = float(e["amplitude"]) if e["kind"] == "prbs" else 0.0
    return Excitation(amplitude, hold * dt_ns, int(e["seed"]))
