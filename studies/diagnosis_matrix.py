"""The diagnosis's isolation matrix over the envelope (issue 21, item 6).

Every fault kind of :mod:`diagnosis_study` at every envelope point below (seeds x 400 s, the
fault at 150 s), and fault-free hours per point: the first ERROR's fault type and delay, and
how many fault-free runs had any ERROR (a diagnosis latches, so a run has at most one) or WARN.
The estimators know the plant's actuator (as ``hawt fit-actuator`` gives it) and nothing else.

python studies/diagnosis_matrix.py [--seeds 3] [--hours 10] [--jobs 2] --out FILE.jsonl
python studies/diagnosis_matrix.py --report FILE.jsonl   # docs/evaluation/diagnosis.md + figure
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from diagnosis_study import CASES, DYNAMICS, T_FAULT

REPO = Path(__file__).resolve().parents[1]
DURATION = 400.0
NONLINEAR = ["plant.model=nonlinear", "controller.pitch_min=0.0",
             "estimator_model.schedule=operating_point"]  # fmt: skip
POINTS: dict[str, tuple[str, list[str]]] = {  # name -> (plant actuator, overrides)
    "default": ("pade", []),
    "ti_0.05": ("pade", ["wind.turbulence_intensity=0.05"]),
    "ti_0.25": ("pade", ["wind.turbulence_intensity=0.25"]),
    "noise_x2": ("pade", ["noise.scale=2.0"]),
    "eog_5min": ("pade", ["wind.eog_period=300.0"]),
    "mean_12.5": ("pade", ["wind.mean=12.5"]),
    "mean_18": ("pade", ["wind.mean=18.0"]),
    "mean_22": ("pade", ["wind.mean=22.0"]),
    "transport": ("transport", []),
    "second_order": ("second_order", []),
    "nonlinear_16": ("pade", [*NONLINEAR, "wind.mean=16.0"]),
    "nonlinear_transport_18": ("transport", [*NONLINEAR, "wind.mean=18.0"]),
}
LABELS = ("none", "pitch_gain", "pitch_delay", "pitch_dynamics", "rotor_speed_sensor",
          "generator_speed_sensor", "pitch_sensor", "accelerometer")  # fmt: skip


def _cases(actuator: str) -> dict[str, tuple[str, list[str]]]:
    cases = {k: v for k, v in CASES.items() if k != "fault_free"}
    return {**cases, **DYNAMICS} if actuator == "second_order" else cases


def _overrides(point: str, case_over: list[str], seed: int, duration: float) -> list[str]:
    actuator, over = POINTS[point]
    o = [f"duration={duration}", f"seed={seed}", "faults.gain.kind=none",
         f"actuator.model={actuator}", f"estimator_model.actuator={actuator}", *over]  # fmt: skip
    o += case_over + [f"{x.split('.kind=')[0]}.start={T_FAULT}" for x in case_over
                      if ".kind=" in x]  # fmt: skip
    return o


def run_one(job: tuple[str, str, str, list[str], int, float]) -> dict[str, Any]:
    """One run: the first ERROR (type, time) and the WARN types."""
    from hawt_common.config import load_scenario
    from hawt_common.errors import HawtError
    from hawt_controller.closed_loop import simulate
    from hawt_fdi_common.run import make_estimator, run_estimator
    from hawt_fdi_diag.topics import FAULT_TYPES

    point, case, truth, case_over, seed, duration = job
    np.seterr(all="ignore")
    cfg = load_scenario(None, _overrides(point, case_over, seed, duration))
    try:
        run = simulate(cfg)
    except HawtError as exc:  # the plant left its rotor table: a turbine would have tripped
        return {"point": point, "case": case, "truth": truth, "seed": seed,
                "duration": duration, "skipped": str(exc)[:200]}  # fmt: skip
    t0 = time.perf_counter()
    out = run_estimator(make_estimator("diagnosis", cfg), run)
    wall = time.perf_counter() - t0
    level, code, t = out.level, out.column("fault").astype(int), out.time
    err = np.flatnonzero(level == 2)
    first = int(err[0]) if len(err) else None
    diagnosed = FAULT_TYPES[code[first]] if first is not None else "none"
    warn = level == 1
    return {
        "point": point, "case": case, "truth": truth, "seed": seed, "duration": duration,
        "diagnosed": diagnosed,
        "at": None if first is None else round(float(t[first]), 1),
        "delay": None if first is None or truth == "none" else round(t[first] - T_FAULT, 2),
        "warns": sorted({FAULT_TYPES[c] for c in code[warn]}),
        "warn_s": round(float(warn.sum()) * cfg["sample_time"], 1),
        "samples_per_s": round(len(t) / wall),
    }  # fmt: skip


def jobs(seeds: int, hours: float) -> list[tuple[str, str, str, list[str], int, float]]:
    """Every run: each point's faults x seeds, then its fault-free hours (one-hour runs)."""
    out = []
    for point, (actuator, _) in POINTS.items():
        for case, (truth, over) in _cases(actuator).items():
            out += [(point, case, truth, over, 100 + s, DURATION) for s in range(seeds)]
        out += [(point, "fault_free", "none", [], 1000 + s, 3600.0) for s in range(int(hours))]
    return out


