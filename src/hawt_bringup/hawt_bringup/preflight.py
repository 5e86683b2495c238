"""Checks that need more than the schema, run before anything of a run is created.

:func:`load_scenario` validates every field against the schema. Some errors only show when the
model is built or a file is opened; :func:`preflight` runs those checks before the launcher
creates a bag directory or starts a node, so a bad scenario leaves nothing behind:

- the linear model can be built from the turbine parameters (``turbine``);
- the closed loop of the configured PI controller is stable for the nominal actuator and for
  every configured fault (``controller``; skipped with ``controller.allow_unstable: true``);
- every enabled estimator passes its kind's own preflight (the IMM's model set and transition
  matrix, ``estimators.imm_<bank>.values|transition``) and builds with its detector
  (``estimators.<kind>``);
- a CSV wind file exists, is numeric and covers the run (``wind.csv``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from hawt_common.errors import HawtError


class PreflightError(HawtError, ValueError):
    """The scenario passed the schema but cannot run; the message names the field."""


def check_model(cfg: dict[str, Any]) -> None:
    """The plant model of the turbine parameters must build and be finite."""
    from hawt_turbine.linear import ModelError, build_pieces
    from hawt_turbine.parameters import turbine_parameters

    try:
        pieces = build_pieces(turbine_parameters(cfg), cfg["sample_time"], cfg["actuator"]["delay"])
    except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise PreflightError(
            f"turbine: expected parameters of a buildable model, found: {exc}"
        ) from None
    if not all(np.all(np.isfinite(M)) for M in (pieces.series_d.A, pieces.series_d.B)):
        raise PreflightError(
            "turbine: expected parameters giving a finite discrete model, found non-finite "
            "matrices (check the magnitudes of the turbine fields)"
        )


def check_stability(cfg: dict[str, Any]) -> None:
    """The configured closed loop must be stable unless ``controller.allow_unstable``."""
    if cfg["controller"]["allow_unstable"]:
        return
    from hawt_controller.stability import unstable_cases

    bad = unstable_cases(cfg)
    if bad:
        c = cfg["controller"]
        cases = "; ".join(
            f"{b.label} (sigma {b.sigma:.3g}, delay {b.delay:.3g} s): {b.radius:.6g}" for b in bad
        )
        raise PreflightError(
            f"controller: expected a stable closed loop (largest discrete eigenvalue magnitude "
            f"< 1) for K_PD {c['K_PD']!r} and tau_PD {c['tau_PD']!r}, found {cases}; set "
            "controller.allow_unstable: true if the instability is intended"
        )


def check_estimators(cfg: dict[str, Any]) -> None:
    """Every enabled estimator (with its detector) must build from the scenario."""
    from hawt_fdi_common.registry import enabled_kinds, resolve

    for k in enabled_kinds(cfg):
        kind = k.kind
        if k.preflight is not None:
            try:
                resolve(k.preflight)(cfg, k)
            except ValueError as exc:
                raise PreflightError(str(exc)) from None
        try:
            k.make_estimator(cfg)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            raise PreflightError(
                f"estimators.{kind}: expected parameters the estimator can be built from, "
                f"found: {exc}"
            ) from None


def check_scada(cfg: dict[str, Any]) -> None:
    """``hawt launch --scada``: the bridge's users file (readable YAML, known roles, salted
    hashes) and client-certificate trust list before any process starts; the message names the
    field and the entry (hawt_scada is imported only then: ``--scada`` needs it anyway)."""
    if not cfg.get("scada", {}).get("enabled"):
        return
    from hawt_scada.trust import TrustError, check_trusted_dir
    from hawt_scada.users import UsersError, check_users

    try:
        check_users(cfg["scada"])
        check_trusted_dir(cfg["scada"])
    except (UsersError, TrustError) as exc:
        raise PreflightError(str(exc)) from None


def check_wind(cfg: dict[str, Any]) -> None:
    """A CSV wind file must exist, be numeric and cover the run."""
    if cfg["wind"]["source"] != "csv":
        return
    from hawt_common.config import n_steps
    from hawt_plant_sim.wind import WindError, check_csv

    try:
        check_csv(cfg["wind"]["csv"], n_steps(cfg), cfg["sample_time"], cfg["wind"]["csv_max_gap"])
    except WindError as exc:
        raise PreflightError(f"wind.csv: {exc}") from None


def preflight(cfg: dict[str, Any]) -> None:
    """Raise :class:`PreflightError` if the validated scenario ``cfg`` cannot run."""
    with np.errstate(all="ignore"):  # absurd magnitudes end as a PreflightError, not warnings
        check_model(cfg)
        check_stability(cfg)
        check_estimators(cfg)
    check_wind(cfg)
    check_scada(cfg)
