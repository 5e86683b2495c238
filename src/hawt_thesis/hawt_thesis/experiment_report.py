"""The thesis experiments' figures (one PNG per experiment, first seed) and results page
(``docs/results.md``): one table per experiment, thesis numbers beside ours."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hawt_analysis.figures import pyplot

from hawt_thesis.experiment_catalog import Experiment
from hawt_thesis.experiment_run import IDENTIFY_TOL

METRIC_LABELS = {
    "wind_vaf": "wind VAF [%]",
    "sigma_vaf": "sigma VAF [%]",
    "samples_to_0p8": "samples until sigma_hat < 0.8",
    "samples_to_identify": f"samples until abs(sigma_hat - 2/3) <= {IDENTIFY_TOL}",
    "dsigma_argmin_k": "k of min d sigma_hat/dt (6.16)",
    "dsigma_min": "min d sigma_hat/dt [1/s]",
    "estimate_late": "mean estimate, k > 600",
    "mu_true_late": "mean mu(true mode), k > 600",
    "mu_true_min_late": "min mu(true mode), k > 600",
    "mu_fault_early": "mean mu(faulty modes), k < 400",
    "alarm_s": "first ERROR alarm [s]",
    "sigma_bias_early": "mean sigma_hat - sigma, w <= k < 500",
    "sigma_bias_late": "mean sigma_hat - sigma, k > 600",
    "sigma_std_late": "std of sigma_hat - sigma, k > 600",
    "sigma_upper_bound_share": "share of sigma_hat on the upper bound (1.2)",
}


# -- figure ------------------------------------------------------------------------------------
def _lower_panel(ax: Any, exp: Experiment, tr: dict[str, Any]) -> None:
    """Delay bank: the mode probabilities; gain fault: sigma and sigma_hat; else the wind error."""
    k = tr["k"]
    if tr["mu"] is not None and tr["key"] == "pitch_delay":
        for j, nm in enumerate(tr["names"]):
            ax.plot(k, tr["mu"][:, j], lw=0.9, label=rf"$\mu$ {nm}")
        ax.set_ylabel("mode probability")
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(f"true delay {tr['truth'][-1]:g} s", fontsize=8)
    elif tr["key"] == "pitch_gain" and exp.gain_fault:
        ax.plot(k, tr["truth"], color="0.3", lw=0.9, label=r"true $\sigma$")
        ax.plot(k, tr["estimate"], color="C1", lw=0.9, label=r"$\hat\sigma$")
        if tr["mu"] is not None:
            mu1 = rf"$\mu$ {tr['names'][1]}"
            ax.plot(k, tr["mu"][:, 1], color="C2", lw=0.7, alpha=0.7, label=mu1)
        ax.set_ylabel("pitch gain")
    else:
        ax.plot(k, tr["wind_hat"] - tr["wind"], color="C3", lw=0.8, label=r"$\hat v_w - v_w$")
        ax.set_ylabel("error [m/s]")


def plot(exp: Experiment, tr: dict[str, Any], out: Path, seed: int) -> Path:
    """``out/<name>.png``: the wind and its estimate above, the fault estimate below."""
    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    k = tr["k"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 4.4), sharex=True)
    a1.plot(k, tr["wind"], color="0.3", lw=0.9, label="true $v_w$")
    a1.plot(k, tr["wind_hat"], color="C0", lw=0.8, ls="--", label=r"$\hat v_w$")
    a1.set_ylabel("wind [m/s]")
    a1.legend(loc="upper right", fontsize=7, ncol=2)
    _lower_panel(a2, exp, tr)
    a2.legend(loc="best", fontsize=7)
    a2.set_xlabel("sample k (Ts = 0.1 s)")
    fig.suptitle(f"{exp.name} (seed {seed})", fontsize=9)
    fig.tight_layout()
    path = out / f"{exp.name}.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


# -- tables ------------------------------------------------------------------------------------
def fmt(v: Any, digits: int = 2) -> str:
    """A metric as text: '-' for None, integers plain, small numbers in e-notation."""
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if isinstance(v, int) or float(v).is_integer() and abs(v) >= 10:
        return f"{v:g}"
    return f"{v:.{digits}f}" if abs(v) >= 0.01 or v == 0 else f"{v:.2e}"


def ours(s: dict[str, Any], n_label: str = "") -> str:
    """The summary of a metric over the seeds: mean ± std [min, max] (n)."""
    spread = f"[{fmt(s['min'])}, {fmt(s['max'])}]"
    return f"{fmt(s['mean'])} ± {fmt(s['std'])} {spread} ({n_label}{s['n']})"


def label(key: str) -> str:
    """The metric's label in the tables."""
    return METRIC_LABELS.get(key, key.replace("mu_late[", "mean mu(").replace("]", "), k > 600"))


