"""``hawt identify BAG``: closed-loop subspace identification, thesis section 5.3 (``clident.m``).

Direct identification from the recorded pitch command u (``control/pitch_command``) to the
measured rotor speed y (``measurements/rotor_speed``) with PO-MOESP
(:mod:`hawt_analysis.subspace`). The identified frequency response over 0.3-3 rad/s is compared
with the nominal plant G0 (pitch command -> rotor speed with the nominal delay and sigma = 1,
:func:`hawt_turbine.linear.build_pieces`) and with the negative inverse controller -1/C_d
(:mod:`hawt_controller.pi`). Without external excitation the loop's only deterministic
relation between u and y is the controller, u = -C_d y, so the method finds -1/C_d (5.17): the
``verdict`` of the default scenario is ``"inverse_controller"`` and sigma cannot be estimated
(``sigma_estimate`` null). Data with an exciting input find G0, and sigma is then the
least-squares gain of sigma G0 to the identified response.

With the controller's excitation r (``controller.excitation``, recorded on
``control/excitation``) the bag is identified with r as the external signal
(:mod:`hawt_analysis.identify_excited`): sigma by the indirect method (the closed loop
r -> rotor speed with plant sigma G0, sigma fitted), the verdict and distances from the joint
input-output frequency response Phi_yr / Phi_ur. ``method`` says which was used.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from hawt_common.errors import HawtError

from hawt_analysis.subspace import DiscreteModel, SubspaceError, po_moesp, segment_vaf

BAND = (0.3, 3.0)  # [rad/s] compared frequency band (the issue's)
N_FREQ = 60
DEFAULT_ORDER = 5  # the thesis's EIV-MOESP order (5.3)
VALIDATION_FRACTION = 1.0 / 3.0  # the last third of the data validates
MIN_SAMPLES = 600  # 60 s at Ts = 0.1 s: two validation segments


class IdentifyError(HawtError, ValueError):
    """A bag or its data cannot be identified (topics missing, too short, no excitation)."""


@dataclass(frozen=True)
class References:
    """The two candidate answers: nominal plant G0 and the negative inverse controller."""

    plant: DiscreteModel  # pitch command -> rotor speed, sigma = 1, nominal delay
    inverse_controller: DiscreteModel  # -1/C_d


def references(cfg: dict[str, Any]) -> References:
    """G0 (rotor-speed output, pitch input of the series model) and -1/C_d of the scenario."""
    from hawt_controller.pi import pi_matrices
    from hawt_turbine.linear import build_pieces
    from hawt_turbine.parameters import turbine_parameters

    Ts = cfg["sample_time"]
    g = build_pieces(turbine_parameters(cfg), Ts, cfg["actuator"]["delay"]).series_d
    plant = DiscreteModel(g.A, g.B[:, 1:2], g.C[0:1], float(g.D[0, 1]), Ts)
    c = pi_matrices(cfg["controller"]["K_PD"], cfg["controller"]["tau_PD"], Ts)
    # C_d = D + C B/(z - A); its inverse has A - B C/D, B/D, -C/D, 1/D; negated: C/D, -1/D.
    inv = DiscreteModel(
        np.array([[c.A - c.B * c.C / c.D]]),
        np.array([[c.B / c.D]]),
        np.array([[c.C / c.D]]),
        -1.0 / c.D,
        Ts,
    )
    return References(plant, inv)


def relative_distance(g_hat: np.ndarray, g_ref: np.ndarray) -> float:
    """||g_hat - g_ref||_2 / ||g_ref||_2 over the compared frequencies."""
    return float(np.linalg.norm(g_hat - g_ref) / np.linalg.norm(g_ref))


def longest_finite_run(u: np.ndarray, y: np.ndarray, r: np.ndarray | None = None) -> slice:
    """The longest stretch of consecutive samples where u and y (and r, if given) are finite."""
    ok = np.isfinite(u) & np.isfinite(y)
    if r is not None:
        ok &= np.isfinite(r)
    if not ok.any():
        return slice(0, 0)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    starts, ends = edges[::2], edges[1::2]
    i = int(np.argmax(ends - starts))
    return slice(int(starts[i]), int(ends[i]))


def identify_arrays(
    u: np.ndarray,
    y: np.ndarray,
    cfg: dict[str, Any],
    order: int = DEFAULT_ORDER,
    r: np.ndarray | None = None,
) -> dict[str, Any]:
    """Identify u -> y (absolute pitch [rad] and rotor speed [rad/s]) and compare; with the
    excitation ``r`` [rad] (not all zero) by :func:`identify_excited_arrays`.

    JSON-able except for the keys ``_w`` (the compared frequencies) and ``_models`` (the
    identified model and the :class:`References`), which :func:`identify_bag` drops.

    The model is identified on the first two thirds of the longest finite stretch (means
    removed) and validated on the last third (VAF over segments of
    :data:`hawt_analysis.subspace.SEGMENT` samples, each from its least-squares initial state).
    """
    u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
    if r is not None:
        r = np.asarray(r, dtype=float)
        if r.shape != u.shape:
            raise IdentifyError(f"excitation: expected {u.shape} samples, found {r.shape}")
        span = longest_finite_run(u, y, r)
        if len(r[span]) >= MIN_SAMPLES and np.ptp(r[span]) > 0.0:
            return identify_excited_arrays(u[span], y[span], r[span], cfg, order)
    span = longest_finite_run(u, y)
    return _identify_direct(u[span], y[span], cfg, order)


def _identify_direct(
    u: np.ndarray, y: np.ndarray, cfg: dict[str, Any], order: int
) -> dict[str, Any]:
    """Direct identification pitch command -> rotor speed on a finite stretch (see
    :func:`identify_arrays`), compared with the plant and the inverse controller."""
    if len(u) < MIN_SAMPLES:
        raise IdentifyError(
            f"expected at least {MIN_SAMPLES} consecutive finite samples of pitch command and"
            f" rotor speed, found {len(u)}"
        )
    n_val = int(len(u) * VALIDATION_FRACTION)
    n_id = len(u) - n_val
    u0, y0 = u - u[:n_id].mean(), y - y[:n_id].mean()
    try:
        res = po_moesp(u0[:n_id], y0[:n_id], order, cfg["sample_time"])
    except SubspaceError as exc:
        raise IdentifyError(str(exc)) from None
    m = res.model
    uv, yv = u0[n_id:], y0[n_id:]
    refs = references(cfg)
    w = np.logspace(np.log10(BAND[0]), np.log10(BAND[1]), N_FREQ)
    g_hat, g0 = m.frequency_response(w), refs.plant.frequency_response(w)
    d_plant = relative_distance(g_hat, g0)
    d_inv = relative_distance(g_hat, refs.inverse_controller.frequency_response(w))
    verdict = "plant" if d_plant < d_inv else "inverse_controller"
    sigma_fit = float(np.real(np.vdot(g0, g_hat)) / np.real(np.vdot(g0, g0)))
    return {
        "method": "PO-MOESP (Verhaegen 1994), direct identification pitch command -> rotor speed",
        "excitation": False,
        "distance_plant": d_plant,
        "distance_inverse_controller": d_inv,
        "verdict": verdict,
        "order": m.n,
        "order_requested": order,
        "vaf_validation": segment_vaf(m, uv - uv.mean(), yv - yv.mean()),
        "sigma_estimate": sigma_fit if verdict == "plant" else None,
        "sigma_fit": sigma_fit,
        "band_rad_s": list(BAND),
        "samples_identification": n_id,
        "samples_validation": n_val,
        "singular_values": [float(v) for v in res.singular_values[:10]],
        "model": {"A": m.A.tolist(), "B": m.B.tolist(), "C": m.C.tolist(), "D": m.D, "dt": m.dt},
        "_w": w,
        "_models": (m, refs),
    }


def identify_excited_arrays(
    u: np.ndarray, y: np.ndarray, r: np.ndarray, cfg: dict[str, Any], order: int = DEFAULT_ORDER
) -> dict[str, Any]:
    """Identify with the excitation r (finite, same length): sigma-hat on the first two thirds,
    validated on the last third (:mod:`hawt_analysis.identify_excited`). The identified model
    is sigma-hat G0, so ``order`` (requested) is that of G0 whatever was asked."""
    from hawt_controller.pi import pi_matrices

    from hawt_analysis import identify_excited as X

    n_val = int(len(u) * VALIDATION_FRACTION)
    n_id = len(u) - n_val
    refs = references(cfg)
    pi = pi_matrices(cfg["controller"]["K_PD"], cfg["controller"]["tau_PD"], cfg["sample_time"])
    try:
        sigma, _ = X.fit_sigma(r[:n_id], y[:n_id], refs.plant, pi)
    except ValueError as exc:
        raise IdentifyError(str(exc)) from None
    w_s, g_hat = X.joint_io_response(r[:n_id], u[:n_id], y[:n_id], cfg["sample_time"], BAND)
    g0 = refs.plant.frequency_response(w_s)
    d_plant = relative_distance(g_hat, g0)
    d_inv = relative_distance(g_hat, refs.inverse_controller.frequency_response(w_s))
    d_scaled = relative_distance(g_hat, sigma * g0)
    # the plant family sigma G0 (a gain fault scales G0) against -1/C_d
    verdict = "plant" if d_scaled < d_inv else "inverse_controller"
    m = X.scaled(refs.plant, sigma)
    w = np.logspace(np.log10(BAND[0]), np.log10(BAND[1]), N_FREQ)
    return {
        "method": "indirect closed-loop identification with the excitation r:"
        " sigma-hat of sigma G0 / (1 + sigma C G0) fitted r -> rotor speed (prediction error,"
        " AR-whitened);"
        " distances from the joint input-output response Phi_yr / Phi_ur",
        "excitation": True,
        "distance_plant": d_plant,
        "distance_inverse_controller": d_inv,
        "distance_plant_scaled": d_scaled,
        "verdict": verdict,
        "order": m.n,
        "order_requested": order,
        "vaf_validation": X.validation_vaf(r[n_id:], y[n_id:], refs.plant, pi, sigma),
        "sigma_estimate": sigma if verdict == "plant" else None,
        "sigma_fit": float(np.real(np.vdot(g0, g_hat)) / np.real(np.vdot(g0, g0))),
        "excitation_std_rad": float(np.std(r)),
        "band_rad_s": list(BAND),
        "band_pass_rad_s": list(X.BAND_PASS),
        "samples_identification": n_id,
        "samples_validation": n_val,
        "model": {
            "A": m.A.tolist(),
            "B": m.B.tolist(),
            "C": m.C.tolist(),
            "D": m.D,
            "dt": m.dt,
        },
        "_w": w,
        "_models": (m, refs),
    }


def read_bag(
    bag: str | Path, namespace: str | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(pitch command [rad], rotor speed [rad/s], excitation [rad] or None) of a bag, paired by
    header stamp; the excitation (``control/excitation``, optional) is NaN where missing."""
    from hawt_bag.cdr_batch import FieldReader, decode_column, joint_state_field

    from hawt_bag import BagError, BagReader
    from hawt_common import topics as T

    cols: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    wanted = {
        T.PITCH_COMMAND.name: (T.PITCH_JOINT, 0),
        T.ROTOR_SPEED.name: (T.ROTOR_JOINT, 1),
        T.EXCITATION.name: (T.PITCH_JOINT, 0),
    }
    try:
        with BagReader(bag) as r:
            names = {
                rel: [t for t in r.topics() if t.endswith("/" + rel) and _in_ns(t, rel, namespace)]
                for rel in wanted
            }
            for rel, found in names.items():
                if not found and rel != T.EXCITATION.name:
                    raise IdentifyError(f"{bag}: expected a topic '{rel}', found none")
            for rel, (joint, field) in wanted.items():
                if not names[rel]:
                    continue
                reader = FieldReader(check_suffix=True)
                datas = [d for _t, _m, _lt, d in r.messages(names[rel][:1])]
                st, val, k, exc = decode_column(
                    datas,
                    lambda b, j=joint, f=field, rd=reader: joint_state_field(b, j, f, rd),
                    reader,
                )
                if exc is not None:
                    raise IdentifyError(f"{bag}: {rel} message {k}: {exc}")
                cols[rel] = (st, val)
    except BagError as exc:
        raise IdentifyError(str(exc)) from None
    (su, u), (sy, y) = cols[T.PITCH_COMMAND.name], cols[T.ROTOR_SPEED.name]
    common, iu, iy = np.intersect1d(su, sy, assume_unique=False, return_indices=True)
    if len(common) == 0:
        raise IdentifyError(f"{bag}: no pitch command shares a stamp with a rotor speed")
    exc_col = cols.get(T.EXCITATION.name)
    if exc_col is None:
        return u[iu], y[iy], None
    se, e = exc_col
    r = np.full(len(common), np.nan)
    _, ic, ie = np.intersect1d(common, se, assume_unique=False, return_indices=True)
    r[ic] = e[ie]
    return u[iu], y[iy], r


