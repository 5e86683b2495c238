"""Scenario files: one YAML source of truth for turbine, noise, wind, faults, pacing and tuning.

A scenario is validated against :data:`SCHEMA` before anything starts; a bad file is refused with
a :class:`ConfigError` naming the field, what was expected and what was found. Every field has a
default, so an empty file is the default scenario. ``--set key=value`` overrides use dotted paths
(``faults.gain.value=0.5``), parsed as YAML scalars.
"""

from __future__ import annotations

import copy
import datetime as _dt
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hawt_common.scenario_yaml import ConfigError, read_scenario_file, yaml_load
from hawt_common.turbine import NONNEGATIVE_FIELDS, POSITIVE_FIELDS, TurbineParameters

__all__ = ["ConfigError", "read_scenario_file"]  # (defined in hawt_common.scenario_yaml)

# Memory budget of one run: BYTES_PER_SAMPLE covers the simulator's signals, the wind series
# and the estimators' outputs (about 16 float64 arrays); duration / sample_time must fit.
MEMORY_BUDGET_BYTES = 4 << 30
BYTES_PER_SAMPLE = 128

# ROS 2 namespace rules (rcl): absolute, tokens of letters, digits and underscores that do not
# start with a digit, separated by single slashes, no trailing slash.
_NAMESPACE = re.compile(r"/(?:[A-Za-z_][A-Za-z0-9_]*(?:/[A-Za-z_][A-Za-z0-9_]*)*)?")


def valid_namespace(value: str) -> bool:
    """True if ``value`` is an absolute ROS 2 namespace (``/wt01``, ``/farm/wt_01``)."""
    return len(value) <= 200 and _NAMESPACE.fullmatch(value) is not None


@dataclass(frozen=True)
class Field:
    """One scalar field of the schema: type, default and an optional check with its description."""

    kind: type | tuple[type, ...]
    default: Any
    check: Callable[[Any], bool] | None = None
    expect: str = ""
    nullable: bool = False


def _num(
    default: float,
    check: Callable[[float], bool] | None = None,
    expect: str = "",
    nullable: bool = False,
) -> Field:
    return Field((int, float), default, check, expect, nullable)


def _pos(default: float) -> Field:
    return _num(default, lambda v: v > 0, "a positive number")


def _nonneg(default: float) -> Field:
    return _num(default, lambda v: v >= 0, "a number >= 0")


def _choice(default: str, options: tuple[str, ...]) -> Field:
    return Field(str, default, lambda v: v in options, f"one of {list(options)}")


def _unit(default: float) -> Field:
    return _num(default, lambda v: 0.0 < v < 1.0, "a number in (0, 1)")


def _turbine_field(name: str) -> Field:
    default = getattr(TurbineParameters(), name)
    if name in POSITIVE_FIELDS:
        return _pos(default)
    return _nonneg(default) if name in NONNEGATIVE_FIELDS else _num(default)


FAULT_KINDS = ("none", "abrupt", "incipient", "intermittent")

_FAULT = {
    "kind": _choice("none", FAULT_KINDS),
    "start": _nonneg(150.0),  # t_f [s]
    "value": _pos(1.0),  # faulty value: sigma [-] or delay [s]
    "ramp": _pos(60.0),  # incipient: drift duration T [s]
    "end": _nonneg(200.0),  # intermittent: end of the on window [s]
    "period": _num(
        None, lambda v: v > 0, "a positive number or null", nullable=True
    ),  # intermittent repeat
}

# the adaptive CUSUM's online fault-free model (hawt_fdi_common.adaptive_cusum), shared by the
# KF and both IMM banks: the threshold follows from mtbfa_hours and what it learns
ADAPTIVE = {
    "mtbfa_hours": _pos(1000.0),  # design mean time between false alarms [h]
    "memory": _num(1800.0, lambda v: v >= 60, "a memory >= 60 s"),  # forgetting horizon [s]
    "block": _pos(10.0),  # batch-means block [s]: longer than the statistic's correlation
    "prior_time": _pos(600.0),  # weight of the prior model, in s of data
    "prior_lrv": _pos(2.0),  # prior long-run variance, in units of the designed one
    "clip": _pos(4.0),  # bounded influence, in standard deviations
    "max_pending": _pos(120.0),  # longest excursion kept out of the model [s]
}

_KF = {
    "enabled": Field(bool, False),
    "config": _choice("wind_sigma", ("wind", "wind_sigma")),
    "measurements": _choice("mimo", ("siso", "mimo")),
    "Q_vw": _pos(0.08),
    "Psi": _pos(2.0e-4),
    "R_scale": _pos(1.0),  # R = R_scale * R_smn
    "P0_x": _nonneg(1.0e-6),
    "P0_vw": _nonneg(1.0),
    "P0_sigma": _nonneg(1.0e-2),
    # default: likelihood-ratio CUSUM on (sigma_hat, z), threshold from a target MTBFA
    # (detectors.py)
    "detector": _choice("adaptive", ("adaptive", "threshold", "derivative", "cusum", "cusum_z")),
    # design MTBFA 10^4 h: against 10^3 h it costs 0.1-0.3 s of delay and removes the gust and
    # doubled-noise false alarms (docs/evaluation/robustness.md, trade-off)
    "adaptive": dict(ADAPTIVE, mtbfa_hours=_pos(1.0e4)),
    "threshold_raise": _unit(0.8),
    "threshold_clear": _unit(0.9),
    "hold": _nonneg(0.5),
    "derivative_threshold": _num(-1.0, lambda v: v < 0, "a negative number [1/s]"),
    "cusum_shift": _pos(1.0 / 3.0),  # sigma shift to detect (1 -> 2/3)
    "cusum_mtbfa_hours": _pos(
        30.0
    ),  # target mean time between false alarms [h] (measured MTBFA is 15-40x larger)
    # fault-free calibration constants (calibration.py; 60 h at standard noise, Psi 2e-4, Q_vw 0.08)
    "cusum_beta": _pos(119.0),
    "cusum_z_var": _pos(0.236),
    "cusum_mean_vsg": _pos(2.0e-4),
    "cusum_warmup": _nonneg(30.0),  # s without evidence while the filter settles
    "cusum_h": _num(None, lambda v: v > 0, "a positive number or null (derived)", nullable=True),
    "cusum_z_shift": _pos(1.0),  # shift of the normalized sigma increment to detect
    "cusum_lrv": _pos(0.25),  # long-run variance of that increment (fault-free calibration)
    "derivative_hold": _nonneg(0.0),
}

