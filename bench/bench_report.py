"""docs/benchmarks.md from bench/results/*.json: one table, with the machine it ran on."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


ROWS = [
    ("sim", "offline_steps_per_s", "offline closed loop", "steps/s", None),
    ("plant", "core_linear_realtime_factor", "linear plant alone", "x real time", None),
    ("plant", "core_nonlinear_realtime_factor", "nonlinear plant alone", "x real time", ">= 50"),
    ("plant", "loop_nonlinear_realtime_factor", "offline loop, nonlinear", "x real time", None),
    (
        "sim",
        "ros_processes_steps_per_s",
        "ROS graph, one process per node, fast",
        "steps/s",
        ">= 500",
    ),
    ("sim", "ros_in_process_steps_per_s", "ROS graph, one process, fast", "steps/s", ">= 500"),
    ("sim", "recorder_processes_messages_per_s", "recorder (processes)", "messages/s", None),
    (
        "live",
        "graph_fast/loop_steps_per_s",
        "all nodes + recorder, fast (processes)",
        "steps/s",
        None,
    ),
    (
        "live",
        "latency_realtime/fdi~1kf~1pitch_gain/p50_ms",
        "latency rotor speed -> KF output, p50",
        "ms",
        None,
    ),
    (
        "live",
        "latency_realtime/fdi~1kf~1pitch_gain/p99_ms",
        "latency rotor speed (through the control loop) -> KF output, p99",
        "ms",
        "< 10",
    ),
    (
        "live",
        "latency_realtime/fdi~1imm~1gain~1mode_probabilities/p99_ms",
        "latency rotor speed -> IMM gain output, p99",
        "ms",
        "< 10",
    ),
    (
        "live",
        "latency_realtime/fdi~1imm~1delay~1mode_probabilities/p99_ms",
        "latency rotor speed -> IMM delay output, p99",
        "ms",
        "< 10",
    ),
    (
        "live",
        "latency_realtime_events/fdi~1kf~1pitch_gain/p99_ms",
        "same, HAWT_EXECUTOR=events: rotor speed -> KF output, p99",
        "ms",
        "< 10",
    ),
    (
        "live",
        "latency_realtime_events/fdi~1imm~1gain~1mode_probabilities/p99_ms",
        "same, HAWT_EXECUTOR=events: -> IMM gain output, p99",
        "ms",
        "< 10",
    ),
    (
        "live",
        "latency_realtime_events/fdi~1imm~1delay~1mode_probabilities/p99_ms",
        "same, HAWT_EXECUTOR=events: -> IMM delay output, p99",
        "ms",
        "< 10",
    ),
    (
        "live",
        "latency_realtime/fdi~1kf~1pitch_gain (from tower_acceleration)/p99_ms",
        "latency last measurement of the sample -> KF output, p99",
        "ms",
        "< 10",
    ),
    (
        "live",
        "latency_realtime/fdi~1imm~1gain~1mode_probabilities (from tower_acceleration)/p99_ms",
        "latency last measurement of the sample -> IMM gain output, p99",
        "ms",
        "< 10",
    ),
    ("bag", "bag_write_msgs_per_s", "bag writer (bag.py)", "messages/s", None),
    (
        "bag",
        "mcap_library_write_msgs_per_s",
        "mcap library writer, same messages",
        "messages/s",
        None,
    ),
    ("bag", "bag_read_msgs_per_s", "bag reader (bag.py)", "messages/s", None),
    (
        "bag",
        "mcap_library_read_msgs_per_s",
        "mcap library reader, same messages",
        "messages/s",
        None,
    ),
    ("bag", "cdr_encode_joint_state_per_s", "JointState encode, cdr.py", "messages/s", None),
    (
        "bag",
        "rosbags_serialize_joint_state_per_s",
        "JointState encode, rosbags",
        "messages/s",
        None,
    ),
    ("kf", "filter/us_per_step_ours", "KF step, ours", "µs", "<= 4"),
    ("kf", "filter/us_per_step_filterpy", "KF step, filterpy, same model", "µs", None),
    ("kf", "filter/speedup", "KF speed-up vs filterpy", "×", ">= 5"),
    ("kf", "replay_samples_per_s", "KF replay bag -> bag", "samples/s", ">= 20000"),
    ("kf", "filter/start_cold_first_step_s", "KF first step, empty numba cache", "s", None),
    ("kf", "filter/start_cached_first_step_s", "KF first step, numba cache filled", "s", None),
    ("imm", "imm/2_modes/ours_us_per_step", "IMM step, 2 modes, ours", "µs", "<= 20"),
    ("imm", "imm/3_modes/ours_us_per_step", "IMM step, 3 modes, ours", "µs", None),
    ("imm", "imm/2_modes/speedup", "IMM speed-up vs filterpy, 2 modes", "×", ">= 3"),
    ("imm", "imm/3_modes/speedup", "IMM speed-up vs filterpy, 3 modes", "×", ">= 3"),
    ("imm", "imm/numba_cold_start_s", "IMM start to 2nd sample, empty numba cache", "s", None),
    ("imm", "imm/numba_cached_start_s", "IMM start to 2nd sample, cache filled", "s", None),
    ("imm", "replay_samples_per_s", "IMM gain replay bag -> bag", "samples/s", ">= 10000"),
    (
        "imm",
        "delay_replay_samples_per_s",
        "IMM delay replay bag -> bag (2 modes)",
        "samples/s",
        ">= 10000",
    ),
    # the SLS estimator (6.4), python bench/bench_sls.py
    ("sls", "samples_per_s", "SLS estimator, w = 30, standard noise", "samples/s", ">= 500"),
    ("sls", "samples_per_s_noise_free", "SLS estimator, w = 30, no noise", "samples/s", ">= 500"),
    ("sls", "evaluations_per_sample", "SLS J(sigma) evaluations per sample, noise", "-", None),
    ("sls", "us_per_evaluation", "SLS one J(sigma), w Kalman steps", "µs", None),
    ("sls", "dense_ms_per_evaluation", "SLS one J(sigma) by dense QR (jnsig.m)", "ms", None),
    ("sls", "replay_samples_per_s", "SLS replay bag -> bag (10 min bag)", "samples/s", ">= 500"),
    ("sls", "load_average_1min", "SLS bench: 1-min load average before, after", "-", None),
    # the diagnosis (issue 21), python bench/bench_diagnosis.py
    ("diagnosis", "replay_samples_per_s", "diagnosis replay bag -> bag (1 h bag, 5 inputs)",
     "samples/s", ">= 5000"),  # fmt: skip
    ("diagnosis", "core_samples_per_s", "diagnosis core alone (its KF inside)", "samples/s", None),
    ("diagnosis", "kf_replay_samples_per_s", "KF replay of the same bag, same process",
     "samples/s", None),  # fmt: skip
    # -- the OPC UA SCADA bridge (bench_scada): turbines' FDI topics at 10 Hz, one bridge
    *[
        row
        for n in (10, 30, 100)
        for row in (
            (
                "scada",
                f"turbines_{n}/latency_p50_ms",
                f"SCADA, {n} turbines: ROS alarm -> OPC UA, p50",
                "ms",
                None,
            ),
            (
                "scada",
                f"turbines_{n}/latency_p99_ms",
                f"SCADA, {n} turbines: ROS alarm -> OPC UA, p99",
                "ms",
                "<= 100",
            ),
            (
                "scada",
                f"turbines_{n}/level_changes_measured",
                f"SCADA, {n} turbines: level changes that reached the client",
                "-",
                None,
            ),
            (
                "scada",
                f"turbines_{n}/level_changes_published",
                f"SCADA, {n} turbines: level changes published",
                "-",
                None,
            ),
            (
                "scada",
                f"turbines_{n}/bridge_cpu_percent_of_one_core",
                f"SCADA, {n} turbines: bridge CPU",
                "% of a core",
                None,
            ),
            (
                "scada",
                f"turbines_{n}/bridge_rss_mib",
                f"SCADA, {n} turbines: bridge memory (RSS)",
                "MiB",
                None,
            ),
            (
                "scada",
                f"turbines_{n}/load_average_1min",
                f"SCADA, {n} turbines: 1-min load average before, after",
                "-",
                None,
            ),
        )
    ],
]


def write_report(
    results: Path = REPO / "bench" / "results", out: Path = REPO / "docs" / "benchmarks.md"
) -> Path:
    """``out``: the table of :data:`ROWS` from the JSON files in ``results``."""
    data = {p.stem: json.loads(p.read_text()) for p in sorted(results.glob("*.json"))}
    machine = next((d["machine"] for d in data.values() if "machine" in d), {})
    lines = [
        "# Benchmarks",
        "",
        "Written by `make bench` (`hawt bench all`) from `bench/results/*.json`. "
        "Shared, noisy machine:",
        "compare figures of one run as ratios; absolute numbers move by tens of percent "
        "between runs.",
        "",
        f"Machine: {machine.get('cpus', '?')} CPUs, {machine.get('machine', '?')}, "
        f"Python {machine.get('python', '?')}, run {machine.get('date', '?')}.",
        "",
        "| figure | value | unit | target | file |",
        "|---|---|---|---|---|",
    ]
    for name, path, label, unit, target in ROWS:
        v = _get_slash(data.get(name, {}), path)
        txt = "not measured" if v is None else (f"{v:,.1f}" if isinstance(v, float) else str(v))
        lines.append(f"| {label} | {txt} | {unit} | {target or ''} | {name}.json |")
    lines += farm_section(data.get("farm"))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    return out


def farm_section(farm: dict[str, Any] | None) -> list[str]:
    """The farm benchmark's trials (``hawt bench farm``) and its profile, as Markdown lines."""
    if not farm:
        return []
    lines = [
        "",
        "## Farm in real time (`hawt bench farm`, bench/results/farm.json)",
        "",
        f"Largest farm in real time (10 Hz, 0 missed steps, p99 measurement -> alarm "
        f"<= {farm['target_p99_ms']:.0f} ms; KF, gain and delay IMM, recorder): "
        f"**{farm['max_realtime_turbines']}** turbines (target {farm['target_turbines']}).",
        "",
        "| layout (+executor) | turbines | real time | missed steps | alarm p50 / p99 [ms] "
        "| loop CPU per turbine [% of a core] | memory per turbine [MiB] | load average |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for layout, res in farm["layouts"].items():
        for t in res["trials"]:
            p50, p99 = t.get("alarm_latency_p50_ms"), t.get("alarm_latency_p99_ms")
            lat = "-" if p99 is None else f"{p50:.1f} / {p99:.1f}"
            share = t.get("cpu_share_per_turbine")
            cpu = "-" if share is None else f"{100 * share:.1f}"
            lines.append(
                f"| {layout} | {t['turbines']} | {'yes' if t['realtime'] else 'no'} "
                f"| {t['missed_steps']} | {lat} | {cpu} "
                f"| {t['rss_mib_per_turbine']:.0f} | {t['load_average'][0]:.1f} |"
            )
    prof = farm.get("profile")
    if prof and "busy_s" in prof:
        trial = prof["trial"]
        lines += [
            "",
            f"Where the time goes: the shared layout at {trial['turbines']} turbines, CPU of the "
            "loop per process kind [% of a core]: "
            + ", ".join(f"{k} {v:.0f}" for k, v in trial["loop_cpu_percent_per_kind"].items())
            + f". The shared KF process (cProfile, {prof['busy_s']:.1f} s busy): estimator core "
            f"{100 * prof['estimator_core_share']:.0f} %, rclpy publish "
            f"{100 * prof['rclpy_publish_share']:.0f} %, rclpy take "
            f"{100 * prof['rclpy_take_share']:.0f} %, executor and the rest "
            f"{100 * prof['executor_and_other_share']:.0f} %. The estimator core is a few "
            "per cent of its process, so stepping the turbines' filters together (vectorised) "
            "could save no more than that: the time goes to rclpy, its executor's wait-set "
            "rebuild on every wake-up above all, and to the per-message publish and take, "
            "in every process of the chain (plant, controller, injector, plant, estimators).",
        ]
    return lines


def _get_slash(d: dict[str, Any], path: str) -> Any:
    """Like _get, for keys that contain '/', written as '~1' (JSON-pointer style)."""
    for key in path.split("/"):
        key = key.replace("~1", "/")
        if not isinstance(d, dict) or key not in d:
            return None
        d = d[key]
    return d