def report(path: Path, out_md: Path, out_png: Path) -> None:
    """docs/evaluation/diagnosis.md: the confusion matrix, the delays, the fault-free runs."""
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    skipped = [r for r in rows if "skipped" in r]
    rows = [r for r in rows if "skipped" not in r]
    faulty = [r for r in rows if r["case"] != "fault_free"]
    free = [r for r in rows if r["case"] == "fault_free"]
    matrix: dict[str, Counter] = defaultdict(Counter)
    for r in faulty:
        matrix[r["truth"]][r["diagnosed"]] += 1
    truths = [t for t in LABELS if t in matrix]
    lines = ["# The diagnosis's isolation matrix over the envelope (issue 21, item 6)", "",
             f"`python studies/diagnosis_matrix.py`: {len(faulty)} fault runs ({len(POINTS)} "
             f"envelope points x the fault kinds x seeds, {DURATION:.0f} s, the fault at "
             f"{T_FAULT:.0f} s) and {sum(r['duration'] for r in free) / 3600:.0f} fault-free "
             "hours. The estimators know the plant's actuator (what `hawt fit-actuator` gives) "
             "and nothing else. Row: the true fault; column: the first ERROR's fault type "
             "(`none`: no ERROR within the run).", "",
             "| true \\ diagnosed | " + " | ".join(LABELS) + " | right |",
             "|---|" + "---|" * (len(LABELS) + 1)]  # fmt: skip
    for t in truths:
        n = sum(matrix[t].values())
        cells = [str(matrix[t][d]) if matrix[t][d] else "" for d in LABELS]
        lines.append(f"| {t} | " + " | ".join(cells) + f" | {matrix[t][t] / n:.0%} of {n} |")
    actuator = {"pitch_gain", "pitch_delay", "pitch_dynamics"}
    gd = matrix["pitch_gain"]["pitch_delay"] + matrix["pitch_delay"]["pitch_gain"]
    sa = sum(c for t in truths for d, c in matrix[t].items()
             if d != "none" and t != "none" and (t in actuator) != (d in actuator))  # fmt: skip
    lines += ["", f"Gain <-> delay confusions: {gd}. Sensor <-> actuator confusions: {sa}.", "",
              "## Detection delay per fault kind (right diagnoses only)", "",
              "| fault kind | runs | right | median [s] | max [s] |", "|---|---|---|---|---|"]
    by_case: dict[str, list[dict]] = defaultdict(list)
    for r in faulty:
        by_case[r["case"]].append(r)
    for case, rs in by_case.items():
        d = [r["delay"] for r in rs if r["diagnosed"] == r["truth"] and r["delay"] is not None]
        med = f"{np.median(d):.1f}" if d else "-"
        mx = f"{max(d):.1f}" if d else "-"
        lines.append(f"| {case} | {len(rs)} | {len(d)} | {med} | {mx} |")
    lines += _per_point(faulty, free)
    misses = [r for r in faulty if r["diagnosed"] != r["truth"]]
    lines += ["", "## Every run not diagnosed as itself", "",
              "| point | case | seed | diagnosed | at [s] |", "|---|---|---|---|---|"]
    lines += [f"| {r['point']} | {r['case']} | {r['seed']} | {r['diagnosed']} | {r['at']} |"
              for r in misses]  # fmt: skip
    lines += ["", f"Runs skipped because the simulated plant left its rotor table (a turbine "
              f"would have tripped): {len(skipped)}"]
    lines += [f"- {r['point']} {r['case']} seed {r['seed']}: {r['skipped'][:120]}"
              for r in skipped]  # fmt: skip
    lines += ["", f"![confusion matrix and delays]({out_png.name})", ""]
    out_md.write_text("\n".join(lines))
    _figure(matrix, truths, by_case, out_png)


