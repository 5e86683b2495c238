"""Figure 5.2 (closed-loop identification, 5.3) and figures 4.3-4.9 (closed-loop analysis,
chapter 4) as thesis experiments: results of the shape of
:func:`hawt_thesis.experiment_run.run_experiment`, so that
:func:`hawt_thesis.experiment_report.write_markdown` renders them beside the thesis.

The experiments are :data:`hawt_thesis.experiment_catalog.FIGURE_EXPERIMENTS`.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from hawt_thesis.experiment_catalog import FIGURE_EXPERIMENTS
from hawt_thesis.experiment_run import summary


def _identify_seed(seed: int, overrides: tuple[str, ...], out: Path | None) -> dict[str, Any]:
    from hawt_analysis.identify import identify_arrays
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    cfg = load_scenario(None, list(overrides), seed)
    run = simulate(cfg)
    res = identify_arrays(run["pitch_command"], run["rotor_speed"], cfg, 5)
    if out is not None:
        from hawt_analysis.identify_report import figures

        figures(res, out)
    keys = ("distance_plant", "distance_inverse_controller", "vaf_validation", "order")
    inverse = 1.0 if res["verdict"] == "inverse_controller" else 0.0
    return {"verdict_inverse_controller": inverse, **{k: res[k] for k in keys},
            "samples": len(run["time"])}  # fmt: skip


def _gain(parts: Any, sigma: float, delay: float, w: float) -> float:
    from hawt_analysis.closed_loop_analysis import closed_loop, frequency_response

    return float(abs(frequency_response(closed_loop(parts, sigma, delay), np.array([w]))[0, 0]))


def _analyze(out: Path | None) -> dict[str, Any]:
    from hawt_analysis.closed_loop_analysis import analyze, loop_parts
    from hawt_common.config import load_scenario

    cfg = load_scenario(None, [], 1)
    res = analyze(cfg, out)
    parts = loop_parts(cfg)
    g1 = _gain(parts, 1.0, 0.2, 0.1)
    low, high = res["sigma_stable_range"]
    return {
        "sigma_low": low,
        "sigma_high": high,
        "delay_margin_s": res["delay_margin_s"],
        "lowfreq_gain_ratio_sigma_2_3": _gain(parts, 2 / 3, 0.2, 0.1) / g1,
        "lowfreq_gain_ratio_sigma_1_3": _gain(parts, 1 / 3, 0.2, 0.1) / g1,
        "gain_ratio_delay_0_4_at_1rad": _gain(parts, 1.0, 0.4, 1.0) / _gain(parts, 1.0, 0.2, 1.0),
        "gain_ratio_delay_0_4_at_8rad": _gain(parts, 1.0, 0.4, 8.0) / _gain(parts, 1.0, 0.2, 8.0),
    }


def run_figure_experiment(
    name: str, seeds: int = 5, out: str | Path | None = None
) -> dict[str, Any]:
    """Figure 5.2 over seeds 1..``seeds`` or figures 4.3-4.9 (deterministic: one 'seed')."""
    exp = FIGURE_EXPERIMENTS[name]
    out_dir = Path(out) if out is not None else None
    if exp.estimator == "identify":
        seed_list = list(range(1, seeds + 1))
        fig_dir = out_dir / "identify" if out_dir is not None else None
        per_seed = [
            _identify_seed(s, exp.overrides, fig_dir if s == 1 else None) for s in seed_list
        ]
        figure = None
        if out_dir is not None and fig_dir is not None:
            figure = out_dir / "fig5_2.png"
            shutil.copyfile(fig_dir / "identify_impulse.png", figure)
            shutil.copyfile(fig_dir / "identify_bode.png", out_dir / "fig5_2_bode.png")
            shutil.rmtree(fig_dir)
        samples = per_seed[0].pop("samples")
        for m in per_seed[1:]:
            m.pop("samples")
    else:
        seed_list, per_seed = [1], [_analyze(out_dir)]
        figure = out_dir / "fig4_3.png" if out_dir is not None else None
        samples = 0
    summ = summary(per_seed)
    return {
        "name": name,
        "section": exp.section,
        "title": exp.title,
        "estimator": exp.estimator,
        "variant": False,
        "overrides": list(exp.overrides),
        "samples": samples,
        "seeds": seed_list,
        "per_seed": per_seed,
        "summary": summ,
        "thesis": dict(exp.thesis),
        "figure": None if figure is None else str(figure),
    }
