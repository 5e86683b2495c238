"""Rotor performance tables Cp, Ct, Cq(lambda, theta) in ROSCO's ``Cp_Ct_Cq`` text format.

The aerodynamic torque and thrust (3.2)-(3.3) are T_a = 1/2 rho pi R^3 V^2 Cq(lambda, theta) and
F_a = 1/2 rho pi R^2 V^2 Ct(lambda, theta), lambda = Omega_r R / V (3.4). A table gives the
coefficients on a (TSR, pitch) grid; :class:`RotorTable` interpolates them with interpolating
bicubic splines (``scipy.interpolate.RectBivariateSpline``, s = 0), so that the coefficients and
their partial derivatives (the thesis's dCq/dtheta, dCq/dlambda, dCt/dtheta, dCt/dlambda of
(3.19)-(3.20)) are smooth. Queries outside the grid are refused: the tables are not meant to be
extrapolated.

The file format (ROSCO toolbox, ``write_rotor_performance``)::

    # Pitch angle vector, 34 entries - x axis (matrix columns) (deg)
    -3.0 -2.0 ...
    # TSR vector, 13 entries - y axis (matrix rows) (-)
    2.0 2.5 ...
    # Wind speed vector - z axis (m/s)
    14.53
    # Power coefficient
    <one row per TSR, one column per pitch>
    # Thrust coefficient
    ...
    # Torque coefficient
    ...

Example:
    >>> t = load_table("thesis_6mw")
    >>> round(t.coefficients(1.162 * 64.5 / 14.53, 0.136).Cq, 4)
    0.049
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from hawt_common.errors import HawtError
from scipy.interpolate import RectBivariateSpline

TABLES = Path(__file__).resolve().parent / "tables"
PRESETS = {
    "thesis_6mw": TABLES / "Cp_Ct_Cq.thesis_6mw.txt",
    "nrel_5mw": TABLES / "Cp_Ct_Cq.NREL5MW.txt",
}
# the section headers of the format, in file order (matched case-insensitively, as prefixes)
_HEADERS = (
    ("pitch", "pitch angle vector"),
    ("tsr", "tsr vector"),
    ("wind", "wind speed vector"),
    ("cp", "power coefficient"),
    ("ct", "thrust coefficient"),
    ("cq", "torque coefficient"),
)


class RotorTableError(HawtError, ValueError):
    """A rotor table cannot be read, or a query lies outside its grid."""


@dataclass(frozen=True)
class AeroCoefficients:
    """Cq, Ct and their partial derivatives at one (lambda, theta) (section 3.2.1)."""

    Cq: float
    Ct: float
    dCq_dtheta: float  # [1/rad]
    dCq_dlambda: float  # [-]
    dCt_dtheta: float  # [1/rad]
    dCt_dlambda: float  # [-]


def _sections(text: str, where: str) -> dict[str, list[list[float]]]:
    """The numeric rows under each known header, keyed by :data:`_HEADERS` names."""
    out: dict[str, list[list[float]]] = {}
    current: str | None = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            head = line.lstrip("#").strip().lower()
            current = next((k for k, h in _HEADERS if head.startswith(h)), None)
            if current is not None:
                out[current] = []
            continue
        if current is None:
            raise RotorTableError(
                f"{where}:{lineno}: expected numbers only under a known '# ...' header "
                f"({', '.join(h for _, h in _HEADERS)}), found {line[:40]!r} before any"
            )
        try:
            out[current].append([float(v) for v in line.split()])
        except ValueError:
            raise RotorTableError(
                f"{where}:{lineno}: expected numbers separated by spaces, found {line[:40]!r}"
            ) from None
    missing = [h for k, h in _HEADERS if k != "wind" and k not in out]
    if missing:
        raise RotorTableError(f"{where}: expected a '# {missing[0]}' section, found none")
    return out


def _vector(rows: list[list[float]], name: str, where: str) -> np.ndarray:
    """One strictly increasing, finite grid vector on one line."""
    if len(rows) != 1 or len(rows[0]) < 4:
        raise RotorTableError(
            f"{where}: expected the {name} vector as one line of at least 4 numbers, found "
            f"{len(rows)} line(s) of {[len(r) for r in rows]} numbers"
        )
    v = np.array(rows[0])
    if not np.all(np.isfinite(v)) or np.any(np.diff(v) <= 0):
        raise RotorTableError(
            f"{where}: expected a strictly increasing finite {name} vector, found {rows[0]}"
        )
    return v


def _matrix(rows: list[list[float]], name: str, shape: tuple[int, int], where: str) -> np.ndarray:
    """One coefficient matrix of ``shape`` (rows TSR, columns pitch), finite."""
    widths = sorted({len(r) for r in rows})
    if len(rows) != shape[0] or widths != [shape[1]]:
        raise RotorTableError(
            f"{where}: expected the {name} matrix as {shape[0]} rows (TSR) of {shape[1]} "
            f"numbers (pitch), found {len(rows)} rows of {widths} numbers"
        )
    m = np.array(rows)
    if not np.all(np.isfinite(m)):
        raise RotorTableError(f"{where}: expected finite {name} values, found nan or inf")
    return m


@dataclass(frozen=True, eq=False)
class RotorTable:
    """Cp, Ct, Cq on a grid (rows TSR, columns pitch [rad]), with bicubic interpolation."""

    name: str
    pitch: np.ndarray  # [rad], increasing
    tsr: np.ndarray  # [-], increasing
    cp: np.ndarray
    ct: np.ndarray
    cq: np.ndarray
    _splines: dict[str, RectBivariateSpline] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        splines = {
            k: RectBivariateSpline(self.tsr, self.pitch, getattr(self, k), kx=3, ky=3, s=0)
            for k in ("cp", "ct", "cq")
        }
        object.__setattr__(self, "_splines", splines)

    def spline(self, which: str) -> RectBivariateSpline:
        """The interpolating bicubic spline of ``which`` ('cp', 'ct' or 'cq') over (TSR, pitch)."""
        return self._splines[which]

    def check(self, tsr: float, pitch: float) -> None:
        """Raise :class:`RotorTableError` unless (tsr, pitch [rad]) lies on the grid."""
        t0, t1, p0, p1 = self.tsr[0], self.tsr[-1], self.pitch[0], self.pitch[-1]
        if not (t0 <= tsr <= t1 and p0 <= pitch <= p1):
            raise RotorTableError(
                f"rotor table {self.name}: expected TSR in [{t0:g}, {t1:g}] and pitch in "
                f"[{math.degrees(p0):g}, {math.degrees(p1):g}] deg, found TSR {tsr:.4g} and "
                f"pitch {math.degrees(pitch):.4g} deg (no extrapolation)"
            )

    def value(self, which: str, tsr: float, pitch: float, dtsr: int = 0, dpitch: int = 0) -> float:
        """``which`` ('cp', 'ct', 'cq') or its partial derivative at (tsr, pitch [rad])."""
        self.check(tsr, pitch)
        return float(self._splines[which].ev(tsr, pitch, dx=dtsr, dy=dpitch))

    def coefficients(self, tsr: float, pitch: float) -> AeroCoefficients:
        """Cq, Ct and their derivatives wrt pitch [1/rad] and TSR at (tsr, pitch [rad])."""
        self.check(tsr, pitch)
        q, t = self._splines["cq"], self._splines["ct"]
        return AeroCoefficients(
            Cq=float(q.ev(tsr, pitch)),
            Ct=float(t.ev(tsr, pitch)),
            dCq_dtheta=float(q.ev(tsr, pitch, dy=1)),
            dCq_dlambda=float(q.ev(tsr, pitch, dx=1)),
            dCt_dtheta=float(t.ev(tsr, pitch, dy=1)),
            dCt_dlambda=float(t.ev(tsr, pitch, dx=1)),
        )

    def cp_max(self, pitch: float) -> tuple[float, float]:
        """(Cp_max, lambda_opt) along the grid's TSR range at ``pitch`` [rad] (fine search of
        the spline, 0.001 in TSR)."""
        self.check(self.tsr[0], pitch)
        lam = np.arange(self.tsr[0], self.tsr[-1] + 1e-12, 1e-3)
        cp = self._splines["cp"].ev(lam, np.full_like(lam, pitch))
        i = int(np.argmax(cp))
        return float(cp[i]), float(lam[i])


def read_table(path: str | Path, name: str | None = None) -> RotorTable:
    """Read a ROSCO ``Cp_Ct_Cq`` text file (pitch in degrees) into a :class:`RotorTable`."""
    p = Path(path)
    where = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise RotorTableError(f"rotor table {where!r}: cannot read: {exc}") from None
    except UnicodeDecodeError:
        raise RotorTableError(
            f"rotor table {where!r}: expected UTF-8 text in ROSCO's Cp_Ct_Cq format, found "
            "binary data"
        ) from None
    s = _sections(text, where)
    pitch_deg = _vector(s["pitch"], "pitch", where)
    tsr = _vector(s["tsr"], "TSR", where)
    shape = (len(tsr), len(pitch_deg))
    cp, ct, cq = (_matrix(s[k], k.capitalize(), shape, where) for k in ("cp", "ct", "cq"))
    return RotorTable(name or p.stem, np.radians(pitch_deg), tsr, cp, ct, cq)


@functools.lru_cache(maxsize=16)
def _cached(path: str, mtime_ns: int, name: str) -> RotorTable:
    return read_table(path, name)


def table_path(name_or_path: str | Path) -> Path:
    """The file of a preset name (:data:`PRESETS`) or the given path."""
    preset = PRESETS.get(str(name_or_path))
    return preset if preset is not None else Path(name_or_path)


def load_table(name_or_path: str | Path) -> RotorTable:
    """The rotor table of a preset ('thesis_6mw', 'nrel_5mw') or of a file path (cached per
    file and modification time)."""
    p = table_path(name_or_path)
    try:
        mtime = p.stat().st_mtime_ns
    except OSError:
        raise RotorTableError(
            f"rotor table {str(name_or_path)!r}: expected a preset ({', '.join(PRESETS)}) or "
            f"an existing file, found neither"
        ) from None
    name = str(name_or_path) if str(name_or_path) in PRESETS else p.stem
    return _cached(str(p.resolve()), mtime, name)