def _in_ns(topic: str, rel: str, namespace: str | None) -> bool:
    return namespace is None or topic == f"{namespace.rstrip('/')}/{rel}"


def identify_bag(
    bag: str | Path,
    cfg: dict[str, Any],
    order: int = DEFAULT_ORDER,
    out: str | Path | None = None,
    namespace: str | None = None,
) -> dict[str, Any]:
    """:func:`identify_arrays` on a bag; figures in ``out`` if given. JSON-able result."""
    t0 = time.perf_counter()
    u, y, r = read_bag(bag, namespace)
    res = identify_arrays(u, y, cfg, order, r)
    res["samples_dropped"] = len(u) - res["samples_identification"] - res["samples_validation"]
    res["bag"] = str(bag)
    if out is not None:
        from hawt_analysis.identify_report import figures

        res["figures"] = [str(p) for p in figures(res, Path(out))]
    del res["_w"], res["_models"]
    res["wall_s"] = time.perf_counter() - t0
    return res


def cmd_identify(args: argparse.Namespace) -> int:
    """``hawt identify BAG``: print the comparison (text or JSON); an :class:`IdentifyError`
    is a user error (``hawt`` prints it in one line and exits 2)."""
    from hawt_bringup.cli import scenario_from_args

    if args.order < 1:
        raise IdentifyError(f"--order: expected a positive integer, found {args.order}")
    cfg = scenario_from_args(args)
    res = identify_bag(args.bag, cfg, args.order, args.out, args.namespace)
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    print(f"{res['method']}, order {res['order']} (requested {res['order_requested']})")
    print(f"  VAF on validation data {res['vaf_validation']:.2f} %")
    print(
        f"  relative distance over {BAND[0]}-{BAND[1]} rad/s: plant G0 {res['distance_plant']:.3f},"
        f" inverse controller -1/C {res['distance_inverse_controller']:.3f}"
    )
    if res["excitation"]:
        print(f"  relative distance to sigma-hat G0: {res['distance_plant_scaled']:.3f}")
    sig = res["sigma_estimate"]
    print(f"  verdict: {res['verdict']}; sigma estimate: {'-' if sig is None else f'{sig:.3f}'}")
    for p in res.get("figures", []):
        print(f"  figure: {p}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hawt identify BAG [--order N] [--json] [--out DIR]``."""
    from hawt_bringup.cli import scenario_args

    p = sub.add_parser(
        "identify",
        help="closed-loop subspace identification pitch -> rotor speed (thesis 5.3)",
    )
    p.add_argument("bag")
    p.add_argument("--order", type=int, default=DEFAULT_ORDER, metavar="N", help="model order")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--out", default=None, metavar="DIR", help="write the figures to DIR")
    p.add_argument("--namespace", default=None, help="turbine namespace (default: the first)")
    scenario_args(p, seed=False)
    p.set_defaults(func=cmd_identify)