_IMM = {
    "enabled": Field(bool, False),
    "values": Field(list, None, nullable=True),  # model set; null = default for the kind
    "pi11": _unit(0.999),
    "transition": Field(list, None, nullable=True),  # full N x N matrix, overrides pi11
    "Q_vw": _pos(0.1),
    "R_scale": _pos(1.0),
    "measurements": _choice("mimo", ("siso", "mimo")),
    "prob_floor": _num(1e-6, lambda v: 0 < v < 0.1, "a number in (0, 0.1)"),
    # |2 pi S| in the likelihood (table 7.1): the thesis's matrix 2-norm, or the determinant
    "likelihood": _choice("norm", ("norm", "determinant")),
    "threshold_raise": _unit(0.8),
    "threshold_clear": _unit(0.3),
    "hold": _nonneg(0.5),
    "clear_hold": _num(None, lambda v: v >= 0, "a number >= 0 or null (= hold)", nullable=True),
    "detector": _choice("adaptive", ("probability", "cusum", "adaptive")),  # hawt_fdi_imm.estimator
    # the mode likelihood ratios are far from i.i.d. and Siegmund's ARL is very conservative for
    # them: at a design MTBFA of 0.01 h no false alarm in 12.7 h over 5 envelope points, and the
    # delays of 1000 h fall 3-4x (docs/evaluation/robustness.md, trade-off): a knob chosen on the
    # envelope, not a rate
    "adaptive": dict(ADAPTIVE, mtbfa_hours=_pos(0.01)),
    "cusum_h": _pos(2.5),  # likelihood-ratio CUSUM threshold [nats]
    "cusum_warmup": _nonneg(30.0),  # s without evidence after the start (filter start-up)
}

# estimators.window: the Kalman filter over a moving window (section 6.3, hawt_fdi_kf.window);
# defaults: the first experiment of 6.3.2 (w = 25, q = 1e-3, Q_vw = 0.1, R = R_smn)
_WINDOW = {
    "enabled": Field(bool, False),
    # window [samples]; w = 1 diverges (sigma-hat fits each innovation, the prior feeds it back)
    "w": Field(int, 25, lambda v: 2 <= v <= 5000, "an integer window size in [2, 5000] samples"),
    "q": _pos(1.0e-3),  # Q = q * diag(Q_diag) on the plant states (6.42)
    "Q_diag": Field(
        list,
        [1.5e-3, 1.5e-3, 7.0e-5, 5.5e-4, 2.1e-3, 4.5e-7, 8.2e-7, 1.5e-7, 1.2e-7, 2.2e-8],
        lambda v: all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and 0 < x < math.inf for x in v
        ),
        "a list of positive numbers, one per plant state (6.42)",
    ),
    "Q_vw": _pos(0.1),  # wind random walk
    "R_scale": _pos(1.0),  # R = R_scale * R_smn (MIMO: rotor speed and nodding acceleration)
    "filter_gain": _unit(0.02),  # low-pass (6.43) of sigma-hat that the alarm watches
    "threshold_raise": _unit(0.8),  # alarm: filtered sigma-hat below this for hold s
    "threshold_clear": _unit(0.9),  # clear: above this for hold s
    "hold": _nonneg(0.5),
}

# controller.excitation (issue 11, beyond the thesis; hawt_controller.excitation): a seeded
# random binary signal of +-amplitude, each level held for min_hold (rounded up to whole
# samples), added to the PI output before the pitch limits; off by default. hawt identify uses
# it (published on control/excitation) for closed-loop identification of G0 and sigma.
_EXCITATION = {
    "kind": _choice("none", ("none", "prbs")),
    "amplitude": _num(
        0.0087, lambda v: 0 < v <= 0.1745, "an amplitude in (0, 0.1745] rad (10 deg)"
    ),  # [rad]
    "min_hold": _num(0.5, lambda v: 0 < v <= 600, "a hold time in (0, 600] s"),  # [s]
    "seed": Field(int, 0, lambda v: 0 <= v < 2**63, "an integer in [0, 2^63)"),
}

# estimators.sls: the nonlinear window problem solved by separable least squares (section 6.4,
# hawt_fdi_kf.sls); defaults: the experiment of 6.4.2 (w = 30, q = 1, Q_vw = 1.4, Q_c = 1e-3)
_SLS = {
    "enabled": Field(bool, False),
    "w": Field(int, 30, lambda v: 2 <= v <= 1000, "an integer window size in [2, 1000] samples"),
    "q": _pos(1.0),  # Q = q * diag(Q_diag) on the plant states (6.42)
    "Q_diag": _WINDOW["Q_diag"],  # the same (6.42)
    "Q_vw": _pos(1.4),  # wind random walk
    "Q_c": _pos(1.0e-3),  # controller state noise (6.47)
    "R_scale": _pos(1.0),  # R = R_scale * R_smn (MIMO)
    "sigma_min": _num(0.0),  # bounds of the search (6.56); the thesis's 0 < sigma < 1.2
    "sigma_max": _pos(1.2),
    "search_width": _pos(0.2),  # half-width of the bracket around the last sigma-hat
    "xatol": _pos(1.0e-4),  # tolerance on sigma-hat of minimize_scalar(method="bounded")
    # beyond the thesis: read the controller state from the command, -C_bar x_bar = u + D_bar e
    # (4.2), as a third measurement row of variance command_R [rad^2] ((6.51) leaves u out)
    "command_row": Field(bool, False),
    "command_R": _pos(1.0e-8),
    "filter_gain": _unit(0.02),  # low-pass (6.43) of sigma-hat that the alarm watches
    "threshold_raise": _unit(0.8),  # alarm: filtered sigma-hat below this for hold s
    "threshold_clear": _unit(0.9),  # clear: above this for hold s
    "hold": _nonneg(0.5),
}