def _per_point(faulty: list[dict], free: list[dict]) -> list[str]:
    """The report's table of each envelope point: fault runs right, fault-free hours."""
    lines = ["", "## Per envelope point", "",
              "| point | fault runs right | fault-free h | runs with a false ERROR | WARN s/h |",
              "|---|---|---|---|---|"]  # fmt: skip
    for point in POINTS:
        f = [r for r in faulty if r["point"] == point]
        g = [r for r in free if r["point"] == point]
        h = sum(r["duration"] for r in g) / 3600
        wrong = sum(r["diagnosed"] != "none" for r in g)
        ok = sum(r["diagnosed"] == r["truth"] for r in f)
        warn = sum(r["warn_s"] for r in g) / h if h else float("nan")
        lines.append(f"| {point} | {ok}/{len(f)} | {h:.0f} | {wrong} | {warn:.1f} |")
    return lines


def _figure(matrix: dict, truths: list[str], by_case: dict, out_png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 5), gridspec_kw={"width_ratios": [1.1, 1]})
    m = np.array([[matrix[t][d] / max(1, sum(matrix[t].values())) for d in LABELS]
                  for t in truths])  # fmt: skip
    a.imshow(m, cmap="Blues", vmin=0, vmax=1)
    a.set_xticks(range(len(LABELS)), LABELS, rotation=60, ha="right", fontsize=8)
    a.set_yticks(range(len(truths)), truths, fontsize=8)
    for i in range(len(truths)):
        for j in range(len(LABELS)):
            if m[i, j] > 0:
                a.text(j, i, f"{m[i, j]:.0%}", ha="center", va="center", fontsize=7,
                       color="white" if m[i, j] > 0.5 else "black")  # fmt: skip
    a.set_xlabel("diagnosed (first ERROR)")
    a.set_ylabel("true fault")
    a.set_title("isolation over the envelope")
    names = list(by_case)
    data = [[r["delay"] for r in by_case[c] if r["diagnosed"] == r["truth"] and r["delay"]
             is not None] or [np.nan] for c in names]  # fmt: skip
    b.boxplot(data, orientation="horizontal")
    b.set_yticks(range(1, len(names) + 1), names, fontsize=8)
    b.set_xscale("symlog", linthresh=1.0)
    b.set_xlim(left=0.0)
    b.set_xlabel("detection delay [s] (right diagnoses)")
    b.set_title("delay per fault kind")
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def main(argv: list[str] | None = None) -> int:
    """Run the matrix (JSON lines to --out), or write the report of one (--report)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--hours", type=float, default=10.0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", type=Path)
    p.add_argument("--report", type=Path)
    a = p.parse_args(argv)
    if a.report:
        ev = REPO / "docs" / "evaluation"
        report(a.report, ev / "diagnosis.md", ev / "diagnosis.png")
        return 0
    done = set()
    if a.out.exists():  # resume: the runs already in the file are not run again
        done = {(r["point"], r["case"], r["seed"]) for r in map(json.loads, a.out.open())}
    todo = [j for j in jobs(a.seeds, a.hours) if (j[0], j[1], j[4]) not in done]
    with a.out.open("a") as f, ProcessPoolExecutor(a.jobs) as pool:
        for row in pool.map(run_one, todo, chunksize=1):
            f.write(json.dumps(row) + "\n")
            f.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