def markdown_table(res: dict[str, Any]) -> str:
    """The table of one experiment's result: thesis, ours over the seeds, ours of the first."""
    thesis = res["thesis"]
    mu_late_text = thesis.get("mu_late")
    lines = [
        "| metric | thesis | ours: mean ± std [min, max] (n seeds) | "
        f"ours, seed {res['seeds'][0]} |",
        "|---|---|---|---|",
    ]
    first = res["per_seed"][0]
    for key, s in res["summary"].items():
        th = thesis.get(key)
        if th is None and key.startswith("mu_late[") and mu_late_text:
            th, mu_late_text = mu_late_text, None
        never = "never" if key == "alarm_s" else "-"
        mine = never if s["n"] == 0 else ours(s)
        one = fmt(first.get(key)) if first.get(key) is not None else never
        lines.append(f"| {label(key)} | {fmt(th)} | {mine} | {one} |")
    return "\n".join(lines)


def _section(name: str, res: dict[str, Any], path: Path, notes: dict[str, str] | None) -> str:
    variant = ", our variant" if res["variant"] else ""
    parts = [
        f"\n## `{name}` (section {res['section']}{variant})\n",
        f"{res['title']}. {res['samples']} samples, "
        f"seeds {res['seeds'][0]}..{res['seeds'][-1]}.\n\n",
        f"Overrides: `{' '.join(res['overrides'])}`\n\n",
        markdown_table(res) + "\n",
    ]
    if res.get("figure"):
        fig = Path(res["figure"])
        try:
            rel = fig.resolve().relative_to(path.resolve().parent)
        except ValueError:
            rel = fig
        parts.append(f"\n![{name}]({rel.as_posix()})\n")
    if notes and name in notes:
        parts.append(f"\n{notes[name]}\n")
    return "".join(parts)


def write_markdown(
    results: dict[str, dict[str, Any]],
    path: str | Path,
    intro: str | None = None,
    notes: dict[str, str] | None = None,
) -> Path:
    """The results page: one table per experiment, thesis numbers beside ours."""
    path = Path(path)
    parts = [intro or "# Thesis experiments reproduced\n"]
    parts += [_section(name, res, path, notes) for name, res in results.items()]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(parts))
    return path


def print_text(res: dict[str, Any]) -> None:
    """One experiment's result as text on stdout."""
    print(f"{res['name']} (section {res['section']}): {res['title']}")
    print(f"  {res['samples']} samples, seeds {res['seeds']}")
    for key, s in res["summary"].items():
        mine = "-" if s["n"] == 0 else ours(s, "n=")
        th = fmt(res["thesis"].get(key))
        print(f"  {METRIC_LABELS.get(key, key):44s} ours {mine:40s} thesis {th}")
    if res.get("figure"):
        print(f"  figure: {res['figure']}")


# -- labels of figure 5.2 and figures 4.3-4.9 (hawt_thesis.thesis_figures) --------------------
METRIC_LABELS.update(
    {
        "verdict_inverse_controller": "fraction of seeds whose model is nearer -1/C_d than G0",
        "distance_plant": "relative FR distance to G0, 0.3-3 rad/s",
        "distance_inverse_controller": "relative FR distance to -1/C_d, 0.3-3 rad/s",
        "vaf_validation": "VAF on validation data [%]",
        "order": "model order (numerical rank; requested 5)",
        "sigma_low": "lowest stable sigma",
        "sigma_high": "highest stable sigma",
        "delay_margin_s": "delay margin at sigma = 1 (Pade) [s]",
        "lowfreq_gain_ratio_sigma_2_3": "gain dV_w -> dOmega_r at 0.1 rad/s, sigma 2/3 : 1",
        "lowfreq_gain_ratio_sigma_1_3": "gain dV_w -> dOmega_r at 0.1 rad/s, sigma 1/3 : 1",
        "gain_ratio_delay_0_4_at_1rad": "gain dV_w -> dOmega_r at 1 rad/s, delay 0.4 : 0.2 s",
        "gain_ratio_delay_0_4_at_8rad": "gain dV_w -> dOmega_r at 8 rad/s, delay 0.4 : 0.2 s",
    }
)
