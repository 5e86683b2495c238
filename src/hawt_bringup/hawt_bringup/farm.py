"""Launching a farm: N turbine graphs in namespaces /wt01 ... /wtNN on one domain and one clock.

Each turbine is the graph of :mod:`hawt_bringup.launch` (plant, controller, fault injector,
estimators) with its own validated scenario (:func:`hawt_bringup.farm_config.turbine_scenarios`: its
seed and ``farm.overrides``), each node in its own supervised process. No plant publishes
/clock: the clock master :mod:`hawt_bringup.farm_clock` does, and the plants step in lockstep on
it. One recorder writes the farm's bag, or one recorder per turbine writes ``DIR/wtNN``
(``farm.bag_per_turbine``, ``hawt launch --bag-per-turbine``; each holds its turbine's topics,
/clock, and the /diagnostics whose hardware_id is that turbine). The run ends when the clock
master has run the scenario's duration; loss of the clock master or of a plant ends it with
:class:`~hawt_bringup.launch.LaunchError`.
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hawt_common.config import n_steps
from hawt_fdi_common.registry import kinds

from hawt_bringup.farm_config import resolve_clock_start, turbine_scenarios
from hawt_bringup.launch import (
    LaunchError,
    LaunchResult,
    NodeSpec,
    _close_bag,
    child_environment,
    expected_subscribers,
    graph_specs,
    recorded_topics,
    sync_names,
    write_scenario,
)
from hawt_common import topics as T

if TYPE_CHECKING:
    from hawt_common.stop_signals import StopFlag

    from hawt_bringup.supervisor import Supervisor

CLOCK_MASTER = "farm_clock"


def turbine_expected(
    specs: list[NodeSpec], cfg: dict[str, Any], recorders: int, record: bool
) -> list[str]:
    """'topic=count' of one turbine's nodes: as for one turbine, plus the clock master's
    subscription to the tower accelerations and every recorder's to /diagnostics."""
    out = []
    for item in expected_subscribers(specs, record, cfg):
        name, _, count = item.rpartition("=")
        c = int(count)
        if name == T.TOWER_ACCELERATION.name:
            c += 1  # the clock master sees the step completed
        elif name == T.DIAGNOSTICS.name and record:
            c = recorders
        out.append(f"{name}={c}")
    return out


def _recorder_args(bag: Path, topics: list[tuple[str, str, str]], hardware_id: str) -> list[str]:
    args = ["--bag", str(bag), "--resume", "--no-qos-events"]
    args += ["--topic", *[f"{n}:{t}:{q}" for n, t, q in topics]]
    return [*args, "--diagnostics-of", hardware_id] if hardware_id else args


def _spawn_recorders(
    cfg: dict[str, Any], turbines: list[dict[str, Any]], bag: Path | None, sup: Supervisor
) -> int:
    """Start the farm's recorder, or one per turbine (``farm.bag_per_turbine``); their count."""
    from hawt_common.runtime import READY_LINE

    from hawt_bringup.supervisor import RestartPolicy

    if bag is None:
        return 0
    policy = RestartPolicy.from_config(cfg["supervision"])
    if cfg["farm"]["bag_per_turbine"]:
        bag.mkdir(parents=True)
        for tcfg in turbines:
            name = tcfg["namespace"].strip("/")
            args = _recorder_args(bag / name, recorded_topics(tcfg), name)
            sup.start(f"{name}/recorder", "hawt_bringup.recorder_node", args, policy, READY_LINE)
        return len(turbines)
    topics: dict[str, tuple[str, str, str]] = {}
    for tcfg in turbines:
        topics.update({t[0]: t for t in recorded_topics(tcfg)})
    args = _recorder_args(bag, list(topics.values()), "")
    sup.start("recorder", "hawt_bringup.recorder_node", args, policy, READY_LINE)
    return 1


