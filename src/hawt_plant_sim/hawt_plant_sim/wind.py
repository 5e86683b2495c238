"""Rotor-effective wind speed (section 3.1.1): synthetic by inverse FFT, or a user CSV.

The synthetic signal is the mean wind plus turbulence whose one-sided spectrum is the Kaimal
spectrum (IEC 61400-1) or the longitudinal von Karman spectrum (``wind.spectrum``), low-passed
by a first-order rotor-averaging admittance, with a share of the variance moved into narrow
peaks at 3p and 6p (the blade-passage harmonics of the rotor speed). The realization uses a
uniformly distributed random phase in [0, 2 pi) for every frequency point and an inverse FFT,
seeded for reproducibility. With ``wind.mean_profile`` (time, mean wind) points, the mean moves
piecewise linearly (:func:`mean_profile`) and the turbulence, drawn for ``wind.mean``, is scaled
by the local mean over ``wind.mean`` (the intensity is kept). The deterministic events of
:mod:`hawt_plant_sim.gusts` (IEC extreme operating gusts, steps, ramps) are added to the series,
synthetic or CSV.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from hawt_common.errors import HawtError

from hawt_plant_sim.gusts import event_series

# IEC 61400-1 ed. 2 (1999), annex B: Kaimal integral parameter L_k = 8.1 Lambda_1, von Karman
# integral scale L = 3.5 Lambda_1 for the same turbulence scale parameter Lambda_1 (their
# inertial subranges then agree: 6^(-5/3) L_k^(-2/3) = 70.8^(-5/6) L^(-2/3) within 1 %)
VON_KARMAN_PER_KAIMAL_LENGTH = 3.5 / 8.1


class WindError(HawtError, ValueError):
    """A wind time series cannot be produced or read."""


def kaimal_psd(f: np.ndarray, mean: float, sigma: float, length: float) -> np.ndarray:
    """One-sided Kaimal spectrum S(f) [(m/s)^2/Hz]: sigma^2 4L/V / (1 + 6 f L/V)^(5/3)."""
    return sigma**2 * 4.0 * length / mean / (1.0 + 6.0 * f * length / mean) ** (5.0 / 3.0)


def von_karman_psd(f: np.ndarray, mean: float, sigma: float, length: float) -> np.ndarray:
    """One-sided longitudinal von Karman spectrum S(f) [(m/s)^2/Hz] (IEC 61400-1 ed. 2, annex B;
    ESDU 85020): sigma^2 4L/V / (1 + 70.8 (f L/V)^2)^(5/6)."""
    return sigma**2 * 4.0 * length / mean / (1.0 + 70.8 * (f * length / mean) ** 2) ** (5.0 / 6.0)


def turbulence_psd(f: np.ndarray, wind: dict[str, Any]) -> np.ndarray:
    """The point spectrum of ``wind.spectrum`` at ``wind.mean`` and ``turbulence_intensity``."""
    mean = wind["mean"]
    sigma = wind["turbulence_intensity"] * mean
    if wind["spectrum"] == "von_karman":
        length = wind["von_karman_length_scale"]
        if length is None:
            length = VON_KARMAN_PER_KAIMAL_LENGTH * wind["length_scale"]
        return von_karman_psd(f, mean, sigma, length)
    return kaimal_psd(f, mean, sigma, wind["length_scale"])


def rotor_effective_psd(
    f: np.ndarray, wind: dict[str, Any], rotor_radius: float, rotor_speed: float
) -> np.ndarray:
    """Turbulence spectrum, rotor-averaged, with variance shares moved to 3p and 6p peaks."""
    mean = wind["mean"]
    S = turbulence_psd(f, wind)
    tau = wind["rotor_averaging"] * rotor_radius / mean
    S = S / (1.0 + (2.0 * math.pi * f * tau) ** 2)
    df = f[1] - f[0] if len(f) > 1 else 1.0
    total = float(np.sum(S) * df)
    f_1p = rotor_speed / (2.0 * math.pi)
    shares = {3: wind["p3_fraction"], 6: wind["p6_fraction"]}
    S = S * max(0.0, 1.0 - sum(shares.values()))
    for harmonic, share in shares.items():
        fc = harmonic * f_1p
        width = max(wind["peak_width"] * fc, df)
        bump = np.exp(-0.5 * ((f - fc) / width) ** 2)
        norm = float(np.sum(bump) * df)
        if norm > 0:
            S = S + share * total * bump / norm
    return S


def synthetic_wind(
    n: int, Ts: float, wind: dict[str, Any], seed: int, rotor_radius: float, rotor_speed: float
) -> np.ndarray:
    """Absolute rotor-effective wind speed V_w(k Ts), k = 0..n-1 [m/s]."""
    if n < 2:
        return np.full(n, wind["mean"])
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x57494E44]))  # "WIND"
    m = n // 2 + 1
    f = np.arange(m) / (n * Ts)
    S = rotor_effective_psd(f, wind, rotor_radius, rotor_speed)
    S[0] = 0.0
    df = 1.0 / (n * Ts)
    amplitude = np.sqrt(2.0 * S * df)  # cosine amplitude of each frequency point
    phase = rng.uniform(0.0, 2.0 * math.pi, size=m)
    X = 0.5 * n * amplitude * np.exp(1j * phase)
    return wind["mean"] + np.fft.irfft(X, n=n)


def csv_wind(path: str | Path, n: int, Ts: float, max_gap: float = 1.0) -> np.ndarray:
    """Read ``time,wind_speed`` rows (seconds, m/s; header optional) and sample at k Ts.

    A time step larger than ``max_gap`` [s] between consecutive rows is a gap and is refused
    (``wind.csv_max_gap``): interpolating across it would invent the missing wind.
    """
    p = Path(path)
    try:
        raw = np.genfromtxt(p, delimiter=",", comments="#", dtype=float)
    except OSError as exc:
        raise WindError(f"wind CSV {str(p)!r}: cannot read: {exc}") from None
    except UnicodeDecodeError:
        raise WindError(
            f"wind CSV {str(p)!r}: expected UTF-8 text 'time,wind_speed' rows, found binary data"
        ) from None
    except ValueError as exc:
        raise WindError(
            f"wind CSV {str(p)!r}: expected numeric 'time,wind_speed' rows: {exc}"
        ) from None
    raw = np.atleast_2d(raw)
    if raw.shape[1] != 2:
        raise WindError(
            f"wind CSV {str(p)!r}: expected 2 columns (time [s], wind speed [m/s]), "
            f"found {raw.shape[1]}"
        )
    raw = raw[~np.isnan(raw).all(axis=1)]
    if np.isnan(raw).any():
        raise WindError(
            f"wind CSV {str(p)!r}: expected numbers in every row, "
            "found an empty or non-numeric cell"
        )
    t, v = raw[:, 0], raw[:, 1]
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise WindError(
            f"wind CSV {str(p)!r}: expected at least 2 rows with strictly increasing time"
        )
    t_end = (n - 1) * Ts
    if t[0] > 0.0 or t[-1] < t_end - 1e-9:
        raise WindError(
            f"wind CSV {str(p)!r}: expected time to cover [0, {t_end:g}] s, "
            f"found [{t[0]:g}, {t[-1]:g}] s"
        )
    if np.any(v <= 0) or not np.all(np.isfinite(v)):
        raise WindError(f"wind CSV {str(p)!r}: expected positive finite wind speeds")
    steps = np.diff(t)
    worst = int(np.argmax(steps))
    if steps[worst] > max_gap:
        raise WindError(
            f"wind CSV {str(p)!r}: expected a time step <= wind.csv_max_gap ({max_gap:g} s) "
            f"between rows, found a gap of {steps[worst]:g} s after t = {t[worst]:g} s"
        )
    return np.interp(np.arange(n) * Ts, t, v)


def check_csv(path: str | Path, n: int, Ts: float, max_gap: float = 1.0) -> None:
    """Raise :class:`WindError` unless the CSV at ``path`` gives ``n`` samples at ``Ts``.

    The launcher's preflight calls this before anything starts, so that a missing or malformed
    file is refused before a bag directory or a node exists.
    """
    csv_wind(path, n, Ts, max_gap)


def profile_points(wind: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The ``wind.mean_profile`` points as (times [s], mean winds [m/s]) arrays."""
    pts = np.asarray(wind.get("mean_profile") or [], dtype=float).reshape(-1, 2)
    return pts[:, 0], pts[:, 1]


