"""Figures of ``hawt identify``: impulse responses as in the thesis's figure 5.2 and a Bode
plot of the identified model beside G0 and -1/C_d."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hawt_analysis.figures import pyplot

N_IMPULSE = 60  # samples of the impulse responses (6 s at Ts = 0.1 s)


def figures(res: dict[str, Any], out: Path) -> list[Path]:
    """``out/identify_impulse.png`` (figure 5.2) and ``out/identify_bode.png``."""
    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    model, refs = res["_models"]
    k = np.arange(N_IMPULSE)
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    ax.plot(k, model.impulse(N_IMPULSE), "C0", lw=1.2, label=f"identified (order {model.n})")
    ax.plot(k, refs.inverse_controller.impulse(N_IMPULSE), "k--", lw=1.0, label="$-1/C_d$")
    ax.plot(k, refs.plant.impulse(N_IMPULSE), "C3:", lw=1.0, label="$G_0$ (plant)")
    ax.set_xlabel("sample k (Ts = 0.1 s)")
    ax.set_ylabel("impulse response [rad/s per rad]")
    ax.set_title(f"closed-loop identification (figure 5.2): verdict {res['verdict']}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    p1 = out / "identify_impulse.png"
    fig.savefig(p1, dpi=80)
    plt.close(fig)
    w = np.logspace(-2, np.log10(np.pi / model.dt), 300)
    fig, (am, ap) = plt.subplots(2, 1, figsize=(6.4, 4.8), sharex=True)
    for g, style, name in (
        (model, "C0", "identified"),
        (refs.inverse_controller, "k--", "$-1/C_d$"),
        (refs.plant, "C3:", "$G_0$"),
    ):
        h = g.frequency_response(w)
        am.loglog(w, np.abs(h), style, lw=1.0, label=name)
        ap.semilogx(w, np.degrees(np.unwrap(np.angle(h))), style, lw=1.0)
    for a in (am, ap):
        a.axvspan(*res["band_rad_s"], color="0.9", zorder=0)
    am.set_ylabel("|G| [rad/s per rad]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("frequency [rad/s] (grey: the compared band)")
    am.legend(fontsize=7)
    fig.tight_layout()
    p2 = out / "identify_bode.png"
    fig.savefig(p2, dpi=80)
    plt.close(fig)
    return [p1, p2]
