"""``hawt experiment``: one short experiment end to end (no snapshot numbers)."""

from __future__ import annotations

import argparse
import json
import math

import pytest
from hawt_fdi_common.inputs import CORE_INPUTS
from hawt_fdi_common.registry import kinds
from hawt_thesis.experiments import EXPERIMENTS, register, run_experiment, write_markdown


def test_every_experiment_names_an_estimator_kind():
    """... and every kind of the thesis (its three inputs) has an experiment."""
    thesis = {k.kind for k in kinds() if k.inputs == CORE_INPUTS}
    assert {e.estimator for e in EXPERIMENTS.values()} == thesis


def test_kf_sigma_experiment_end_to_end(tmp_path):
    res = run_experiment("kf-sigma-noise", 1, out=tmp_path, duration=60.0)
    assert res["samples"] == 600
    s = res["summary"]
    for key in ("wind_vaf", "sigma_vaf"):
        v = s[key]["mean"]
        assert v is not None and math.isfinite(v) and 0.0 < v <= 100.0, (key, v)
    assert res["summary"]["dsigma_argmin_k"]["mean"] >= 500
    assert (tmp_path / "kf-sigma-noise.png").stat().st_size > 1000
    json.dumps(res)  # JSON-able
    md = write_markdown({res["name"]: res}, tmp_path / "results.md")
    assert "wind VAF" in md.read_text()


def test_register_adds_the_subcommand():
    parser = argparse.ArgumentParser(prog="hawt")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["experiment", "kf-wind-mimo-nonoise", "--seeds", "2", "--json"])
    assert (
        args.name == "kf-wind-mimo-nonoise"
        and args.seeds == 2
        and args.json
        and callable(args.func)
    )
    args = parser.parse_args(["experiment", "all"])
    assert args.name == "all"
    with pytest.raises(SystemExit):
        parser.parse_args(["experiment", "no-such-experiment"])
    assert "imm-delay-04-noise" in EXPERIMENTS
