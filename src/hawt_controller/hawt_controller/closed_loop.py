"""The closed loop without ROS: plant, PI controller and fault injector, sample by sample.

This is the same sequence of core calls the node graph makes (plant -> controller -> injector
-> plant), so that ``hawt simulate`` and ``hawt launch`` of one scenario and seed give the same
numbers. :func:`closed_loop_matrix` gives the discrete closed-loop state matrix (4.21).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from hawt_common.config import sample_time_ns
from hawt_plant_sim.plant import make_plant, pitch_trim
from hawt_turbine.linear import ModelPieces, delay_model, discretize

from hawt_controller.excitation import excitation_from_config
from hawt_controller.injector import FaultInjector
from hawt_controller.pi import GainSchedule, PIController, PitchLimits, pi_matrices

SIGNALS = (
    "time",
    "wind_speed",
    "pitch_gain",
    "pitch_delay",
    "rotor_speed",
    "acc_nodding",
    "acc_naying",
    "pitch_command",
    "pitch_applied",
    "excitation",  # r [rad] in the command (controller.excitation; 0 when off)
    "generator_speed",  # measured Omega_g [rad/s] (slow shaft)
    "pitch_angle",  # measured blade pitch [rad] (the pitch position sensor)
)


@dataclass
class Run:
    """Recorded signals of one run, one row per sample; absolute physical units."""

    stamps_ns: np.ndarray
    signals: dict[str, np.ndarray]
    cfg: dict[str, Any]
    counters: dict[str, int] = field(default_factory=dict)  # controller: rejected, limits active

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    def save(self, path: str) -> None:
        """Write the stamps and signals to an ``.npz`` file."""
        np.savez(path, stamps_ns=self.stamps_ns, **self.signals)


def pitch_limits(cfg: dict[str, Any]) -> PitchLimits:
    """The scenario's pitch angle and rate limits, plausible rotor speeds and tracking time."""
    c = cfg["controller"]
    return PitchLimits(
        c["pitch_min"],
        c["pitch_max"],
        c["pitch_rate_max"],
        c["rotor_speed_min"],
        c["rotor_speed_max"],
        c["antiwindup_time"],
    )


def make_controller(cfg: dict[str, Any]) -> PIController:
    """The scenario's PI controller (gains, sample time, reference speed, trim and limits); the
    trim is the plant's initial steady pitch (:func:`hawt_plant_sim.plant.pitch_trim`:
    ``turbine.theta_p`` for the linear plant), so the loop starts without a transient. A
    non-empty ``controller.gain_schedule`` schedules KP and KI on the pitch command."""
    c, t = cfg["controller"], cfg["turbine"]
    return PIController(
        c["K_PD"],
        c["tau_PD"],
        cfg["sample_time"],
        t["Omega_r"],
        pitch_trim(cfg),
        pitch_limits(cfg),
        GainSchedule.from_points(c.get("gain_schedule") or []),
    )


def simulate(cfg: dict[str, Any], steps: int | None = None) -> Run:
    """Run the scenario offline; ``steps`` limits the number of samples (default: duration)."""
    plant = make_plant(cfg)
    ctrl = make_controller(cfg)
    inj = FaultInjector.from_config(cfg)
    exc = excitation_from_config(cfg)
    n = plant.n_steps if steps is None else min(steps, plant.n_steps)
    out = {name: np.empty(n) for name in SIGNALS}
    dt_ns = sample_time_ns(cfg)
    for k in range(n):
        truth = plant.truth(k)
        omega = plant.rotor_speed()
        omega_g = plant.generator_speed()
        cmd = ctrl.step(omega, exc.at(k * dt_ns))
        app = inj.step(k, cmd)
        nd, ny = plant.complete(app)
        row = (
            k * dt_ns * 1e-9,
            truth.wind_speed,
            truth.pitch_gain,
            truth.pitch_delay,
            omega,
            nd,
            ny,
            cmd,
            app,
            ctrl.excitation,
            omega_g,
            plant.pitch_angle(),
        )
        for name, v in zip(SIGNALS, row):
            out[name][k] = v
    counters = {
        "rejected": ctrl.rejected,
        "saturated": ctrl.saturated,
        "rate_limited": ctrl.rate_limited,
    }
    return Run(np.arange(n, dtype=np.int64) * dt_ns, out, cfg, counters)


def closed_loop_matrix(
    pieces: ModelPieces, K_PD: float, tau_PD: float, sigma: float, delay: float
) -> np.ndarray:
    """Discrete closed-loop A (4.21) for gain sigma and delay T; state [x, x_delay, x_pi]."""
    G = pieces.plant_d
    d = discretize(delay_model(delay), pieces.Ts)
    pi = pi_matrices(K_PD, tau_PD, pieces.Ts)
    n = G.n
    B_th = G.B[:, 1:2]
    C_om = G.C[0:1]
    # u_bar = -(C_pi x_pi + D_pi C_om x); v = sigma u_bar; theta_d = C_d x_d + D_d v
    K_x = -pi.D * C_om  # u_bar from x
    K_pi = -pi.C  # u_bar from x_pi
    A = np.zeros((n + 3, n + 3))
    A[:n, :n] = G.A + B_th @ (d.D * sigma) @ K_x
    A[:n, n : n + 2] = B_th @ d.C
    A[:n, n + 2 :] = B_th @ (d.D * sigma) * K_pi
    A[n : n + 2, :n] = d.B * sigma @ K_x
    A[n : n + 2, n : n + 2] = d.A
    A[n : n + 2, n + 2 :] = d.B * sigma * K_pi
    A[n + 2 :, :n] = pi.B * C_om
    A[n + 2, n + 2] = pi.A
    return A
