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

_CONTROLLER = {
    "K_PD": number(-4.02508e-2, doc="PI gain (3.18) [rad/(rad/s)/s], ECN design"),
    "tau_PD": positive(14.254, "PI zero (3.18) [s]"),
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


CONTROLLER = Section(
    _CONTROLLER,
    _check_controller,
    "the PI pitch controller (hawt_controller.pi) and its identification excitation",
)
