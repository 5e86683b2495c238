"""``hawt analyze``: the closed-loop analysis of thesis chapter 4 (figures 4.3-4.5, 4.7-4.9).

The discrete closed loop of the project's own pieces (G0* and the Pade delay d0 discretized by
:func:`hawt_turbine.linear.build_pieces`, the PI of :mod:`hawt_controller.pi`) with gain sigma
on the controller output, state [x, x_delay, x_pi] (4.10)-(4.13) and (4.21)-(4.22); its A is
:func:`hawt_controller.closed_loop.closed_loop_matrix`. Outputs: the transfer functions from the
wind deviation dV_w to the rotor speed dOmega_r, to the faulty controlled input dtheta_p
(sigma times the controller output) and to the nodding acceleration xdd_nd; the closed-loop
poles; the range of sigma and of the actuator delay (second-order Pade model (3.6)) for which
every pole lies inside the unit circle.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize
from hawt_common.errors import HawtError

SIGMAS = (1.0, 2.0 / 3.0, 1.0 / 3.0)  # figures 4.3-4.5
DELAYS = (0.1, 0.2, 0.3, 0.4)  # [s] figures 4.7-4.9 (the thesis: 0.2, 0.3, 0.4)
OUTPUTS = ("dOmega_r", "dtheta_p", "xdd_nd")
SIGMA_SCAN_MAX = 50.0  # gains above are not searched for the upper stability bound
DELAY_SCAN = (0.01, 3.0)  # [s] searched for the delay margin


class AnalysisError(HawtError, ValueError):
    """The closed loop cannot be analysed for the given parameters."""


@dataclass(frozen=True)
class LoopParts:
    """The delay-free plant G0* (ZOH) and the PI of a scenario, built once."""

    plant_d: Any  # hawt_turbine.linear.StateSpace
    pi: Any  # hawt_controller.pi.PIMatrices
    Ts: float
    nominal_delay: float


def loop_parts(cfg: dict[str, Any]) -> LoopParts:
    """The pieces of the scenario's closed loop that do not depend on sigma or the delay."""
    from hawt_controller.pi import pi_matrices
    from hawt_turbine.linear import build_pieces
    from hawt_turbine.parameters import turbine_parameters

    Ts = cfg["sample_time"]
    delay = cfg["actuator"]["delay"]
    pieces = build_pieces(turbine_parameters(cfg), Ts, delay)
    pi = pi_matrices(cfg["controller"]["K_PD"], cfg["controller"]["tau_PD"], Ts)
    return LoopParts(pieces.plant_d, pi, Ts, delay)


def closed_loop(parts: LoopParts, sigma: float, delay: float) -> dict[str, np.ndarray]:
    """Discrete closed loop from dV_w to [dOmega_r, dtheta_p, xdd_nd]: A, B, C, D, dt.

    u_bar = -(C_pi x_pi + D_pi dOmega_r), theta_p = sigma u_bar, theta_d = C_d x_d + D_d theta_p.
    """
    from hawt_turbine.linear import delay_model, discretize

    if not (math.isfinite(delay) and delay > 0.0):
        raise AnalysisError(f"delay: expected a positive number of seconds, found {delay!r}")
    Ts = parts.Ts
    G, d, pi = parts.plant_d, discretize(delay_model(delay), Ts), parts.pi
    n = G.n
    C_om = G.C[0:1]
    # theta_p = K [x; x_d; x_pi] (D_om = 0, so u_bar has no feedthrough from the wind)
    K = sigma * np.hstack([-pi.D * C_om, np.zeros((1, 2)), [[-pi.C]]])
    E_d = np.hstack([np.zeros((2, n)), np.eye(2), np.zeros((2, 1))])  # picks x_d
    theta_d = d.C @ E_d + d.D * K  # theta_d from the state
    A = np.zeros((n + 3, n + 3))
    A[:n] = np.hstack([G.A, np.zeros((n, 3))]) + G.B[:, 1:2] @ theta_d
    A[n : n + 2] = d.A @ E_d + d.B @ K
    A[n + 2] = np.hstack([pi.B * C_om[0], np.zeros(2), [pi.A]])
    B = np.vstack([G.B[:, 0:1], np.zeros((3, 1))])
    C_x = np.hstack([G.C, np.zeros((3, 3))]) + G.D[:, 1:2] @ theta_d
    C = np.vstack([C_x[0:1], K, C_x[1:2]])
    D = np.array([[G.D[0, 0]], [0.0], [G.D[1, 0]]])
    return {"A": A, "B": B, "C": C, "D": D, "dt": np.array(Ts)}


def frequency_response(sys: dict[str, np.ndarray], w: np.ndarray) -> np.ndarray:
    """H(e^{j w dt}), shape (len(w), outputs)."""
    A, B, C, D, dt = sys["A"], sys["B"], sys["C"], sys["D"], float(sys["dt"])
    eye = np.eye(A.shape[0])
    return np.array(
        [(C @ np.linalg.solve(np.exp(1j * wi * dt) * eye - A, B) + D)[:, 0] for wi in w]
    )


