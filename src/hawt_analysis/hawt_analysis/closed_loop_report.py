"""Bode figures of ``hawt analyze``: the thesis's figures 4.3-4.5 (sigma in {1, 2/3, 1/3}) and
4.7-4.9 (delays), transfer functions from the wind dV_w to dOmega_r, dtheta_p and xdd_nd."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hawt_analysis.closed_loop_analysis import (
    DELAYS,
    SIGMAS,
    LoopParts,
    closed_loop,
    frequency_response,
)
from hawt_analysis.figures import pyplot

TITLES = (
    ("dOmega_r", r"$\Delta V_w \to \Delta\Omega_r$", "[rad/s per m/s]"),
    ("dtheta_p", r"$\Delta V_w \to \Delta\theta_p$", "[rad per m/s]"),
    ("xdd_nd", r"$\Delta V_w \to \ddot x_{nd}$", "[m/s$^2$ per m/s]"),
)
FIGURE_NUMBERS = {"sigma": ("4.3", "4.4", "4.5"), "delay": ("4.7", "4.8", "4.9")}
STYLES = ("-", "--", ":", "-.")


def _bode(path: Path, w: np.ndarray, curves: list[tuple[str, np.ndarray]], title: str,
          unit: str) -> Path:  # fmt: skip
    plt = pyplot()
    fig, (am, ap) = plt.subplots(2, 1, figsize=(6.4, 4.8), sharex=True)
    for (name, h), ls in zip(curves, STYLES):
        am.loglog(w, np.abs(h), "k", ls=ls, lw=1.0, label=name)
        ap.semilogx(w, np.degrees(np.unwrap(np.angle(h))), "k", ls=ls, lw=1.0)
    am.set_ylabel(f"magnitude {unit}")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("frequency [rad/s]")
    am.set_title(title, fontsize=9)
    am.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def bode_figures(parts: LoopParts, out: Path) -> list[Path]:
    """Six PNGs ``out/fig4_3.png`` ... ``out/fig4_9.png`` (no 4.6: a block diagram)."""
    out.mkdir(parents=True, exist_ok=True)
    w = np.logspace(-2, np.log10(np.pi / parts.Ts), 400)
    nominal = parts.nominal_delay
    families = {
        "sigma": [(f"sigma = {s:.3g}", closed_loop(parts, s, nominal)) for s in SIGMAS],
        "delay": [(f"delay = {T:g} s", closed_loop(parts, 1.0, T)) for T in DELAYS],
    }
    paths = []
    for fam, systems in families.items():
        hs = [(name, frequency_response(sys, w)) for name, sys in systems]
        for j, ((_key, tf, unit), num) in enumerate(zip(TITLES, FIGURE_NUMBERS[fam])):
            p = out / f"fig{num.replace('.', '_')}.png"
            title = f"figure {num}: {tf}, " + ("pitch gain" if fam == "sigma" else "pitch delay")
            paths.append(_bode(p, w, [(n, h[:, j]) for n, h in hs], title, unit))
    return paths
