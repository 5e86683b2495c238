"""``hawt model``: the linear model G0 (continuous and discrete), its modes and signals."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

from hawt_bringup.cli import scenario_args, scenario_from_args

if TYPE_CHECKING:
    import numpy as np


def model_report(delay: float, cfg: dict[str, Any]) -> dict[str, Any]:
    """G0 (continuous and discrete) for pitch delay ``delay`` [s]: matrices, modes, signals."""
    from hawt_turbine.linear import build_pieces, modes, series_with_delay
    from hawt_turbine.parameters import turbine_parameters

    pieces = build_pieces(turbine_parameters(cfg), cfg["sample_time"], delay)
    cont = series_with_delay(pieces.plant_c, pieces.delay_c)
    disc = pieces.series_d

    def rows(M: np.ndarray) -> list[list[float]]:
        return [[float(v) for v in r] for r in M]

    ms = modes(cont.A)
    return {
        "A": rows(cont.A),
        "B": rows(cont.B),
        "C": rows(cont.C),
        "D": rows(cont.D),
        "Ad": rows(disc.A),
        "Bd": rows(disc.B),
        "Cd": rows(disc.C),
        "Dd": rows(disc.D),
        "eigenvalues": [[m.eigenvalue.real, m.eigenvalue.imag] for m in ms],
        "natural_frequencies": [m.natural_frequency for m in ms],
        "damping": [m.damping for m in ms],
        "inputs": list(cont.inputs),
        "outputs": list(cont.outputs),
        "states": list(cont.states),
        "Ts": cfg["sample_time"],
        "delay": delay,
        "state_scaling": [float(v) for v in pieces.plant_c.T.diagonal()] + [1.0, 1.0],
    }


def cmd_model(args: argparse.Namespace) -> int:
    """``hawt model``: print the linear model (or its JSON report)."""
    cfg = scenario_from_args(args)
    delay = args.delay if args.delay is not None else cfg["actuator"]["delay"]
    rep = model_report(delay, cfg)
    if args.json:
        print(json.dumps(rep, indent=1))
        return 0
    import numpy as np

    np.set_printoptions(precision=4, linewidth=160, suppress=False)
    print(f"Linear HAWT model G0 = G0* . d0 (delay {delay} s), states {rep['states']}")
    print(f"inputs {rep['inputs']}, outputs {rep['outputs']}, Ts = {rep['Ts']} s")
    for key in ("A", "B", "C", "D", "Ad", "Bd", "Cd", "Dd"):
        print(f"{key} =\n{np.array(rep[key])}")
    print("continuous modes:   eigenvalue            wn [rad/s]   f [Hz]    damping")
    for (re, im), wn, z in zip(rep["eigenvalues"], rep["natural_frequencies"], rep["damping"]):
        print(f"  {re:+11.5f} {im:+11.5f}j   {wn:10.4f}  {wn / 6.283185307:8.4f}  {z:+8.5f}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt model`` (no ``--seed``: the model has no noise)."""
    p = sub.add_parser("model", help="print the linear model (continuous and discrete)")
    scenario_args(p, seed=False)
    p.add_argument(
        "--delay",
        type=float,
        default=None,
        metavar="S",
        help="pitch actuator delay [s] (default: the scenario's actuator.delay)",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=cmd_model)