# guard: input validation and estimator health, one guard shared by the KF and both IMMs
# (hawt_fdi_common.guard). The rotor-speed and pitch-command bounds are the controller's
# (controller.rotor_speed_min/max, controller.pitch_min/max): one range for both.
_GUARD = {
    "acc_max": _pos(5.0),  # |tower-top nodding acceleration| bound [m/s^2]
    "gate_probability": _num(1e-6, lambda v: 0 < v < 0.5, "a probability in (0, 0.5)"),
    # the gate follows the innovations' level: memory [s] of the running mean of nu' S^-1 nu
    # per row, which widens the gate when the innovations exceed the model's S (0: fixed gate)
    "gate_adapt_time": _nonneg(60.0),
    # a second gated sample within this many s lifts the gate (repeated exceedances taken as a
    # change, an abrupt fault, not outliers) until none for reconverge_time s. 0 (default): never
    # lift; with 1 s, a 2-s burst of plausible wrong rotor speeds raised a false pitch_gain ERROR
    # (README "Health")
    "gate_lift_window": _nonneg(0.0),
    # stamps ahead: 5 min, so that a cut network link leaves a gap (input_gap), not the end
    "future_samples": Field(int, 3000, lambda v: v >= 1, "an integer >= 1"),
    # a bad first stamp: re-synchronise on this many consistent ones (0: never)
    "resync_samples": Field(int, 20, lambda v: v == 0 or v >= 2, "0 or an integer >= 2"),
    "error_after": _nonneg(2.0),  # s of rejection / re-convergence before WARN -> ERROR
    "max_gated": Field(int, 20, lambda v: v >= 1, "an integer >= 1"),  # gated run = divergence
    "reconverge_time": _nonneg(5.0),  # s shown as estimator_reset after a re-initialisation
    # detector warm-up after a re-initialisation [s]: no evidence while the filter re-converges
    # (2 s gave false pitch_gain alarms 3 s after a 25 s gap, KF and gain IMM: README "Health")
    "reset_warmup": _nonneg(5.0),
    # a stamp gap (samples lost, e.g. a cut network link) longer than this [s] is an input_gap WARN
    "gap_warn": _nonneg(0.5),
    "gap_reset": _nonneg(5.0),  # ... and a gap longer than this [s] re-initialises the filter
    "wind_speed_min": _num(0.0),  # wind-estimate bounds [m/s]; outside = divergence
    "wind_speed_max": _pos(50.0),
    "gain_min": _num(-1.0),  # KF pitch-gain estimate bounds [-]
    "gain_max": _pos(3.0),
    "wind_std_max": _pos(10.0),  # KF wind-estimate standard deviation bound [m/s]
}


# -- farm and clock (hawt launch --turbines N, hawt_bringup.farm; README "Farm") ----------------
# farm: N turbines in namespaces /wt01 ... /wtNN on one domain and one clock; per-turbine seeds
# (null: seed + i) and per-turbine --set overrides ({wt02: ["faults.gain.kind=none"]}).
# clock.start: the simulation time of sample 0: 0 (1970, the default), "now" (resolved once by
# the launcher, whole seconds) or an ISO 8601 date ("2026-01-01T00:00:00Z"; no zone: UTC).
FARM_LAYOUTS = ("per_node", "shared_fdi", "shared")
_FARM = {
    "turbines": Field(int, 1, lambda v: 1 <= v <= 999, "an integer in [1, 999]"),
    "seeds": Field(list, None, nullable=True),
    "overrides": Field(dict, None, nullable=True),
    "bag_per_turbine": Field(bool, False),  # one bag per turbine instead of one for the farm
    # processes: per_node (each node of each turbine its own), shared_fdi (one process per
    # estimator serving every turbine), shared (one process per node kind: plants, controllers,
    # injectors and each estimator, each serving every turbine)
    "layout": _choice("per_node", FARM_LAYOUTS),
    # wall time [s] a node waits for discovery before it checks that no other node publishes
    # on its topics (a duplicate namespace, or a second graph on the domain): then it refuses
    "discovery_wait": _num(1.0, lambda v: 0 <= v <= 60, "a wait in [0, 60] s"),
}
# fields one clock and one launcher impose on every turbine of a farm (overrides may not change)
FARM_SHARED = ("duration", "sample_time", "pacing", "pitch_timeout", "clock", "ros", "supervision")