def spectral_radius(parts: LoopParts, sigma: float, delay: float) -> float:
    """max |eigenvalue| of the closed-loop A."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop(parts, sigma, delay)["A"]))))


def _boundary(f: Any, a: float, b: float) -> float:
    """The root of f(x) = spectral radius - 1 between a stable and an unstable point."""
    return float(scipy.optimize.brentq(f, a, b, xtol=1e-12, rtol=1e-12))


def sigma_stable_range(parts: LoopParts, delay: float) -> list[float | None]:
    """[low, high] of the gains around sigma = 1 with a stable loop (None: beyond the scan).

    At sigma = 0 the PI integrator's pole is z = 1 exactly, so low is 0 when the loop is stable
    for every small positive gain."""

    def f(s: float) -> float:
        return spectral_radius(parts, s, delay) - 1.0

    if f(1.0) >= 0.0:
        raise AnalysisError("the nominal loop (sigma = 1) is not stable")
    grid = np.concatenate([np.linspace(1e-3, 1.0, 200), np.geomspace(1.0, SIGMA_SCAN_MAX, 400)])
    vals = np.array([f(s) for s in grid])
    i1 = int(np.searchsorted(grid, 1.0))
    lo_bad = np.flatnonzero(vals[:i1] >= 0.0)
    hi_bad = np.flatnonzero(vals[i1:] >= 0.0)
    low = 0.0 if len(lo_bad) == 0 else _boundary(f, grid[lo_bad[-1]], grid[lo_bad[-1] + 1])
    if len(hi_bad) == 0:
        return [low, None]
    j = i1 + int(hi_bad[0])
    return [low, _boundary(f, grid[j - 1], grid[j])]


def delay_margin(parts: LoopParts, sigma: float = 1.0) -> float | None:
    """The smallest Pade delay [s] above which the loop with gain sigma is unstable."""

    def f(T: float) -> float:
        return spectral_radius(parts, sigma, T) - 1.0

    grid = np.linspace(*DELAY_SCAN, 120)
    vals = np.array([f(T) for T in grid])
    bad = np.flatnonzero(vals >= 0.0)
    if len(bad) == 0:
        return None
    if bad[0] == 0:
        raise AnalysisError(f"the loop is unstable already at a delay of {grid[0]} s")
    return _boundary(f, grid[bad[0] - 1], grid[bad[0]])


def poles(parts: LoopParts, sigma: float, delay: float) -> list[dict[str, float]]:
    """Closed-loop poles z, their s = ln(z)/Ts, natural frequency [rad/s] and damping."""
    A = closed_loop(parts, sigma, delay)["A"]
    Ts = parts.Ts
    out = []
    for z in sorted(np.linalg.eigvals(A), key=lambda z: (abs(np.log(z)), z.imag)):
        s = np.log(z) / Ts
        wn = abs(s)
        out.append(
            {
                "z_re": float(z.real),
                "z_im": float(z.imag),
                "abs_z": float(abs(z)),
                "s_re": float(s.real),
                "s_im": float(s.imag),
                "natural_frequency": float(wn),
                "damping": float(-s.real / wn) if wn > 0 else 1.0,
            }
        )
    return out


def analyze(cfg: dict[str, Any], out: str | Path | None = None) -> dict[str, Any]:
    """Poles, stability ranges and (with ``out``) the Bode figures; JSON-able."""
    parts = loop_parts(cfg)
    nominal = parts.nominal_delay
    res: dict[str, Any] = {
        "nominal_delay_s": nominal,
        "sigma_stable_range": sigma_stable_range(parts, nominal),
        "delay_margin_s": delay_margin(parts, 1.0),
        "spectral_radius": {
            **{f"sigma={s:.4g}": spectral_radius(parts, s, nominal) for s in SIGMAS},
            **{f"delay={T:g}": spectral_radius(parts, 1.0, T) for T in DELAYS},
        },
        "poles_nominal": poles(parts, 1.0, nominal),
        "poles": {
            **{f"sigma={s:.4g}": poles(parts, s, nominal) for s in SIGMAS[1:]},
            **{f"delay={T:g}": poles(parts, 1.0, T) for T in DELAYS if T != nominal},
        },
    }
    if out is not None:
        from hawt_analysis.closed_loop_report import bode_figures

        res["figures"] = [str(p) for p in bode_figures(parts, Path(out))]
    return res


def cmd_analyze(args: argparse.Namespace) -> int:
    """``hawt analyze``: print the stability ranges and the poles (text or JSON)."""
    from hawt_bringup.cli import scenario_from_args

    res = analyze(scenario_from_args(args), args.out)  # AnalysisError: exit 2
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    lo, hi = res["sigma_stable_range"]
    dm = res["delay_margin_s"]
    high = f"> {SIGMA_SCAN_MAX:g}" if hi is None else f"{hi:.4g}"
    margin = f"> {DELAY_SCAN[1]:g}" if dm is None else f"{dm:.4f}"
    print(f"stable for sigma in ({lo:.4g}, {high})")
    print(f"delay margin (sigma = 1, Pade): {margin} s")
    for name, r in res["spectral_radius"].items():
        print(f"  {name:14s} spectral radius {r:.6f}")
    print("nominal closed-loop poles (natural frequency [rad/s], damping):")
    for p in res["poles_nominal"]:
        print(f"  {p['natural_frequency']:9.4f}  {p['damping']:+.4f}")
    for p in res.get("figures", []):
        print(f"figure: {p}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt analyze [--json] [--out DIR]``."""
    from hawt_bringup.cli import scenario_args

    p = sub.add_parser(
        "analyze",
        help="closed-loop Bode plots, poles and stability ranges of sigma and delay (chapter 4)",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--out", default=None, metavar="DIR", help="write figures 4.3-4.9 to DIR")
    scenario_args(p, seed=False)
    p.set_defaults(func=cmd_analyze)
