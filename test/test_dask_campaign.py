"""`hawt evaluate --scheduler`: a campaign on a real Dask cluster (a scheduler and two workers,
subprocesses on this host) gives the local run's results.json cell for cell, also when a worker
is SIGKILLed mid-campaign; an unreachable scheduler is one line, quickly; without --scheduler
nothing imports dask."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml

from hawt_analysis import evaluate

REPO = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).parent / "dask"  # the venv's: its workers import the project
# 6 jobs of 600 s simulated, about 1 s of CPU each on this machine (a job of a few tens of
# seconds takes 0.1 s): long enough to kill a worker in the middle of one, short for the suite
CAMPAIGN = {
    "name": "dask_small",
    "base": str(REPO / "ros2_ws" / "config" / "default.yaml"),
    "seeds": 2,
    "defaults": {"duration": 600.0},
    "scenarios": {
        "fault_free": {
            "overrides": ["faults.gain.kind=none", "faults.delay.kind=none"],
            "estimators": ["kf", "imm_gain", "imm_delay"],
        },
        "gain_abrupt": {
            "overrides": ["faults.gain.kind=abrupt", "faults.gain.value=0.6666666666666666",
                          "faults.gain.start=100.0", "faults.delay.kind=none"],
            "estimators": ["kf", "imm_gain"],
        },
        "delay_abrupt": {
            "overrides": ["faults.gain.kind=none", "faults.delay.kind=abrupt",
                          "faults.delay.value=0.4", "faults.delay.start=100.0"],
            "estimators": ["imm_delay"],
        },
    },
    "sweep": {"kf": {"thresholds": [0.7, 0.8], "holds": [0.0, 0.5]}},
    "targets": [{"estimator": "kf", "scenario": "gain_abrupt", "metric": "missed", "op": "<=",
                 "value": 0}],
}  # fmt: skip
TIMINGS = ("wall_time_s", "cpu_time_s", "jobs", "scheduler")  # meta that differs by design


def _campaign(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "campaign.yaml"
    path.write_text(yaml.safe_dump({**CAMPAIGN, **changes}))
    return path


def _kill_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)  # the process and its children (a worker's nanny and worker)
    except ProcessLookupError:
        pass


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two one-thread workers on 127.0.0.1 -> (address, worker processes); all
    of them (and their process groups) are killed at teardown."""
    from distributed import Client

    sched_file, log = tmp_path / "scheduler.json", (tmp_path / "cluster.log").open("w")
    procs: list[subprocess.Popen] = []

    def start(*args: str) -> subprocess.Popen:
        procs.append(subprocess.Popen([str(DASK), *args], stdout=log, stderr=subprocess.STDOUT,
                                      start_new_session=True))  # fmt: skip
        return procs[-1]

    try:
        sched = start("scheduler", "--host", "127.0.0.1", "--port", "0",
                      "--scheduler-file", str(sched_file), "--no-dashboard")  # fmt: skip
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert sched.poll() is None and time.monotonic() < deadline, "no scheduler"
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        one = ("--nworkers", "1", "--nthreads", "1", "--no-dashboard")  # one process, one thread
        workers = [
            start("worker", "--scheduler-file", str(sched_file), *one, "--name", f"w{i}")
            for i in range(2)
        ]
        with Client(address, timeout=30, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for p in reversed(procs):
            _kill_group(p, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
            _kill_group(p, signal.SIGKILL)  # whatever is left of the group
            p.wait(timeout=10)
        log.close()


def _kill_a_busy_worker(address: str, workers: list[subprocess.Popen], campaign) -> list[str]:
    """SIGKILL the process group of the first worker seen executing a job -> its tasks' keys."""
    from distributed import Client

    def executing(dask_worker) -> tuple[int, list[str]]:  # noqa: ANN001 (runs on the worker)
        return os.getpid(), [str(ts.key) for ts in dask_worker.state.executing]

    with Client(address, timeout=30, set_as_default=False) as client:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not campaign.done():
            busy = [(pid, keys) for pid, keys in client.run(executing).values() if keys]
            if busy:
                pid, keys = busy[0]
                (proc,) = [p for p in workers if os.getpgid(pid) == p.pid]
                time.sleep(0.3)  # well into the job
                assert not campaign.done()
                _kill_group(proc, signal.SIGKILL)
                proc.wait(timeout=10)
                return keys
            time.sleep(0.05)
    raise AssertionError(f"expected a worker executing a job first, found {campaign.exception()}")


def _figures(path: Path) -> dict:
    doc = json.loads(path.read_text())
    for k in TIMINGS:
        doc["meta"].pop(k, None)
    for run in doc["runs"]:
        run.pop("elapsed_s")
    return doc


@pytest.mark.slow
def test_a_worker_killed_mid_campaign_loses_no_job_and_results_equal_the_local_run(
    cluster, tmp_path
):
    from hawt_common.config import ConfigError

    from hawt_analysis import cluster as dask_cluster

    address, workers = cluster
    path = _campaign(tmp_path)
    jobs = evaluate.plan(evaluate.load_campaign(path))
    assert len(jobs) == 6
    t0 = time.monotonic()
    evaluate.evaluate(path, tmp_path / "local", jobs=1, progress=False, figures=False)
    t_local = time.monotonic() - t0
    t0 = time.monotonic()
    with ThreadPoolExecutor(1) as pool:
        campaign = pool.submit(evaluate.evaluate, path, tmp_path / "dask", progress=False,
                               figures=False, scheduler=address)  # fmt: skip
        killed_keys = _kill_a_busy_worker(address, workers, campaign)
        doc = campaign.result(timeout=120)
    t_dask = time.monotonic() - t0
    print(f"local jobs=1: {t_local:.1f} s, 2 workers (one killed): {t_dask:.1f} s")
    assert killed_keys and any(w.poll() is not None for w in workers)  # one is gone
    # the killed worker was running one of the campaign's jobs; every job has its result
    assert set(killed_keys) <= {dask_cluster.job_key(j) for j in jobs}
    ids = sorted((r["scenario"], r["variant"], r["seed"]) for r in doc["runs"])
    assert ids == sorted((j["scenario"], j["variant"], j["seed"]) for j in jobs)
    assert doc["meta"]["scheduler"] == address
    local = _figures(tmp_path / "local" / "results.json")
    # cell for cell: summary, sweep, targets, false alarms and every run's metrics
    assert _figures(tmp_path / "dask" / "results.json") == local
    # a job's user error is raised as in a local run, not retried (on the surviving worker)
    bad = {**jobs[0], "overrides": ["noise.nope=1"]}
    with pytest.raises(ConfigError, match="nope"):
        list(dask_cluster.run_on_cluster(address, [bad]))


def test_an_unreachable_scheduler_is_one_line_naming_it(tmp_path, capsys, monkeypatch):
    from hawt_bringup.cli import main

    from hawt_analysis import cluster

    assert cluster.CONNECT_TIMEOUT_S == 10.0
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)  # the suite's time
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = _campaign(tmp_path, defaults={"duration": 10.0}, seeds=1)
    for address in (f"tcp://127.0.0.1:{port}", "tcp//nowhere"):
        t0 = time.monotonic()
        with pytest.raises(cluster.ClusterError, match="cannot reach"):
            cluster.connect(address)
        assert time.monotonic() - t0 < 1.0 + 3.0  # the timeout, not the default's 10 s
        rc = main(["evaluate", str(path), "--out", str(tmp_path), "--scheduler", address])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1, err
        assert err[0].startswith(f"hawt evaluate: cannot reach the Dask scheduler at {address!r}")
    assert not (tmp_path / "results.json").exists()
    print(err[0])


def test_job_keys_are_deterministic_and_unique(tmp_path):
    from hawt_analysis.cluster import job_key

    path = _campaign(tmp_path)
    keys = [job_key(j) for j in evaluate.plan(evaluate.load_campaign(path))]
    assert len(set(keys)) == len(keys) == 6
    assert keys == [job_key(j) for j in evaluate.plan(evaluate.load_campaign(path))]
    other = _campaign(tmp_path, warmup=1.0)  # another campaign: other keys, never its results
    assert not set(keys) & {job_key(j) for j in evaluate.plan(evaluate.load_campaign(other))}


def test_without_a_scheduler_nothing_imports_dask(tmp_path):
    scenarios = {"fault_free": CAMPAIGN["scenarios"]["fault_free"]}
    path = _campaign(tmp_path, scenarios=scenarios, defaults={"duration": 10.0}, targets=[])
    code = textwrap.dedent(f"""
        import sys
        from hawt_analysis import report_campaign
        from hawt_bringup.cli import main
        report_campaign.write_campaign_report = lambda *args: None  # the figures: not the point
        assert main(["evaluate", {str(path)!r}, "--out", {str(tmp_path)!r}, "--jobs", "2",
                     "--quiet"]) == 0  # two jobs on the local pool
        found = sorted(m for m in sys.modules if m.partition(".")[0] in ("dask", "distributed"))
        assert not found, found
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert len(json.loads((tmp_path / "results.json").read_text())["runs"]) == 2