def _clock_start_ok(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return value == 0
    return isinstance(value, (str, _dt.date)) and _clock_start_ns(value, now_ok=True) is not None


def _clock_start_ns(value: Any, now_ok: bool = False) -> int | None:
    """Nanoseconds since 1970 of a ``clock.start`` value (None: not a date)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return 0 if value == 0 else None
    if value == "now":
        return now_start_ns() if now_ok else None
    if isinstance(value, str):
        try:
            value = _dt.datetime.fromisoformat(value.replace("Z", "+00:00"))
        except ValueError:
            return None
    if isinstance(value, _dt.date) and not isinstance(value, _dt.datetime):
        value = _dt.datetime(value.year, value.month, value.day)
    if not isinstance(value, _dt.datetime):
        return None
    if value.tzinfo is None:
        value = value.replace(tzinfo=_dt.UTC)
    delta = value - _dt.datetime(1970, 1, 1, tzinfo=_dt.UTC)
    ns = (delta.days * 86400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000
    return ns if 0 <= ns < 2**62 else None


def now_start_ns() -> int:
    """The current time in whole seconds [ns since 1970] (``clock.start: now``)."""
    import time

    return int(time.time()) * 1_000_000_000


def clock_start_ns(cfg: dict[str, Any]) -> int:
    """The simulation time of sample 0 [ns since 1970]; ``now`` should be resolved first
    (:func:`resolve_clock_start`), else it is the current time of each caller."""
    ns = _clock_start_ns(cfg["clock"]["start"], now_ok=True)
    return 0 if ns is None else ns


def resolve_clock_start(cfg: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``cfg`` whose ``clock.start`` is a date (``now`` resolved), so that every node
    of a launch gets the same start."""
    out = copy.deepcopy(cfg)
    if out["clock"]["start"] == "now":
        t = _dt.datetime.fromtimestamp(now_start_ns() // 1_000_000_000, _dt.UTC)
        out["clock"]["start"] = t.strftime("%Y-%m-%dT%H:%M:%SZ")
    return out


def _clock_start_text(value: Any) -> Any:
    """A date of ``clock.start`` as ISO text (so the scenario stays plain YAML/JSON data)."""
    if isinstance(value, _dt.date) and not isinstance(value, _dt.datetime):
        return value.isoformat()
    if isinstance(value, _dt.datetime):
        if value.tzinfo is None:
            value = value.replace(tzinfo=_dt.UTC)
        return value.isoformat().replace("+00:00", "Z")
    return value


def farm_namespaces(cfg: dict[str, Any]) -> list[str]:
    """The namespaces of a farm's turbines: /wt01 ... /wtNN (one turbine: the scenario's)."""
    n = cfg["farm"]["turbines"]
    if n == 1:
        return [cfg["namespace"]]
    width = max(2, len(str(n)))
    return [f"/wt{i:0{width}d}" for i in range(1, n + 1)]


def _farm_checks(cfg: dict[str, Any]) -> None:
    farm = cfg["farm"]
    n = farm["turbines"]
    seeds = farm["seeds"]
    if seeds is not None and (
        len(seeds) != n
        or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63 for s in seeds)
    ):
        raise ConfigError(
            f"farm.seeds: expected null or a list of {n} integers in [0, 2^63) (one per "
            f"turbine), found {seeds!r}"
        )
    names = [ns.strip("/") for ns in farm_namespaces(cfg)]
    for key, sets in (farm["overrides"] or {}).items():
        if key not in names:
            raise ConfigError(
                f"farm.overrides.{key}: unknown turbine; expected one of {names[:3]}"
                f"{' ... ' + names[-1] if n > 3 else ''}"
            )
        if not isinstance(sets, list) or not all(isinstance(s, str) and "=" in s for s in sets):
            raise ConfigError(
                f"farm.overrides.{key}: expected a list of 'key=value' strings, found {sets!r}"
            )
        for text in sets:
            if text.split("=", 1)[0].strip().split(".")[0] in (*FARM_SHARED, "farm", "namespace"):
                raise ConfigError(
                    f"farm.overrides.{key}: {text!r} changes a field the farm shares "
                    f"(one of {[*FARM_SHARED, 'farm', 'namespace']})"
                )
    if n > 1:
        turbine_scenarios(cfg)  # each turbine's scenario is valid


def turbine_scenarios(cfg: dict[str, Any]) -> list[dict[str, Any]]:
    """The validated scenario of each turbine of the farm ``cfg``: its namespace, its seed
    (``farm.seeds[i]``, else seed + i) and its ``farm.overrides``; ConfigError naming it."""
    farm = cfg["farm"]
    out = []
    for i, ns in enumerate(farm_namespaces(cfg)):
        data = copy.deepcopy(cfg)
        data["farm"] = dict(farm, turbines=1, seeds=None, overrides=None)
        data["namespace"] = ns
        data["seed"] = farm["seeds"][i] if farm["seeds"] is not None else cfg["seed"] + i
        sets = (farm["overrides"] or {}).get(ns.strip("/"), [])
        try:
            out.append(validate(apply_overrides(data, sets)))
        except ConfigError as exc:
            raise ConfigError(f"farm.overrides.{ns.strip('/')}: {exc}") from None
    return out


_SCADA_POLICIES = ("Basic256Sha256_Sign", "Basic256Sha256_SignAndEncrypt", "none")
_SCADA = {
    "enabled": Field(bool, False),  # hawt launch --scada: start the bridge with the graph
    # loopback unless configured otherwise
    "endpoint": Field(
        str, "opc.tcp://127.0.0.1:4840/hawt", lambda v: v.startswith("opc.tcp://"), "opc.tcp://..."
    ),
    "allow_anonymous": Field(bool, False),
    "users": Field(str, None, nullable=True),  # YAML users file (name, salted hash, role)
    "security": Field(
        list,
        ["Basic256Sha256_Sign", "Basic256Sha256_SignAndEncrypt"],
        lambda v: bool(v) and all(p in _SCADA_POLICIES for p in v),
        f"a non-empty list of {list(_SCADA_POLICIES)}",
    ),
    "certificate_dir": Field(str, "~/.local/share/hawt/scada/pki"),
    # directory of trusted client certificates: only those may open a secured session (null: any)
    "trusted_certificates": Field(str, None, nullable=True),
    # the operators' acknowledgements, kept across bridge restarts (null: not kept)
    "state_file": Field(str, "~/.local/share/hawt/scada/acknowledged.json", nullable=True),
    # ISA-18.2 chattering: more than max_changes level changes within window s (plant time) make
    # one standing alarm until the level has been steady for window s
    "chatter_max_changes": Field(int, 5, lambda v: 1 <= v <= 1000, "an integer in [1, 1000]"),
    "chatter_window": _num(60.0, lambda v: 0 < v <= 3600, "a duration in (0, 3600] s"),
    "discovery_period": _num(1.0, lambda v: 0 < v <= 60, "a period in (0, 60] s"),
}


def _guard_checks(g: dict[str, Any]) -> None:
    for lo, hi in (("wind_speed_min", "wind_speed_max"), ("gain_min", "gain_max")):
        if not g[lo] < g[hi]:
            raise ConfigError(f"guard.{lo}: expected below {hi} ({g[hi]!r}), found {g[lo]!r}")


# -- wind and plant envelope (hawt_plant_sim.wind, .gusts, .plant_error; README "Wind, noise and
# plant envelope"). Ranges are the envelope the simulator is meant for; a value outside is refused.
def _within(lo: float, hi: float, what: str, default: float) -> Field:
    return _num(default, lambda v: lo <= v <= hi, f"{what} in [{lo:g}, {hi:g}]")


EVENT_KINDS = ("eog", "step", "ramp")
EVENT_FIELDS = ("kind", "start", "amplitude", "duration")

_WIND = {
    "source": _choice("synthetic", ("synthetic", "csv")),
    "csv": Field(str, None, nullable=True),
    # largest time step between consecutive CSV rows [s]; a larger one is a gap and is refused
    "csv_max_gap": _num(1.0, lambda v: 0.0 < v <= 3600.0, "a time step in (0, 3600] s"),
    "mean": _num(14.53, lambda v: 0.0 < v <= 100.0, "a mean wind speed in (0, 100] m/s"),
    "spectrum": _choice("kaimal", ("kaimal", "von_karman")),
    "turbulence_intensity": _within(0.0, 0.5, "a turbulence intensity", 0.1),
    "length_scale": _num(340.2, lambda v: 0 < v <= 5000, "a length in (0, 5000] m"),  # Kaimal L_k
    # von Karman integral length [m]; null: 3.5 / 8.1 * length_scale (IEC 61400-1 ed. 2, B)
    "von_karman_length_scale": _num(
        None, lambda v: 0 < v <= 5000, "a length in (0, 5000] m or null", nullable=True
    ),
    "rotor_averaging": _within(0.0, 2.0, "a rotor-averaging strength", 1.0),
    "p3_fraction": _within(0.0, 0.5, "a variance share", 0.02),  # turbulence variance to 3p
    "p6_fraction": _within(0.0, 0.5, "a variance share", 0.005),  # and to 6p
    "peak_width": _num(0.02, lambda v: 0 < v <= 0.5, "a relative width in (0, 0.5]"),
    # deterministic events on top of the turbulence (hawt_plant_sim.gusts):
    # [{kind: eog|step|ramp, start: s, amplitude: m/s or null, duration: s or null}]
    "events": Field(list, [], expect="a list of events {kind, start, amplitude, duration}"),
    # an IEC extreme operating gust every eog_period s, the first at eog_period s (null: none);
    # only gusts that end inside the run (so one variant fits campaign runs of any duration)
    "eog_period": _num(
        None, lambda v: v >= 10.5, "a period >= 10.5 s (one IEC gust) or null", nullable=True
    ),
    # IEC 61400-1 ed. 3 turbine class of the EOG magnitude: V_ref [m/s], I_ref [-]
    "eog_V_ref": _within(10.0, 100.0, "a reference wind speed [m/s]", 50.0),  # class I
    "eog_I_ref": _within(0.0, 0.5, "a reference turbulence intensity", 0.14),  # category B
}

_PLANT_ERROR = {
    name: _within(-0.5, 0.5, "a relative error", 0.0)
    for name in ("dCq_dtheta", "c_t", "J_r", "c_d")
}


def _event_checks(w: dict[str, Any], duration: float) -> None:
    """Each wind event: known kind and fields, start inside the run, amplitude and duration."""
    events = []
    for i, ev in enumerate(w["events"]):
        where = f"wind.events[{i}]"
        if not isinstance(ev, dict):
            raise ConfigError(f"{where}: expected a mapping {{kind, start, ...}}, found {ev!r}")
        unknown = sorted(str(k) for k in ev if k not in EVENT_FIELDS)
        if unknown:
            raise ConfigError(
                f"{where}.{unknown[0]}: unknown field; expected one of {list(EVENT_FIELDS)}"
            )
        e = {k: ev.get(k) for k in EVENT_FIELDS}
        if e["kind"] not in EVENT_KINDS:
            raise ConfigError(
                f"{where}.kind: expected one of {list(EVENT_KINDS)}, found {e['kind']!r}"
            )
        for k in ("start", "amplitude", "duration"):
            v = e[k]
            if v is not None and (
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
            ):
                raise ConfigError(f"{where}.{k}: expected a finite number or null, found {v!r}")
            e[k] = None if v is None else float(v)
        if e["start"] is None or not 0.0 <= e["start"] < duration:
            raise ConfigError(
                f"{where}.start: expected a time in [0, {duration:g}) s (inside "
                f"the run), found {e['start']!r}"
            )
        if e["kind"] == "step" and e["duration"] not in (None, 0.0):
            raise ConfigError(
                f"{where}.duration: expected null for a step, found {e['duration']!r}"
            )
        if e["kind"] == "ramp" and (e["duration"] is None or e["duration"] <= 0):
            raise ConfigError(
                f"{where}.duration: expected a positive ramp time [s], found {e['duration']!r}"
            )
        if e["kind"] == "eog" and e["duration"] is not None and e["duration"] <= 0:
            raise ConfigError(
                f"{where}.duration: expected a positive gust period [s] or null "
                f"(IEC: 10.5 s), found {e['duration']!r}"
            )
        span = e["duration"] or (10.5 if e["kind"] == "eog" else 0.0)  # IEC EOG: T = 10.5 s
        end = e["start"] + span
        if end > duration:
            raise ConfigError(
                f"{where}.duration: expected the event to end inside the run "
                f"({duration:g} s), found it ending at {end:g} s"
            )
        if e["kind"] == "eog":
            if e["amplitude"] is not None and not 0.0 < e["amplitude"] <= 30.0:
                raise ConfigError(
                    f"{where}.amplitude: expected a gust magnitude V_gust in "
                    f"(0, 30] m/s or null (IEC), found {e['amplitude']!r}"
                )
        elif e["amplitude"] is None:
            raise ConfigError(
                f"{where}.amplitude: expected a wind change [m/s] for a {e['kind']}, found null"
            )
        events.append(e)
    drop = sum(e["amplitude"] for e in events if e["kind"] != "eog" and e["amplitude"] < 0)
    if w["mean"] + drop <= 0.0:
        raise ConfigError(
            f"wind.events: expected the mean wind ({w['mean']:g} m/s) plus the "
            f"steps and ramps to stay positive, found {w['mean'] + drop:g} m/s"
        )
    w["events"] = events


def _wind_envelope_checks(cfg: dict[str, Any]) -> None:
    """3p/6p shares and wind events of the wind and plant envelope."""
    w = cfg["wind"]
    if w["p3_fraction"] + w["p6_fraction"] > 0.5:
        raise ConfigError(
            f"wind.p6_fraction: expected p3_fraction + p6_fraction <= 0.5, found "
            f"{w['p3_fraction']!r} + {w['p6_fraction']!r}"
        )
    _event_checks(w, cfg["duration"])


SCHEMA: dict[str, Any] = {
    "name": Field(str, "default"),
    "duration": _pos(300.0),
    "sample_time": _pos(0.1),
    "seed": Field(int, 1, lambda v: 0 <= v < 2**63, "an integer in [0, 2^63)"),
    "namespace": Field(
        str,
        "/wt01",
        valid_namespace,
        "an absolute ROS 2 namespace like /wt01 (letters, digits, '_'; no leading digit)",
    ),
    "pacing": _choice("fast", ("fast", "realtime")),
    "pitch_timeout": _pos(2.0),  # bounded wait for the applied pitch [s wall]
    "turbine": {f: _turbine_field(f) for f in TurbineParameters.__dataclass_fields__},
    "controller": {
        "K_PD": _num(-4.02508e-2),  # PI gain (3.18) [rad/(rad/s)/s], ECN design
        "tau_PD": _pos(14.254),  # PI zero (3.18) [s]
        # Pitch limits (hawt_controller.pi) on the command. The thesis gives none; 90 deg
        # (feather) and the rate limit are assumptions after the NREL 5-MW reference (Jonkman et
        # al. 2009, NREL/TP-500-38060: 0 to 90 deg, 8 deg/s), widened so that they stay inactive
        # in every thesis experiment: the noise-driven command rate of the linear loop reaches
        # 15.2 deg/s in 12.5 h (20 deg/s: emergency-feathering rates of large pitch systems), and
        # a gain fault sigma scales the applied deviation, so the command goes to
        # -15.4 deg for sigma 1/3 while the applied pitch stays >= -0.1 deg. A fine pitch of
        # -2 deg would clip sigma 1/2 and 1/3 runs, and the open-loop unstable plant then runs
        # away: the lower limit is -25 deg (a command limit, not the blade's fine pitch).
        "pitch_min": _num(math.radians(-25.0)),  # [rad]
        "pitch_max": _num(math.pi / 2),  # feather [rad]
        "pitch_rate_max": _pos(math.radians(20.0)),  # [rad/s]
        "antiwindup_time": _pos(1.0),  # back-calculation tracking time T_t [s], >= sample_time
        # measured rotor speeds outside this range hold the last command [rad/s]
        "rotor_speed_min": _num(0.0),
        "rotor_speed_max": _num(2.5),  # 2.15 x rated: beyond any overspeed trip
        # the closed loop (nominal and configured faults) must be stable (hawt_controller
        # .stability, checked in preflight) unless the instability is intended
        "allow_unstable": Field(bool, False),
        "excitation": _EXCITATION,
    },
    "actuator": {"delay": _num(0.2, lambda v: 0.0 < v <= 2.0, "a delay in (0, 2] s")},
    "noise": {
        "enabled": Field(bool, True),
        "std_rotor_speed": _nonneg(0.006),  # [rad/s], section 3.6.3
        "std_acceleration": _nonneg(0.011),  # [m/s^2]
        # plant only: the simulated sensors' noise std is scale * std_*; the estimators' R
        # (R_smn, 6.12) keeps the nominal std_* (hawt_plant_sim.plant)
        "scale": _num(1.0, lambda v: 0.0 <= v <= 10.0, "a factor in [0, 10]"),
    },
    "wind": _WIND,
    # plant only: relative errors of the simulator's turbine parameters (hawt_plant_sim
    # .plant_error); the estimators keep the nominal turbine
    "plant_error": _PLANT_ERROR,
    "faults": {
        "gain": dict(_FAULT, value=_pos(2.0 / 3.0), kind=_choice("abrupt", FAULT_KINDS)),
        "delay": dict(_FAULT, value=_pos(0.4)),
    },
    "estimators": {
        "kf": _KF,
        # both banks default to the adaptive likelihood-ratio CUSUM (docs/evaluation/robustness.md);
        # "cusum" (fixed h) and "probability" stay selectable
        "imm_gain": _IMM,
        # Q_vw 0.1 instead of the thesis's 0.5: measured delays 22-36 s with 0.5, ~10 s with 0.1
        "imm_delay": dict(
            _IMM,
            pi11=_unit(0.9995),
            Q_vw=_pos(0.1),
            threshold_raise=_unit(0.9),
            threshold_clear=_unit(0.5),
            hold=_nonneg(1.0),
        ),
        "window": _WINDOW,
        "sls": _SLS,
    },
    # -- supervision and discovery (hawt_bringup.supervisor, hawt launch; README "Discovery and
    # security"): restart policy of the controller, injector, estimators and recorder (the
    # plant, the clock master, is never restarted: its loss ends the run with a closed bag)
    "supervision": {
        "restart": _choice("on-failure", ("on-failure", "no")),
        "max_restarts": Field(int, 5, lambda v: 0 <= v <= 1000, "an integer in [0, 1000]"),
        "backoff": _num(0.25, lambda v: 0 < v <= 60, "a delay in (0, 60] s"),  # doubled per restart
        "backoff_max": _num(8.0, lambda v: 0 < v <= 600, "a delay in (0, 600] s"),
        "stop_timeout": _num(15.0, lambda v: 0 < v <= 600, "a timeout in (0, 600] s"),
    },
    "ros": {
        # ROS_DOMAIN_ID of the nodes (null: the environment's, else 0); hawt launch --domain N
        "domain_id": Field(
            int, None, lambda v: 0 <= v <= 232, "an integer in [0, 232] or null", nullable=True
        ),
        # ROS_AUTOMATIC_DISCOVERY_RANGE unless set in the environment
        "discovery_range": _choice("localhost", ("localhost", "subnet", "off", "system_default")),
    },
    "guard": _GUARD,
    "farm": _FARM,
    "clock": {
        "start": Field(
            (int, str, _dt.date),
            0,
            _clock_start_ok,
            "0, 'now' or an ISO 8601 date like '2026-01-01T00:00:00Z'",
        ),
    },
    # -- the OPC UA SCADA bridge (hawt_scada, hawt scada / hawt launch --scada; README "SCADA")
    "scada": _SCADA,
}


def defaults(schema: dict[str, Any] = SCHEMA) -> dict[str, Any]:
    """The scenario (or the sub-schema ``schema``) with every field at its default."""
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        out[key] = defaults(spec) if isinstance(spec, dict) else copy.deepcopy(spec.default)
    return out


def _describe(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"


def _validate(data: Any, schema: dict[str, Any], path: str) -> dict[str, Any]:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'scenario'}: expected a mapping, found {_describe(data)}")
    unknown = sorted((str(k) for k in data if k not in schema), key=str)
    if unknown:
        where = f"{path}.{unknown[0]}" if path else unknown[0]
        raise ConfigError(f"{where}: unknown field; expected one of {sorted(schema)}")
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        where = f"{path}.{key}" if path else key
        if isinstance(spec, dict):
            out[key] = _validate(data.get(key), spec, where)
            continue
        value = data.get(key, copy.deepcopy(spec.default))
        if value is None:
            if spec.nullable or spec.default is None:
                out[key] = None
                continue
            raise ConfigError(f"{where}: expected {spec.expect or spec.kind}, found null")
        kinds = spec.kind if isinstance(spec.kind, tuple) else (spec.kind,)
        if isinstance(value, bool) and bool not in kinds:
            raise ConfigError(
                f"{where}: expected {spec.expect or 'a number'}, found {_describe(value)}"
            )
        if not isinstance(value, kinds):
            names = "/".join(k.__name__ for k in kinds)
            raise ConfigError(f"{where}: expected {spec.expect or names}, found {_describe(value)}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, found {value!r}")
        if int in kinds and float in kinds:
            try:
                value = float(value)
            except OverflowError:
                raise ConfigError(f"{where}: expected a finite number, found {value!r}") from None
        if spec.check is not None and not spec.check(value):
            raise ConfigError(f"{where}: expected {spec.expect}, found {_describe(value)}")
        out[key] = value
    return out


def _size_checks(cfg: dict[str, Any]) -> None:
    """Whole nanoseconds per sample, at least one sample, and the run within the memory budget."""
    Ts, dur = cfg["sample_time"], cfg["duration"]
    if not 1e-6 <= Ts <= 3600.0 or abs(round(Ts * 1e9) - Ts * 1e9) > 1e-3:
        raise ConfigError(
            f"sample_time: expected a whole number of nanoseconds in [1 us, 3600 s], found {Ts!r}"
        )
    if dur < Ts:
        raise ConfigError(f"duration: expected at least one sample_time ({Ts} s), found {dur!r}")
    samples = dur / Ts
    if samples * BYTES_PER_SAMPLE > MEMORY_BUDGET_BYTES:
        limit = MEMORY_BUDGET_BYTES // BYTES_PER_SAMPLE
        raise ConfigError(
            f"duration: expected duration / sample_time <= {limit} samples (memory budget "
            f"{MEMORY_BUDGET_BYTES / 2**30:g} GiB at {BYTES_PER_SAMPLE} B per sample, i.e. "
            f"<= {limit * Ts:g} s at sample_time {Ts:g} s), found {dur!r} s = {samples:.4g} "
            f"samples ({samples * BYTES_PER_SAMPLE / 2**30:.4g} GiB)"
        )


def _controller_checks(cfg: dict[str, Any]) -> None:
    """Pitch limits around the trim, plausible speeds around the reference, T_t >= Ts."""
    c, t = cfg["controller"], cfg["turbine"]
    if not c["pitch_min"] < c["pitch_max"]:
        raise ConfigError(
            f"controller.pitch_max: expected above pitch_min ({c['pitch_min']!r} rad), "
            f"found {c['pitch_max']!r}"
        )
    if not c["pitch_min"] <= t["theta_p"] <= c["pitch_max"]:
        raise ConfigError(
            f"turbine.theta_p: expected within the pitch limits [{c['pitch_min']:g}, "
            f"{c['pitch_max']:g}] rad, found {t['theta_p']!r}"
        )
    if not c["rotor_speed_min"] < t["Omega_r"] < c["rotor_speed_max"]:
        raise ConfigError(
            f"controller.rotor_speed_max: expected rotor_speed_min < turbine.Omega_r "
            f"({t['Omega_r']!r} rad/s) < rotor_speed_max, found [{c['rotor_speed_min']!r}, "
            f"{c['rotor_speed_max']!r}]"
        )
    if c["antiwindup_time"] < cfg["sample_time"]:
        raise ConfigError(
            f"controller.antiwindup_time: expected >= sample_time ({cfg['sample_time']!r} s), "
            f"found {c['antiwindup_time']!r}"
        )


def _cross_checks(cfg: dict[str, Any]) -> None:
    _size_checks(cfg)
    _controller_checks(cfg)
    _wind_envelope_checks(cfg)
    if cfg["wind"]["source"] == "csv" and not cfg["wind"]["csv"]:
        raise ConfigError(
            "wind.csv: expected a CSV file path when wind.source is 'csv', found null"
        )
    for kind in ("gain", "delay"):
        f = cfg["faults"][kind]
        if f["kind"] == "intermittent" and f["end"] <= f["start"]:
            raise ConfigError(
                f"faults.{kind}.end: expected a time after start ({f['start']}), found {f['end']!r}"
            )
    for name in ("imm_gain", "imm_delay"):
        imm = cfg["estimators"][name]
        vals = imm["values"]
        if vals is not None and (
            len(vals) < 2
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < math.inf
                for v in vals
            )
        ):
            raise ConfigError(
                f"estimators.{name}.values: expected a list of at least 2 positive numbers, "
                f"found {vals!r}"
            )
        if imm["threshold_clear"] >= imm["threshold_raise"]:
            raise ConfigError(
                f"estimators.{name}.threshold_clear: expected below threshold_raise "
                f"({imm['threshold_raise']}), found {imm['threshold_clear']!r}"
            )
    _guard_checks(cfg["guard"])
    _farm_checks(cfg)
    cfg["clock"]["start"] = _clock_start_text(cfg["clock"]["start"])
    kf = cfg["estimators"]["kf"]
    if kf["threshold_clear"] <= kf["threshold_raise"]:
        raise ConfigError(
            f"estimators.kf.threshold_clear: expected above threshold_raise "
            f"({kf['threshold_raise']}), found {kf['threshold_clear']!r}"
        )


