"""The ``controller`` section of the schema (:mod:`hawt_controller.pi`, with the identification
excitation of :mod:`hawt_controller.excitation`) and its cross-field check (registered in
``hawt.schema`` by this package's setup.cfg)."""

from __future__ import annotations

import math
from typing import Any

from hawt_common.fields import Field, Section, choice, number, positive
from hawt_common.scenario_yaml import ConfigError

# controller.excitation (issue 11, beyond the thesis): off by default; hawt identify uses it
# (published on control/excitation) for closed-loop identification of G0 and sigma.
_EXCITATION = {
    "kind": choice(
        "none",
        ("none", "prbs"),
        "identification excitation: none, or a seeded random binary signal of +-amplitude "
        "added to the PI output before the pitch limits",
    ),
    "amplitude": number(
        0.0087,
        lambda v: 0 < v <= 0.1745,
        "an amplitude in (0, 0.1745] rad (10 deg)",
        doc="amplitude of the random binary signal [rad]",
    ),
    "min_hold": number(
        0.5,
        lambda v: 0 < v <= 600,
        "a hold time in (0, 600] s",
        doc="each level is held at least this long (rounded up to whole samples) [s]",
    ),
    "seed": Field(
        int, 0, lambda v: 0 <= v < 2**63, "an integer in [0, 2^63)", doc="seed of the signal"
    ),
}


def _valid_schedule(points: Any) -> bool:
    """A list of [pitch, KP, KI] finite numbers, pitch strictly increasing, KI nonzero."""
    if not all(isinstance(p, list) and len(p) == 3 for p in points):
        return False
    flat = [v for p in points for v in p]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in flat):
        return False
    if not all(math.isfinite(v) for v in flat) or any(p[2] == 0 for p in points):
        return False
    return all(a[0] < b[0] for a, b in zip(points, points[1:]))


def _resolve(cfg: dict[str, Any]) -> None:
    """The null turbine fields (hawt_turbine.schema.resolve) and the null K_PD, tau_PD and
    gain_schedule from ``turbine.preset`` (in place, idempotent)."""
    from hawt_turbine.presets import controller_gains, gain_schedule
    from hawt_turbine.schema import resolve

    t, c = resolve(cfg), cfg["controller"]
    if c["gain_schedule"] is None:
        c["gain_schedule"] = gain_schedule(t["preset"])
    if c["K_PD"] is None or c["tau_PD"] is None:
        k, tau = controller_gains(t["preset"], t["theta_p"])
        c["K_PD"] = k if c["K_PD"] is None else c["K_PD"]
        c["tau_PD"] = tau if c["tau_PD"] is None else c["tau_PD"]


_CONTROLLER = {
    # null: the preset's (turbine.preset, hawt_turbine.presets): typed in (thesis_6mw: the
    # ECN design) or its gain schedule's at the design pitch (nrel_5mw)
    "K_PD": number(
        None,
        nullable=True,
        doc="PI gain (3.18) [rad/(rad/s)/s]; null: the preset's (thesis_6mw: -0.0402508, the "
        "ECN design; nrel_5mw: KI of its gain schedule at the design pitch)",
    ),
    "tau_PD": number(
        None,
        lambda v: v > 0,
        "a positive number or null (the preset's)",
        nullable=True,
        doc="PI zero (3.18) [s]; null: the preset's (thesis_6mw: 14.254; nrel_5mw: KP / KI of "
        "its gain schedule at the design pitch)",
    ),
    "gain_schedule": Field(
        list,
        None,
        _valid_schedule,
        "a list of [pitch rad, KP, KI] points, finite, pitch strictly increasing, KI nonzero",
        True,
        doc="PI gain schedule over the pitch command (hawt_controller.pi): [[pitch rad, KP "
        "rad/(rad/s), KI rad/(rad/s)/s], ...] on the slow shaft, linear in between; [] the fixed "
        "PI (K_PD, tau_PD); null: the preset's (thesis_6mw: []; nrel_5mw: ROSCO's DISCON.IN "
        "schedule x gearbox 97)",
    ),
    # Pitch limits (hawt_controller.pi) on the command. The thesis gives none; 90 deg
    # (feather) and the rate limit are assumptions after the NREL 5-MW reference (Jonkman et
    # al. 2009, NREL/TP-500-38060: 0 to 90 deg, 8 deg/s), widened so that they stay inactive
    # in every thesis experiment: the noise-driven command rate of the linear loop reaches
    # 15.2 deg/s in 12.5 h (20 deg/s: emergency-feathering rates of large pitch systems), and
    # a gain fault sigma scales the applied deviation, so the command goes to
    # -15.4 deg for sigma 1/3 while the applied pitch stays >= -0.1 deg. A fine pitch of
    # -2 deg would clip sigma 1/2 and 1/3 runs, and the open-loop unstable plant then runs
    # away: the lower limit is -25 deg (a command limit, not the blade's fine pitch).
    "pitch_min": number(math.radians(-25.0), doc="lower pitch command limit [rad]"),
    "pitch_max": number(math.pi / 2, doc="upper pitch command limit (feather) [rad]"),
    "pitch_rate_max": positive(math.radians(20.0), "pitch command rate limit [rad/s]"),
    "antiwindup_time": positive(
        1.0, "back-calculation anti-windup tracking time T_t [s], >= sample_time"
    ),
    # the guard uses the same range (guard section): one range for both
    "rotor_speed_min": number(
        0.0, doc="measured rotor speeds below this hold the last command [rad/s]"
    ),
    "rotor_speed_max": number(
        2.5,
        doc="measured rotor speeds above this hold the last command [rad/s] (2.15 x rated: "
        "beyond any overspeed trip)",
    ),
    # checked in preflight (hawt_controller.stability)
    "allow_unstable": Field(
        bool,
        False,
        doc="accept a closed loop (nominal or with the configured faults) that is not stable",
    ),
    "excitation": _EXCITATION,
}


def _check_controller(cfg: dict[str, Any]) -> None:
    """The preset resolved (this check runs before the turbine section's), pitch limits around
    the trim, plausible speeds around the reference, T_t >= Ts."""
    _resolve(cfg)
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


CONTROLLER = Section(
    _CONTROLLER,
    _check_controller,
    "the PI pitch controller (hawt_controller.pi) and its identification excitation",
)