def _spawn_farm(
    cfg: dict[str, Any],
    turbines: list[dict[str, Any]],
    bag: Path | None,
    tmp: str,
    sup: Supervisor,
) -> list[str]:
    """Start the recorder(s), every turbine's nodes, and the clock master last; returns the
    names of the processes whose end ends the run (clock master and plants)."""
    from hawt_common.scenario_node import ros_args

    from hawt_bringup.supervisor import RestartPolicy

    policy = RestartPolicy.from_config(cfg["supervision"])
    no_restart = RestartPolicy.from_config(cfg["supervision"], restart="no")
    recorders = _spawn_recorders(cfg, turbines, bag, sup)
    layout = cfg["farm"]["layout"]
    mains, sync = [CLOCK_MASTER], []
    shared: dict[str, tuple[NodeSpec, list[str], list[str], list[str]]] = {}
    for tcfg in turbines:
        ns, name = tcfg["namespace"], tcfg["namespace"].strip("/")
        os.makedirs(os.path.join(tmp, name))
        scenario = write_scenario(tcfg, os.path.join(tmp, name))
        specs = [s for s in graph_specs(tcfg) if s.name != "scada_bridge"]  # one, below
        expected = turbine_expected(specs, tcfg, recorders, bag is not None)
        plant = NodeSpec("plant", "hawt_plant_sim.plant_node", "", ())
        stats = os.path.join(tmp, name, "plant_stats.json")
        for spec in [*specs, plant]:
            if is_shared(layout, spec):  # started below, one process for every turbine
                _, spaces, scenarios, stats_files = shared.setdefault(spec.name, (spec, [], [], []))
                spaces.append(ns)
                scenarios.append(scenario)
                stats_files.append(stats)
            elif spec is plant:
                params = {"expected_subscribers": expected, "stats_file": stats}
                sup.start(
                    f"{name}/plant",
                    plant.module,
                    ros_args(scenario, ns, {**params, "follow_clock": "true"}),
                    no_restart,
                )
            else:
                extra = {**spec.extra, "expected_subscribers": expected}
                args = [*ros_args(scenario, ns, extra), "-r", f"__node:={spec.name}"]
                sup.start(f"{name}/{spec.name}", spec.module, args, policy)
        mains += [] if is_shared(layout, plant) else [f"{name}/plant"]
        sync += [T.resolve(ns, s) for s in sync_names(tcfg)]
    mains += _spawn_shared(shared, expected, sup, policy, no_restart)
    _spawn_master(cfg, turbines, tmp, sup, sync, len(mains) - 1 + recorders)
    return mains


def _spawn_shared(
    shared: dict[str, tuple[NodeSpec, list[str], list[str], list[str]]],
    expected: list[str],
    sup: Supervisor,
    policy: Any,
    no_restart: Any,
) -> list[str]:
    """Start each node shared by every turbine (``farm.layout``); the shared plant's name, if
    the plant is one of them."""
    from hawt_common.scenario_node import ros_args

    mains = []
    for spec, spaces, scenarios, stats_files in shared.values():
        extra = {**spec.extra, "expected_subscribers": expected, "namespaces": spaces}
        extra["scenarios"] = scenarios
        if spec.name == "plant":
            extra.update(follow_clock="true", stats_files=stats_files)
        args = [*ros_args(scenarios[0], None, extra), "-r", f"__node:={spec.name}"]
        sup.start(
            f"farm/{spec.name}", spec.module, args, no_restart if spec.name == "plant" else policy
        )
        mains += ["farm/plant"] if spec.name == "plant" else []
    return mains


