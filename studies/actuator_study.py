"""Why sigma-hat collapses on a physical pitch actuator, and what the exact delay fixes.

Part 1, the mechanism (a figure): the frequency response from the pitch command to the two
measured outputs through the thesis's Pade block (3.6), an exact 0.2 s delay and the hydraulic
2nd-order actuator behind it. Part 2, the consequence (a table): the KF's and the gain IMM's
sigma-hat before and after a 1 -> 0.6 gain fault and the first pitch ERROR, for each simulated
actuator (``actuator.model``) and each estimator model (``estimator_model.actuator``).

    python studies/actuator_study.py --seeds 3 --figure docs/figures/actuator_mechanism.png
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.run import make_estimator, run_estimator
from hawt_turbine.linear import StateSpace, build_pieces, delay_model, series_with_delay
from hawt_turbine.parameters import TurbineParameters

ACTUATORS = ("pade", "transport", "second_order")
MODELS = ("pade", "transport", "second_order")


def _second_order(wn: float = 11.11, zeta: float = 0.6) -> StateSpace:
    A = np.array([[0.0, 1.0], [-(wn**2), -2.0 * zeta * wn]])
    return StateSpace(
        A, np.array([[0.0], [wn**2]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)),
        ("a1", "a2"), ("u",), ("theta",),
    )  # fmt: skip


def responses(w: np.ndarray, delay: float = 0.2) -> dict[str, np.ndarray]:
    """G(jw) from the pitch command to [dOmega_r, xdd_nd], continuous, per actuator."""
    plant = build_pieces(TurbineParameters()).plant_c
    g = plant.frequency_response(w)[:, :2, 1]  # no actuator at all
    pade = series_with_delay(plant, delay_model(delay)).frequency_response(w)[:, :2, 1]
    lag = np.exp(-1j * w * delay)[:, None]
    so = _second_order().frequency_response(w)[:, 0, :]
    return {"Pade (3.6)": pade, "exact delay": g * lag, "2nd-order + delay": g * lag * so}


def figure(path: str) -> None:
    """Magnitude and phase of the responses (Bode plot) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = np.logspace(-2, np.log10(np.pi / 0.1), 400)
    fig, ax = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for name, g in responses(w).items():
        for j, out in enumerate(("rotor speed", "nodding acceleration")):
            ax[0, j].loglog(w / (2 * np.pi), np.abs(g[:, j]), label=name)
            ax[1, j].semilogx(w / (2 * np.pi), np.degrees(np.unwrap(np.angle(g[:, j]))))
            ax[0, j].set_title(f"pitch command -> {out}")
    for a in ax[1]:
        a.set_xlabel("frequency [Hz]")
    ax[0, 0].set_ylabel("magnitude")
    ax[1, 0].set_ylabel("phase [deg]")
    ax[0, 1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def sigma_row(actuator: str, model: str, seed: int) -> dict[str, object]:
    """sigma-hat before/after a 1 -> 0.6 fault at 150 s and the first ERROR, KF and gain IMM."""
    row: dict[str, object] = {"actuator": actuator, "model": model, "seed": seed}
    for fault in ("none", "abrupt"):
        cfg = load_scenario(None, [
            "duration=600", f"seed={seed}", f"faults.gain.kind={fault}", "faults.gain.value=0.6",
            f"actuator.model={actuator}", f"estimator_model.actuator={model}",
        ])  # fmt: skip
        run = simulate(cfg)
        for kind in ("kf", "imm_gain"):
            out = run_estimator(make_estimator(kind, cfg), run)
            t, s, err = out.time, out.column("pitch_gain"), out.level >= 2
            first = float(t[np.argmax(err)]) if err.any() else None
            if fault == "none":
                row[f"{kind}_sigma_free"] = float(np.mean(s[t > 60]))
                row[f"{kind}_false_error_at"] = first
            else:
                row[f"{kind}_sigma_faulty"] = float(np.mean(s[t > 200]))
                late = first is not None and first >= 150.0
                row[f"{kind}_detection_s"] = first - 150.0 if late else None
    return row


def main() -> None:
    """Print the table as JSON lines; write the figure."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--figure", default=None)
    args = ap.parse_args()
    if args.figure:
        figure(args.figure)
    for actuator in ACTUATORS:
        for model in MODELS:
            for seed in range(args.seeds):
                print(json.dumps(sigma_row(actuator, model, seed)), flush=True)


if __name__ == "__main__":
    main()