def validate(data: Any) -> dict[str, Any]:
    """Return the complete scenario (defaults filled in) or raise ConfigError naming the field."""
    cfg = _validate(data, SCHEMA, "")
    _cross_checks(cfg)
    return cfg


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split a ``--set`` override 'a.b=value' into its key path and YAML-parsed value."""
    if "=" not in text:
        raise ConfigError(f"--set: expected key=value, found {text!r}")
    key, raw = text.split("=", 1)
    try:
        value = yaml_load(raw)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {key}: value {raw!r} is not a YAML scalar: {exc}") from None
    return key.strip().split("."), value


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """A copy of the raw scenario ``data`` with the ``--set`` overrides applied (keys checked)."""
    data = copy.deepcopy(data) if data else {}
    for text in overrides:
        keys, value = parse_override(text)
        node: Any = data
        spec: Any = SCHEMA
        for i, k in enumerate(keys):
            if not isinstance(spec, dict) or k not in spec:
                raise ConfigError(
                    f"--set {'.'.join(keys)}: unknown field {'.'.join(keys[: i + 1])!r}"
                )
            spec = spec[k]
            if i == len(keys) - 1:
                node[k] = value
            else:
                node = node.setdefault(k, {})
                if not isinstance(node, dict):
                    raise ConfigError(
                        f"--set {'.'.join(keys)}: {'.'.join(keys[: i + 1])} is not a mapping"
                    )
    return data


def load_scenario(
    path: str | Path | None, overrides: list[str] | None = None, seed: int | None = None
) -> dict[str, Any]:
    """Read, override and validate a scenario file (None: the built-in default scenario)."""
    data: Any = {}
    if path is not None:
        data = read_scenario_file(path)
    data = apply_overrides(data, overrides or [])
    if seed is not None:
        data["seed"] = seed
    return validate(data)


def turbine_parameters(cfg: dict[str, Any]) -> TurbineParameters:
    """The scenario's turbine parameters."""
    return TurbineParameters.from_mapping(cfg["turbine"])