def mean_profile(t: np.ndarray, wind: dict[str, Any]) -> np.ndarray:
    """The mean wind [m/s] at times ``t`` [s]: ``wind.mean`` without a profile, else the
    profile's points joined by straight lines (held before the first and after the last; two
    points at one time are a step, the later one applying from that time on)."""
    t = np.asarray(t, dtype=float)
    times, values = profile_points(wind)
    if len(times) == 0:
        return np.full(t.shape, float(wind["mean"]))
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
    j = np.minimum(i + 1, len(times) - 1)
    span = times[j] - times[i]
    frac = np.where(span > 0, (t - times[i]) / np.where(span > 0, span, 1.0), 0.0)
    frac = np.clip(frac, 0.0, 1.0)
    return values[i] + frac * (values[j] - values[i])


def initial_mean_wind(cfg: dict[str, Any]) -> float:
    """The mean wind at t = 0 [m/s] (where a nonlinear plant starts in its steady state)."""
    return float(mean_profile(np.zeros(1), cfg["wind"])[0])


def wind_series(cfg: dict[str, Any]) -> np.ndarray:
    """The scenario's absolute wind speed, one value per sample."""
    n = int(round(cfg["duration"] / cfg["sample_time"]))
    Ts = cfg["sample_time"]
    w = cfg["wind"]
    if w["source"] == "csv":
        v = csv_wind(w["csv"], n, Ts, w["csv_max_gap"])
    else:
        t = cfg["turbine"]
        v = synthetic_wind(n, Ts, w, cfg["seed"], t["R_b"], t["Omega_r"])
        if w.get("mean_profile"):
            m = mean_profile(np.arange(n) * Ts, w)
            v = m + (v - w["mean"]) * (m / w["mean"])
    if w["events"] or w["eog_period"] is not None:
        v = v + event_series(np.arange(n) * Ts, cfg)
    return v
