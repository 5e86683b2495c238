"""The thesis experiments (sections 6.1.2, 6.1.3, 6.3.2, 6.4.2, 7.4, 7.5) as scenarios:
:data:`EXPERIMENTS`.

Each experiment is the built-in default scenario with an abrupt gain fault sigma 1 -> 2/3 at
k = 500 (t = 50 s), plus the experiment's dotted overrides, and the estimator it runs (``kf``,
``window``, ``sls``, ``imm_gain`` or ``imm_delay``, as :func:`hawt_fdi_common.run.make_estimator`
spells them). The thesis's numbers are stored beside each for the results page.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

K_FAULT = 500  # abrupt gain fault sigma 1 -> 2/3 at k = 500 (t = 50 s)
DURATION = 120.0  # [s] = 1200 samples at Ts = 0.1 s


def _num(v: float) -> str:
    """A float as a YAML 1.1 scalar the scenario parser reads as a number (no bare '1e-4')."""
    return np.format_float_positional(float(v), trim="-")


@dataclass(frozen=True)
class Experiment:
    """One thesis experiment: a scenario (overrides of the default) and the estimator to run."""

    name: str
    estimator: str  # the kind of hawt_fdi_common.run.make_estimator
    section: str
    title: str
    overrides: tuple[str, ...]
    thesis: dict[str, Any] = field(
        default_factory=dict
    )  # metric -> value the thesis reports (number or text)
    variant: bool = False  # not an experiment of the thesis: a sensitivity check of ours

    @property
    def gain_fault(self) -> bool:
        """The experiment has the default abrupt gain fault."""
        return not any(o == "faults.gain.kind=none" for o in self.overrides)


NO_NOISE = ("noise.enabled=false",)
NO_GAIN_FAULT = ("faults.gain.kind=none",)


def _kf_wind(meas: str, noise: bool, Q_vw: float) -> tuple[str, ...]:
    r = "1" if noise else "0.01"
    return (
        *(() if noise else NO_NOISE),
        *NO_GAIN_FAULT,
        "estimators.kf.config=wind",
        f"estimators.kf.measurements={meas}",
        f"estimators.kf.Q_vw={_num(Q_vw)}",
        f"estimators.kf.R_scale={r}",
    )


def _kf_sigma(noise: bool, Q_vw: float, Psi: float) -> tuple[str, ...]:
    r = "1" if noise else "0.01"
    return (
        *(() if noise else NO_NOISE),
        "estimators.kf.config=wind_sigma",
        "estimators.kf.measurements=mimo",
        f"estimators.kf.Q_vw={_num(Q_vw)}",
        f"estimators.kf.Psi={_num(Psi)}",
        f"estimators.kf.R_scale={r}",
        "estimators.kf.detector=threshold",
    )  # the thesis's sigma_hat < 0.8 (6.1.3), not the project's default CUSUM


def _imm_gain(
    noise: bool, pi11: float, Q_vw: float, likelihood: str | None = None
) -> tuple[str, ...]:
    """7.4; ``likelihood`` overrides the IMM's |2 pi S| (default: the schema's, the thesis's
    matrix norm; 'determinant' is the Gaussian density, finding 2 of docs/results.md)."""
    r = "1" if noise else "0.01"
    return (
        *(() if noise else NO_NOISE),
        *(() if likelihood is None else (f"estimators.imm_gain.likelihood={likelihood}",)),
        "estimators.imm_gain.values=[1.0,0.6666666666666666]",
        f"estimators.imm_gain.pi11={_num(pi11)}",
        f"estimators.imm_gain.Q_vw={_num(Q_vw)}",
        f"estimators.imm_gain.R_scale={r}",
        "estimators.imm_gain.measurements=mimo",
        "estimators.imm_gain.detector=probability",
    )  # the thesis's rule (7.3), not the project's default CUSUM


def _imm_delay(
    noise: bool, true_delay: float, bank: tuple[float, ...], pi11: float, Q_vw: float
) -> tuple[str, ...]:
    r = "1" if noise else "0.01"
    fault = (
        ("faults.delay.kind=none",)
        if true_delay == 0.2
        else (
            "faults.delay.kind=abrupt",
            f"faults.delay.value={_num(true_delay)}",
            "faults.delay.start=0",
        )
    )
    vals = ",".join(_num(v) for v in bank)
    return (
        *(() if noise else NO_NOISE),
        *NO_GAIN_FAULT,
        *fault,
        "actuator.delay=0.2",
        f"estimators.imm_delay.values=[{vals}]",
        f"estimators.imm_delay.pi11={_num(pi11)}",
        f"estimators.imm_delay.Q_vw={_num(Q_vw)}",
        f"estimators.imm_delay.R_scale={r}",
        "estimators.imm_delay.measurements=mimo",
    )


def _window(w: int, q: float, Q_vw: float) -> tuple[str, ...]:
    return (
        f"estimators.window.w={w}",
        f"estimators.window.q={_num(q)}",
        f"estimators.window.Q_vw={_num(Q_vw)}",
        "estimators.window.R_scale=1",
    )  # standard noise, R = R_smn, MIMO (6.3)


def _sls(w: int, q: float, Q_vw: float, Q_c: float, noise: bool = True) -> tuple[str, ...]:
    return (
        *(() if noise else NO_NOISE),
        f"estimators.sls.w={w}",
        f"estimators.sls.q={_num(q)}",
        f"estimators.sls.Q_vw={_num(Q_vw)}",
        f"estimators.sls.Q_c={_num(Q_c)}",
        f"estimators.sls.R_scale={'1' if noise else '0.01'}",
    )  # MIMO, R = R_smn, bounds 0 < sigma < 1.2 (6.4.2)


_LIST = [
    Experiment(
        "kf-wind-siso-nonoise",
        "kf",
        "6.1.2",
        "KF wind, SISO (Omega_r only), no noise, R = 0.01 R_smn, Q_vw = 5",
        _kf_wind("siso", False, 5.0),
        {"wind_vaf": 94.8},
    ),
    Experiment(
        "kf-wind-mimo-nonoise",
        "kf",
        "6.1.2",
        "KF wind, MIMO, no noise, R = 0.01 R_smn, Q_vw = 5",
        _kf_wind("mimo", False, 5.0),
        {"wind_vaf": 100.0},
    ),
    Experiment(
        "kf-wind-siso-noise",
        "kf",
        "6.1.2",
        "KF wind, SISO, standard noise, R = R_smn, Q_vw = 0.1",
        _kf_wind("siso", True, 0.1),
        {"wind_vaf": 81.7},
    ),
    Experiment(
        "kf-wind-mimo-noise",
        "kf",
        "6.1.2",
        "KF wind, MIMO, standard noise, R = R_smn, Q_vw = 5",
        _kf_wind("mimo", True, 5.0),
        {"wind_vaf": 99.0},
    ),
    Experiment(
        "kf-sigma-nonoise",
        "kf",
        "6.1.3",
        "KF wind + sigma, no noise, R = 0.01 R_smn, Q_vw = 25, Psi = 1e-4 "
        "(Q_vw^1/2 = 5, Psi^1/2 = 0.01)",
        _kf_sigma(False, 25.0, 1e-4),
        {"wind_vaf": 99.98, "sigma_vaf": 99.23, "samples_to_identify": 20, "dsigma_argmin_k": 501},
    ),
    Experiment(
        "kf-sigma-noise",
        "kf",
        "6.1.3",
        "KF wind + sigma, standard noise, R = R_smn, Q_vw = 0.08, Psi = 2e-4",
        _kf_sigma(True, 0.08, 2e-4),
        {"wind_vaf": 99.0, "sigma_vaf": 90.0, "samples_to_0p8": 20},
    ),
    Experiment(
        "imm-gain-nonoise",
        "imm_gain",
        "7.4",
        "IMM sigma in {1, 2/3}, no noise, R = 0.01 R_smn, pi11 = 0.999, Q_vw = 5",
        _imm_gain(False, 0.999, 5.0),
        {"wind_vaf": 99.5, "sigma_vaf": 95.6, "dsigma_argmin_k": 510},
    ),
    Experiment(
        "imm-gain-noise",
        "imm_gain",
        "7.4",
        "IMM sigma in {1, 2/3}, standard noise, R = R_smn, pi11 = 0.999, Q_vw = 0.1",
        _imm_gain(True, 0.999, 0.1),
        {"wind_vaf": 98.2, "sigma_vaf": 96.2, "dsigma_argmin_k": 520},
    ),
    Experiment(
        "imm-delay-02-nonoise",
        "imm_delay",
        "7.5",
        "IMM delay bank {0.2, 0.4}, true 0.2 (nominal), no noise, pi11 = 0.997, Q_vw = 5",
        _imm_delay(False, 0.2, (0.2, 0.4), 0.997, 5.0),
        {"wind_vaf": 99.5, "mu_true_min_late": "> 0.93 for all k"},
    ),
    Experiment(
        "imm-delay-04-nonoise",
        "imm_delay",
        "7.5",
        "IMM delay bank {0.2, 0.4}, true 0.4 from k = 0, no noise, pi11 = 0.997, Q_vw = 5",
        _imm_delay(False, 0.4, (0.2, 0.4), 0.997, 5.0),
        {"wind_vaf": 99.4, "mu_true_min_late": "> 0.93 for k > 600"},
    ),
    Experiment(
        "imm-delay-03-nonoise",
        "imm_delay",
        "7.5",
        "IMM delay bank {0.2, 0.4}, true 0.3 from k = 0, no noise, pi11 = 0.997, Q_vw = 5",
        _imm_delay(False, 0.3, (0.2, 0.4), 0.997, 5.0),
        {
            "wind_vaf": 99.5,
            "mu_fault_early": "~0 (no detection for k < 400)",
            "mu_late": "~0.5 / 0.5, 0.4 s favoured a little",
        },
    ),
    Experiment(
        "imm-delay-03-bank3-nonoise",
        "imm_delay",
        "7.5",
        "IMM delay bank {0.2, 0.3, 0.4}, true 0.3 from k = 0, no noise, pi11 = 0.997, Q_vw = 5",
        _imm_delay(False, 0.3, (0.2, 0.3, 0.4), 0.997, 5.0),
        {},
    ),
    Experiment(
        "imm-delay-04-noise",
        "imm_delay",
        "7.5",
        "IMM delay bank {0.2, 0.4}, true 0.4 from k = 0, standard noise, R = R_smn, "
        "pi11 = 0.9995, Q_vw = 0.5",
        _imm_delay(True, 0.4, (0.2, 0.4), 0.9995, 0.5),
        {"wind_vaf": 98.2, "mu_true_late": "identified, noisier mu"},
    ),
    Experiment(
        "window-sigma-noise",
        "window",
        "6.3.2",
        "window KF, w = 25, Q = 1e-3 diag(6.42), Q_vw = 0.1, standard noise, R = R_smn",
        _window(25, 1e-3, 0.1),
        {"wind_vaf": 99.5, "sigma_vaf": 91.9, "sigma_bias_late": "noisy, unbiased"},
    ),
    Experiment(
        "window-sigma-noise-biased",
        "window",
        "6.3.2",
        "window KF, w = 30, Q = 1 diag(6.42), Q_vw = 1.4, standard noise, R = R_smn",
        _window(30, 1.0, 1.4),
        {"sigma_bias_early": 0.1, "sigma_bias_late": 0.1},
    ),
    Experiment(
        "sls-sigma-noise-biased",
        "sls",
        "6.4.2",
        "SLS (6.56), w = 30, Q = 1 diag(6.42), Q_vw = 1.4, Q_c = 1e-3, standard noise, R = R_smn",
        _sls(30, 1.0, 1.4, 1e-3),
        {
            "wind_vaf": 94.1,
            "sigma_vaf": 78.9,
            "sigma_bias_late": "biased",
            "sigma_upper_bound_share": "sometimes",
        },
    ),
    # sensitivity variants (ours, not the thesis's)
    Experiment(
        "kf-sigma-nonoise-psi0.01",
        "kf",
        "6.1.3 (variant)",
        "as kf-sigma-nonoise but Psi = 0.01 (the printed 0.01 read as the variance)",
        _kf_sigma(False, 25.0, 1e-2),
        {"wind_vaf": 99.98, "sigma_vaf": 99.23, "samples_to_identify": 20, "dsigma_argmin_k": 501},
        variant=True,
    ),
    Experiment(
        "imm-gain-nonoise-q0.1",
        "imm_gain",
        "7.4 (variant)",
        "as imm-gain-nonoise but Q_vw = 0.1 (the noisy experiment's random walk)",
        _imm_gain(False, 0.999, 0.1),
        {"wind_vaf": 99.5, "sigma_vaf": 95.6, "dsigma_argmin_k": 510},
        variant=True,
    ),
    Experiment(
        "imm-gain-nonoise-det",
        "imm_gain",
        "7.4 (variant)",
        "as imm-gain-nonoise but the likelihood normalised by det(2 pi S) (Gaussian density) "
        "instead of the thesis's matrix norm ||2 pi S||",
        _imm_gain(False, 0.999, 5.0, likelihood="determinant"),
        {"wind_vaf": 99.5, "sigma_vaf": 95.6, "dsigma_argmin_k": 510},
        variant=True,
    ),
]
_LIST.append(
    Experiment(
        "sls-sigma-nonoise",
        "sls",
        "6.4.2 (variant)",
        "as sls-sigma-noise-biased but no noise, R = 0.01 R_smn (the closed-loop model is exact)",
        _sls(30, 1.0, 1.4, 1e-3, noise=False),
        {},
        variant=True,
    )
)
_LIST.append(
    Experiment(
        "sls-sigma-nonoise-command",
        "sls",
        "6.4.2 (variant)",
        "as sls-sigma-nonoise with the command row (the controller state read from u, which "
        "(6.51) leaves out)",
        (*_sls(30, 1.0, 1.4, 1e-3, noise=False), "estimators.sls.command_row=true"),
        {},
        variant=True,
    )
)
EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in _LIST}


def scenario(exp: Experiment, seed: int, duration: float = DURATION) -> dict[str, Any]:
    """The validated scenario of experiment ``exp`` for ``seed``."""
    from hawt_common.config import load_scenario

    base = [
        f"duration={_num(duration)}",
        "faults.gain.kind=abrupt",
        f"faults.gain.start={_num(K_FAULT * 0.1)}",
        "faults.gain.value=0.6666666666666666",
        "faults.delay.kind=none",
    ]
    return load_scenario(None, [*base, *exp.overrides], seed)


# -- figure 5.2 and figures 4.3-4.9: the identification (5.3) and closed-loop analysis (chapter 4)
# They run no estimator, so they are kept out of EXPERIMENTS: hawt_thesis.thesis_figures runs
# them (hawt identify / hawt analyze cores) and returns results of the same shape.
FIGURE_EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            "fig5.2-closed-loop-identification",
            "identify",
            "5.3",
            "direct PO-MOESP identification pitch command -> rotor speed on the default scenario "
            "(no excitation, standard noise), order 5 requested",
            ("duration=600",),
            {
                "verdict_inverse_controller": "the model is -1/C_d",
                "vaf_validation": 100.0,
                "order": 5,
            },
        ),
        Experiment(
            "fig4.3-4.9-closed-loop-analysis",
            "analyze",
            "4.1.2, 4.2.2",
            "closed-loop Bode plots dV_w -> dOmega_r, dtheta_p, xdd_nd for sigma in {1, 2/3, 1/3} "
            "and delays 0.1-0.4 s; stability ranges",
            (),
            {
                "lowfreq_gain_ratio_sigma_2_3": "> 1 (magnitude rises as sigma falls)",
                "lowfreq_gain_ratio_sigma_1_3": "> 1",
                "gain_ratio_delay_0_4_at_1rad": "> 1 below 5 rad/s",
                "gain_ratio_delay_0_4_at_8rad": "< 1 above 5 rad/s",
            },
        ),
    )
}