def n_steps(cfg: dict[str, Any]) -> int:
    """Number of samples of the run: duration / sample_time, rounded."""
    return int(round(cfg["duration"] / cfg["sample_time"]))


def sample_time_ns(cfg: dict[str, Any]) -> int:
    """The sample time in integer nanoseconds."""
    return int(round(cfg["sample_time"] * 1e9))


# --- QoS contract ----------------------------------------------------------------------------
# The QoS classes of the topic contract (hawt_common.topics gives each topic one), as plain data
# in rosbag2's metadata spelling: the ONE table that hawt_common.qos turns into rclpy profiles
# and hawt_bag writes as a bag's offered_qos_profiles. depth 0 with keep_all: unbounded.
QOS_CLASSES: dict[str, dict[str, Any]] = {
    "stream": {
        "history": "keep_all",
        "depth": 0,
        "reliability": "reliable",
        "durability": "volatile",
    },
    "clock": {
        "history": "keep_all",
        "depth": 0,
        "reliability": "reliable",
        "durability": "volatile",
    },
    "state": {
        "history": "keep_last",
        "depth": 1,
        "reliability": "reliable",
        "durability": "transient_local",
    },
    "diagnostics": {
        "history": "keep_last",
        "depth": 100,
        "reliability": "reliable",
        "durability": "volatile",
    },
}
