"""The simulated pitch actuators (hawt_plant_sim.actuator) and the estimators' exact-delay model
(hawt_turbine.linear.series_with_transport_delay): physics, not snapshots."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_common.config import ConfigError, load_scenario
from hawt_plant_sim.actuator import (
    DYNAMICS_FAULTS,
    Dynamics,
    SecondOrderActuator,
    TransportActuator,
)
from hawt_turbine.linear import build_pieces, discretize, series_with_transport_delay
from hawt_turbine.parameters import TurbineParameters

Ts = 0.1


def _drive(act, v: np.ndarray, delay: float, severity: float = 0.0) -> np.ndarray:
    """The pitch at each fine step of each sample, flattened."""
    return np.concatenate([act.substeps(float(x), delay, severity).copy() for x in v])


def test_transport_whole_samples_is_a_pure_shift():
    v = np.random.default_rng(1).standard_normal(200)
    y = _drive(TransportActuator(Ts, 10, 0.4), v, 0.2)[::10]  # at the sample instants
    assert np.array_equal(y[2:], v[:-2]) and np.all(y[:2] == 0.0)
    y4 = _drive(TransportActuator(Ts, 10, 0.4), v, 0.4)[::10]
    assert np.array_equal(y4[4:], v[:-4])


def test_transport_fractional_delay_switches_at_the_fine_step():
    # T = 0.25 s = 2 Ts + 0.05: v(k-3) for the first 0.05 s of sample k, then v(k-2)
    v = np.random.default_rng(2).standard_normal(100)
    y = _drive(TransportActuator(Ts, 10, 0.4), v, 0.25).reshape(100, 10)
    assert np.array_equal(y[3:, :5], np.repeat(v[:-3, None], 5, axis=1))
    assert np.array_equal(y[3:, 5:], np.repeat(v[1:-2, None], 5, axis=1))


def test_second_order_step_has_unit_gain_and_the_overshoot_of_its_damping():
    act = SecondOrderActuator(Ts, 200, 0.4, Dynamics(11.11, 0.6), "pressure_drop", 100.0)
    y = _drive(act, np.full(100, 0.01), 0.2)
    assert abs(y[-1] - 0.01) < 1e-9
    overshoot = y.max() / 0.01 - 1.0
    # exp(-zeta pi / sqrt(1 - zeta^2)) = 9.48 % for the continuous response
    assert abs(overshoot - 0.0948) < 0.005
    # nothing before the transport delay, and the pitch is continuous: at the instant the
    # delayed step arrives (fine step 400) it has not moved yet
    assert np.all(y[:401] == 0.0) and y[401] > 0.0


def test_second_order_rate_limit_bounds_the_pitch_rate():
    rate = math.radians(10.0)
    act = SecondOrderActuator(Ts, 20, 0.4, Dynamics(11.11, 0.6), "pressure_drop", rate)
    y = _drive(act, np.full(60, math.radians(8.0)), 0.0)
    assert np.max(np.abs(np.diff(y))) <= rate * Ts / 20 * (1 + 1e-12)
    assert abs(y[-1] - math.radians(8.0)) < 1e-6  # it gets there, later


@pytest.mark.parametrize("fault", sorted(DYNAMICS_FAULTS))
def test_dynamics_fault_moves_to_the_benchmark_values(fault):
    healthy = Dynamics(11.11, 0.6)
    assert Dynamics.faulty(healthy, fault, 0.0) == healthy
    full = Dynamics.faulty(healthy, fault, 1.0)
    assert (full.wn, full.zeta) == pytest.approx(DYNAMICS_FAULTS[fault], rel=1e-12)
    half = Dynamics.faulty(healthy, fault, 0.5)
    assert min(healthy.wn, full.wn) < half.wn < max(healthy.wn, full.wn)


def _fine_reference(plant_c, u: np.ndarray, delay: float, N: int = 50) -> np.ndarray:
    """Outputs at the samples of the continuous plant with the held u delayed by ``delay``."""
    F = discretize(plant_c, Ts / N)
    x, out = np.zeros(plant_c.n), []
    for k in range(len(u)):
        for i in range(N):
            j = math.floor(k + i / N - delay / Ts + 1e-9)
            uu = u[j] if j >= 0 else 0.0
            if i == 0:
                out.append(F.C @ x + F.D @ [0.0, uu])
            x = F.A @ x + F.B @ [0.0, uu]
    return np.array(out)


@pytest.mark.parametrize("delay", [0.0, 0.2, 0.25])
def test_exact_delay_model_matches_the_continuous_plant(delay):
    plant_c = build_pieces(TurbineParameters()).plant_c
    S = series_with_transport_delay(plant_c, delay, Ts)
    u = np.random.default_rng(3).standard_normal(80) * 0.01
    x, y = np.zeros(S.n), []
    for uk in u:
        y.append(S.C @ x + S.D @ [0.0, uk])
        x = S.A @ x + S.B @ [0.0, uk]
    ref = _fine_reference(plant_c, u, delay)
    scale = np.max(np.abs(ref), axis=0)
    assert np.max(np.abs(np.array(y) - ref) / scale) < 1e-9


def test_pade_passes_the_command_to_the_nodding_acceleration_at_once_a_delay_does_not():
    """The mechanism behind the collapse of sigma-hat on a real delay (docs/physical_plant.md):
    the Pade block's gain tends to 1, so the model's nodding acceleration answers the command
    of the same sample; through an exact 0.2 s delay nothing arrives for two samples."""
    pieces = build_pieces(TurbineParameters())
    exact = series_with_transport_delay(pieces.plant_c, 0.2, Ts)
    assert abs(pieces.series_d.D[1, 1]) > 0.1 * abs(pieces.plant_d.D[1, 1])
    assert exact.D[1, 1] == 0.0


def _sigma_hat(actuator: str, model: str, fault: str) -> tuple[float, float]:
    from hawt_controller.closed_loop import simulate
    from hawt_fdi_common.run import make_estimator, run_estimator

    cfg = load_scenario(
        None,
        [
            "duration=300",
            f"faults.gain.kind={fault}",
            "faults.gain.value=0.6",
            "faults.gain.start=150",
            f"actuator.model={actuator}",
            f"estimator_model.actuator={model}",
        ],
    )
    out = run_estimator(make_estimator("kf", cfg), simulate(cfg))
    s, t = out.column("pitch_gain"), out.time
    return float(np.mean(s[(t > 60) & (t < 150)])), float(np.mean(s[t > 200]))


def test_kf_with_the_exact_delay_reads_sigma_on_a_transport_delay_plant():
    pre, post = _sigma_hat("transport", "transport", "abrupt")
    assert abs(pre - 1.0) < 0.1 and abs(post - 0.6) < 0.1
    pade_pre, _ = _sigma_hat("transport", "pade", "none")
    assert pade_pre < 0.5  # the thesis's model on the same plant: the collapse it fixes


def test_actuator_schema_refuses_what_it_cannot_simulate():
    with pytest.raises(ConfigError, match="actuator.model"):
        load_scenario(None, ["actuator.model=hydraulic"])
    with pytest.raises(ConfigError, match="faults.dynamics.value"):
        load_scenario(None, ["faults.dynamics.value=1.5"])
    with pytest.raises(ConfigError, match="actuator.substeps"):
        load_scenario(None, ["actuator.model=second_order", "actuator.substeps=1"])


def _plant_error(substeps: int) -> np.ndarray:
    """max |plant - exact| / std of (rotor speed, nodding acceleration), open loop, for a held
    random command through a 0.2 s delay and the 2nd-order actuator."""
    from hawt_plant_sim.plant import PlantCore
    from hawt_turbine.linear import with_actuator_dynamics

    cfg = load_scenario(None, [
        "actuator.model=second_order", f"actuator.substeps={substeps}",
        "actuator.rate_limit=100", "noise.enabled=false", "wind.turbulence_intensity=0",
        "faults.gain.kind=none",
    ])  # fmt: skip
    plant = PlantCore(cfg)
    exact = series_with_transport_delay(
        with_actuator_dynamics(plant.pieces.plant_c, 11.11, 0.6), 0.2, Ts
    )
    v = np.random.default_rng(4).standard_normal(300) * 0.01
    x, ref, got = np.zeros(exact.n), [], []
    for vk in v:
        omega = plant.rotor_speed()
        nd, _ = plant.complete(plant.trim + vk)
        got.append((omega - plant.params.Omega_r, nd))
        ref.append(exact.C[:2] @ x + exact.D[:2] @ [0.0, vk])
        x = exact.A @ x + exact.B @ [0.0, vk]
    got, ref = np.array(got), np.array(ref)
    return np.max(np.abs(got - ref), axis=0) / np.std(ref, axis=0)


def test_linear_plant_integrates_the_2nd_order_actuator_like_the_exact_solution():
    """The plant runs a physical actuator at its fine step; the exact solution of delay, actuator
    and plant under a held command is the ZOH discretization of their series connection
    (:func:`with_actuator_dynamics`, :func:`series_with_transport_delay`). The error is first
    order in the fine step: a quarter of the step, a quarter of the error."""
    coarse, fine = _plant_error(25), _plant_error(100)
    assert np.all(fine < 0.02), fine  # 1.6 % of the nodding std at Ts / 100
    assert np.all(coarse / fine > 3.0), (coarse, fine)