def _spawn_master(
    cfg: dict[str, Any],
    turbines: list[dict[str, Any]],
    tmp: str,
    sup: Supervisor,
    sync: list[str],
    clock_readers: int,
) -> None:
    """Start the farm's one SCADA bridge (``--scada``) and the clock master, last."""
    from hawt_common.scenario_node import ros_args

    from hawt_bringup.launch import scada_specs
    from hawt_bringup.supervisor import RestartPolicy

    master = {
        "turbines": [t["namespace"] for t in turbines],
        "sync_topics": sync or [""],
        # every plant node follows /clock: one per turbine, or the shared one
        "expected_subscribers": [f"{T.CLOCK.name}={clock_readers}"],
        "stats_file": os.path.join(tmp, "clock_stats.json"),
    }
    scenario = write_scenario(turbines[0], tmp)
    policy = RestartPolicy.from_config(cfg["supervision"])
    for spec in scada_specs(cfg):  # one OPC UA bridge (one endpoint), discovering every turbine
        sup.start(spec.name, spec.module, [*ros_args(scenario, "/"), "-r", f"__node:={spec.name}"],
                  policy)  # fmt: skip
    no_restart = RestartPolicy.from_config(cfg["supervision"], restart="no")
    sup.start(CLOCK_MASTER, "hawt_bringup.farm_clock", ros_args(scenario, "/", master), no_restart)


def is_shared(layout: str, spec: NodeSpec) -> bool:
    """Whether ``spec``'s turbine node runs in one process serving every turbine
    (``farm.layout``): ``shared_fdi`` shares the estimators, ``shared`` every turbine node (the
    farm's one SCADA bridge is not a turbine node: :func:`_spawn_farm` starts it apart)."""
    return layout == "shared" or (layout == "shared_fdi" and spec.stage == 2)


class _FarmPause:
    """Pauses the clock master (SIGSTOP: /clock stops, so every plant stops) while a recorder is
    down, and resumes it once the restarted recorder is ready (or after ``limit_s``)."""

    def __init__(self, sup: Supervisor, limit_s: float = 15.0) -> None:
        self.sup = sup
        self.limit_s = limit_s
        self.paused_at: float | None = None

    def update(self) -> None:
        """Pause or resume the clock master by the state of the recorders."""
        recs = [c for n, c in self.sup.children.items() if n.endswith("recorder")]
        master = self.sup.children[CLOCK_MASTER]
        if not recs or not master.alive:
            return
        if self.paused_at is None and not all(r.alive for r in recs):
            master.proc.send_signal(signal.SIGSTOP)
            self.paused_at = time.monotonic()
        elif self.paused_at is not None and (
            all(r.alive and r.ready for r in recs)
            or time.monotonic() - self.paused_at > self.limit_s
        ):
            self.resume()

    def resume(self) -> None:
        """Resume a paused clock master (idempotent)."""
        master = self.sup.children.get(CLOCK_MASTER)
        if self.paused_at is not None and master is not None and master.alive:
            master.proc.send_signal(signal.SIGCONT)
        self.paused_at = None


def _wait_farm(
    sup: Supervisor, mains: list[str], flag: StopFlag, t0: float, timeout_s: float
) -> bool:
    """Supervise until the clock master and every plant finished (True: interrupted);
    LaunchError if one of them fails, a node exceeds its restart policy, or on timeout."""
    from hawt_bringup.supervisor import SupervisionError

    guard = _FarmPause(sup)
    try:
        while any(sup.children[m].alive for m in mains):
            if flag:
                guard.resume()
                sup.stop(mains)
                return True
            try:
                sup.poll()
            except SupervisionError as exc:
                raise LaunchError(str(exc)) from None
            for m in mains:
                code = sup.children[m].proc.poll()
                if code not in (0, None):
                    raise LaunchError(
                        f"{m} exited with code {code}; the farm's run ended and its graph was "
                        f"stopped: {sup.children[m].output()}"
                    )
            guard.update()
            if time.monotonic() - t0 > timeout_s:
                raise LaunchError(f"farm did not finish within {timeout_s:.0f} s")
            time.sleep(0.02)
    finally:
        guard.resume()
    return False


