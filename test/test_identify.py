"""hawt identify: closed-loop PO-MOESP finds -1/C_d without excitation (thesis 5.3) and G0 with."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hawt_analysis.identify import IdentifyError, identify_arrays, identify_bag, references
from hawt_analysis.sim_bag import write_run_bag
from hawt_analysis.subspace import DiscreteModel, SubspaceError, po_moesp
from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_controller.pi import PIController
from hawt_turbine.linear import build_pieces
from hawt_turbine.parameters import turbine_parameters


@pytest.fixture(scope="module")
def cfg():
    return load_scenario(None, ["duration=400"], 3)


def excited_loop(cfg, r, wind, sigma=1.0):
    """The closed loop (deviations) with an external signal r added to the controller output."""
    g = build_pieces(turbine_parameters(cfg), 0.1, cfg["actuator"]["delay"]).series_d
    c = cfg["controller"]
    pi = PIController(c["K_PD"], c["tau_PD"], 0.1, 0.0, 0.0)
    x = np.zeros(g.n)
    u, y = np.empty(len(r)), np.empty(len(r))
    for k in range(len(r)):
        y[k] = g.C[0] @ x
        u[k] = pi.step(y[k]) + r[k]
        x = g.A @ x + g.B[:, 0] * wind[k] + g.B[:, 1] * sigma * u[k]
    return u, y


def test_po_moesp_recovers_a_known_stable_system():
    rng = np.random.default_rng(0)
    m = DiscreteModel(
        np.array([[0.9, 0.2], [-0.2, 0.9]]),
        np.array([[1.0], [0.5]]),
        np.array([[1.0, 0.0]]),
        0.3,
        0.1,
    )
    u = rng.standard_normal(3000)
    res = po_moesp(u, m.simulate(u), 2, 0.1)
    w = np.linspace(0.1, 30, 40)
    assert res.model.n == 2
    assert np.allclose(res.model.frequency_response(w), m.frequency_response(w), rtol=1e-8)
    assert np.allclose(np.sort(np.linalg.eigvals(res.model.A)), np.sort(np.linalg.eigvals(m.A)))


def test_po_moesp_refuses_bad_data():
    with pytest.raises(SubspaceError, match="finite"):
        po_moesp(np.array([1.0, np.nan] * 100), np.zeros(200), 2, 0.1)
    with pytest.raises(SubspaceError, match="constant"):
        po_moesp(np.ones(500), np.zeros(500), 2, 0.1)
    with pytest.raises(SubspaceError, match="samples"):
        po_moesp(np.arange(20.0), np.arange(20.0), 2, 0.1)


def test_inverse_controller_reference_inverts_the_pi(cfg):
    refs = references(cfg)
    c = cfg["controller"]
    pi = PIController(c["K_PD"], c["tau_PD"], 0.1, 0.0, 0.0)
    rng = np.random.default_rng(1)
    y = rng.standard_normal(200)
    u = np.array([pi.step(v) for v in y])
    assert np.allclose(refs.inverse_controller.simulate(u), y, atol=1e-9)


def test_default_scenario_without_excitation_identifies_the_inverse_controller(cfg):
    run = simulate(cfg)
    res = identify_arrays(run["pitch_command"], run["rotor_speed"], cfg, 5)
    assert res["verdict"] == "inverse_controller"
    assert res["distance_inverse_controller"] < 1e-3
    assert res["distance_plant"] > 0.5
    assert res["vaf_validation"] > 99.0
    assert res["sigma_estimate"] is None


@pytest.mark.parametrize("sigma", [1.0, 2.0 / 3.0])
def test_excitation_without_wind_identifies_the_plant_and_sigma(cfg, sigma):
    rng = np.random.default_rng(2)
    n = 4000
    r = 0.01 * np.repeat(np.sign(rng.standard_normal(n // 5)), 5)
    u, y = excited_loop(cfg, r, np.zeros(n), sigma)
    res = identify_arrays(u, y, cfg, 12)
    assert res["verdict"] == "plant"
    assert res["sigma_estimate"] == pytest.approx(sigma, abs=1e-6)


def test_bag_round_trip_json_and_figures(cfg, tmp_path):
    run = simulate(cfg)
    bag = write_run_bag(run, tmp_path / "bag")
    res = identify_bag(bag, cfg, 5, out=tmp_path / "fig")
    json.dumps(res)
    assert res["verdict"] == "inverse_controller"
    assert set(res) >= {"distance_plant", "distance_inverse_controller", "order",
                        "vaf_validation", "sigma_estimate"}  # fmt: skip
    assert all(
        (tmp_path / "fig" / n).stat().st_size > 0
        for n in ("identify_impulse.png", "identify_bode.png")
    )


def test_non_finite_samples_use_the_longest_finite_stretch(cfg):
    run = simulate(cfg)
    u, y = run["pitch_command"].copy(), run["rotor_speed"].copy()
    y[100] = np.nan
    u[3000] = np.inf
    res = identify_arrays(u, y, cfg, 5)
    assert res["samples_identification"] + res["samples_validation"] == 3000 - 101
    assert res["verdict"] == "inverse_controller"


def test_too_few_finite_samples_are_refused(cfg):
    u = np.full(5000, np.nan)
    with pytest.raises(IdentifyError, match="found 0"):
        identify_arrays(u, np.zeros(5000), cfg)
    with pytest.raises(IdentifyError, match="found 100"):
        identify_arrays(np.arange(100.0), np.zeros(100), cfg)


def test_bag_without_the_topics_is_refused(tmp_path):
    from hawt_bag import BagWriter

    with BagWriter(tmp_path / "empty") as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", "clock")
    with pytest.raises(IdentifyError, match="pitch_command"):
        identify_bag(tmp_path / "empty", load_scenario(None, [], 1))


def test_cli(tmp_path, cfg, capsys):
    from hawt_bringup.cli import main

    bag = write_run_bag(simulate(cfg), tmp_path / "bag")
    assert main(["identify", str(bag), "--json", "--set", "duration=400"]) == 0
    assert json.loads(capsys.readouterr().out)["verdict"] == "inverse_controller"
    assert main(["identify", str(bag), "--order", "0"]) == 2