def _stop_farm(sup: Supervisor, mains: list[str], timeout: float) -> None:
    """Stop in data-flow order: clock, plants and loop nodes; estimators; recorders."""
    names = list(sup.children)
    recorders = [n for n in names if n.endswith("recorder")]
    nodes = {k.node_name for k in kinds()}
    estimators = [n for n in names if n.rpartition("/")[2] in nodes]
    loop = [n for n in names if n not in recorders and n not in estimators]
    for stage in (mains + [n for n in loop if n not in mains], estimators, recorders):
        sup.stop(stage, timeout)


def launch_farm(
    cfg: dict[str, Any],
    *,
    record: str | Path | None = None,
    timeout_s: float | None = None,
    quiet: bool = True,
) -> LaunchResult:
    """Run the farm of the scenario ``cfg`` (``farm.turbines`` > 1) and return when it is done;
    ``steps``: the clock's, ``missed``: summed over the plants."""
    from hawt_common.stop_signals import catch_stop_signals

    from hawt_bringup.preflight import preflight
    from hawt_bringup.supervisor import Supervisor

    cfg = resolve_clock_start(cfg)
    turbines = turbine_scenarios(cfg)
    for tcfg in turbines:
        preflight(tcfg)  # before anything is created
    bag = Path(record) if record is not None else None
    if bag is not None and bag.exists():
        raise LaunchError(f"record: bag directory {str(bag)!r} already exists; expected a new path")
    if bag is not None:
        bag.parent.mkdir(parents=True, exist_ok=True)
    steps = n_steps(cfg)
    if timeout_s is None:
        per_step = cfg["sample_time"] * 1.5 if cfg["pacing"] == "realtime" else 0.05 * len(turbines)
        timeout_s = 120.0 + 10.0 * len(turbines) + steps * per_step
    sup = Supervisor(child_environment(cfg), quiet=quiet)
    flag, restore_signals = catch_stop_signals()
    t0 = time.monotonic()
    interrupted = False
    mains: list[str] = [CLOCK_MASTER]
    with tempfile.TemporaryDirectory(prefix="hawt-farm-") as tmp:
        try:
            mains = _spawn_farm(cfg, turbines, bag, tmp, sup)
            interrupted = _wait_farm(sup, mains, flag, t0, timeout_s)
        finally:
            _stop_farm(sup, mains, cfg["supervision"]["stop_timeout"])
            if bag is not None and cfg["farm"]["bag_per_turbine"]:
                for tcfg in turbines:
                    name = tcfg["namespace"].strip("/")
                    _close_bag_named(sup, f"{name}/recorder", bag / name)
            else:
                _close_bag(sup, bag)
            restore_signals()
        return _farm_result(sup, tmp, turbines, t0, bag, interrupted)


def _farm_result(
    sup: Supervisor,
    tmp: str,
    turbines: list[dict[str, Any]],
    t0: float,
    bag: Path | None,
    interrupted: bool,
) -> LaunchResult:
    """The farm's result from the clock master's and the plants' stats files."""
    stats = _read_json(os.path.join(tmp, "clock_stats.json"))
    missed = 0
    for tcfg in turbines:
        plant = _read_json(os.path.join(tmp, tcfg["namespace"].strip("/"), "plant_stats.json"))
        missed += int(plant.get("missed", 0))
    report = {
        n: [dict(r, at=r["at"] - t0) for r in rows] for n, rows in sup.restart_report().items()
    }
    return LaunchResult(
        int(stats.get("steps", -1)),
        time.monotonic() - t0,
        bag,
        sup.returncodes(),
        interrupted,
        float(stats.get("loop_wall_s", 0.0)),
        missed,
        report,
    )


def _read_json(path: str) -> dict[str, Any]:
    if not os.path.exists(path):
        return {}
    with open(path) as fh:
        return json.load(fh)


def _close_bag_named(sup: Supervisor, name: str, bag: Path) -> None:
    """Close one turbine's bag if its recorder did not (killed and not restarted)."""
    rec = sup.children.get(name)
    if rec is None or rec.proc is None or rec.proc.returncode == 0:
        return
    from hawt_bag.recover import recover_bag

    if any(bag.glob("*.mcap")):
        recover_bag(bag)
