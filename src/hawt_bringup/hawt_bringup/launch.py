"""Launching the node graph of one turbine: plant, controller, fault injector, estimators, recorder.

Each node runs in its own process by default (``python -m <module> --ros-args ...``), or all in
one process on one executor (``in_process=True``). Every process gets the same fully validated
scenario, written to a temporary YAML file, so overrides and seeds cannot diverge between nodes.
The run ends when the plant has simulated the scenario's duration, or on Ctrl-C/SIGTERM; nodes
are then stopped in data-flow order (controller and injector, estimators, recorder last), each
draining what it already received, so the bag is complete and indexed.

Processes are supervised (:mod:`hawt_bringup.supervisor`): they die with the launcher (kill -9
included), their output is drained continuously, and the controller, injector, estimators and
recorder are restarted on failure by the scenario's ``supervision`` policy (a restarted
recorder continues into the next file of the bag; the plant is paused while it is down). Loss
of the plant, the clock master, ends the run: the graph is stopped, the bag closed, and
:class:`LaunchError` names the plant's exit code. The nodes run on the scenario's
``ros.domain_id`` with localhost-only discovery by default (:func:`child_environment`).
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml
from hawt_common.config import n_steps
from hawt_common.errors import HawtError

from hawt_common import topics as T

if TYPE_CHECKING:  # rclpy and the nodes are imported only when a graph is launched
    from hawt_common.stop_signals import StopFlag
    from hawt_plant_sim.plant_node import PlantNode
    from rclpy.context import Context
    from rclpy.executors import Executor
    from rclpy.node import Node

    from hawt_bringup.supervisor import Supervisor


class LaunchError(HawtError, RuntimeError):
    """The graph could not be started or did not finish."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: how to start it (process or in-process) and what it subscribes to."""

    name: str
    module: str  # python -m module
    factory: str  # "module:Class" for in-process
    subscribes: tuple[T.Topic, ...]
    extra: dict[str, Any] = field(default_factory=dict)
    stage: int = 1  # shutdown order: 1 loop nodes, 2 estimators, 3 recorder
    executable: str = ""  # the console script of the node's package (ros2 launch, ros2 run)

    @property
    def package(self) -> str:
        """The ROS package of the node: its module's top-level package."""
        return self.module.partition(".")[0]


@dataclass
class LaunchResult:
    """Outcome of a launch: steps simulated, wall times [s], bag, exit codes, missed steps."""

    steps: int
    wall_s: float
    bag: Path | None
    returncodes: dict[str, int]
    interrupted: bool = False
    loop_wall_s: float = (
        0.0  # wall time of the stepping loop alone (start-up and shutdown excluded)
    )
    missed: int = 0
    # per restarted node: [{code, at (s after the start), respawn_s}] (hawt_bringup.supervisor)
    restarts: dict[str, list[dict[str, float]]] = field(default_factory=dict)

    @property
    def loop_steps_per_s(self) -> float:
        """Throughput of the stepping loop [steps/s] (0 when not measured)."""
        return self.steps / self.loop_wall_s if self.loop_wall_s > 0 else 0.0


def estimator_specs(cfg: dict[str, Any]) -> list[NodeSpec]:
    """The nodes of the estimator kinds the scenario enables (:mod:`hawt_fdi_common.registry`)."""
    from hawt_fdi_common.registry import enabled_kinds

    meas = (T.ROTOR_SPEED, T.TOWER_ACCELERATION, T.PITCH_COMMAND)
    return [
        NodeSpec(k.node_name, k.module, k.node, meas, dict(k.parameters), 2, k.executable)
        for k in enabled_kinds(cfg)
    ]


def graph_specs(cfg: dict[str, Any]) -> list[NodeSpec]:
    """The nodes launched besides the plant: controller, fault injector, enabled estimators."""
    return [
        NodeSpec(
            "controller",
            "hawt_controller.controller_node",
            "hawt_controller.controller_node:ControllerNode",
            (T.ROTOR_SPEED,),
            executable="controller",
        ),
        NodeSpec(
            "fault_injector",
            "hawt_controller.fault_injector_node",
            "hawt_controller.fault_injector_node:FaultInjectorNode",
            (T.PITCH_COMMAND,),
            executable="fault_injector",
        ),
        *estimator_specs(cfg),
        *scada_specs(cfg),
    ]


# -- hawt launch --scada: the OPC UA SCADA bridge (hawt_scada) beside the graph -----------------
def scada_specs(cfg: dict[str, Any]) -> list[NodeSpec]:
    """The SCADA bridge when ``scada.enabled``; it subscribes to no input the plant waits for."""
    if not cfg.get("scada", {}).get("enabled"):
        return []
    return [NodeSpec("scada_bridge", "hawt_scada.node", "hawt_scada.node:ScadaBridgeNode", (),
                     stage=2, executable="scada_bridge")]  # fmt: skip


# -- hawt launch --foxglove: the live view (hawt_bringup.foxglove_view) beside the graph --------
def foxglove_specs(port: int | None) -> list[NodeSpec]:
    """The Foxglove live view on 127.0.0.1:``port`` (None: none); like the SCADA bridge it
    subscribes to no input the plant waits for. LaunchError if the port is taken."""
    if port is None:
        return []
    import socket

    with socket.socket() as s:  # as the view binds it (SO_REUSEADDR): in use, not TIME_WAIT
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except (OSError, OverflowError) as exc:
            why = getattr(exc, "strerror", None) or str(exc)
            raise LaunchError(
                f"--foxglove-port {port}: expected a free port on 127.0.0.1, found {why}"
            ) from None
    view = "hawt_bringup.foxglove_view"
    return [NodeSpec("foxglove_view", view, f"{view}:FoxgloveViewNode", (), {"port": port}, 2)]


def scada_recorded_topics(cfg: dict[str, Any]) -> list[tuple[str, str, str]]:
    """The operators' acknowledgements (``fdi/<path>/acknowledge``) beside each alarm topic."""
    from hawt_bringup.graph_topics import output_topics

    if not cfg.get("scada", {}).get("enabled"):
        return []
    ns = cfg["namespace"]
    acks = [t.name[: -len("alarm")] + "acknowledge" for t in output_topics(cfg)
            if t.name.endswith("/alarm")]  # fmt: skip
    return [(T.resolve(ns, a), "diagnostic_msgs/msg/DiagnosticStatus", "state") for a in acks]


def recorded_topics(cfg: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(absolute name, type, qos class) of every topic of the graph."""
    from hawt_bringup.graph_topics import output_topics

    ns = cfg["namespace"]
    out = [(T.resolve(ns, t), t.type, t.qos) for t in T.SIM_TOPICS]
    out += [(T.resolve(ns, t), t.type, t.qos) for t in output_topics(cfg)]
    out += scada_recorded_topics(cfg)
    return out


def expected_subscribers(
    specs: list[NodeSpec], record: bool, cfg: dict[str, Any] | None = None
) -> list[str]:
    """'topic=count' for every topic: how many subscriptions each publisher must match first."""
    counts: dict[str, int] = {T.PITCH_APPLIED.name: 1}  # the plant
    if cfg is not None:
        from hawt_bringup.graph_topics import sync_topics

        for t in sync_topics(cfg):
            counts[t.name] = counts.get(t.name, 0) + 1  # the plant waits for these in fast pacing
    for spec in specs:
        for t in spec.subscribes:
            counts[t.name] = counts.get(t.name, 0) + 1
    if record:
        from hawt_bringup.graph_topics import output_topics

        for t in [*T.SIM_TOPICS, *(output_topics(cfg) if cfg else [])]:
            counts[t.name] = counts.get(t.name, 0) + 1
    return [f"{name}={c}" for name, c in sorted(counts.items())]


def sync_names(cfg: dict[str, Any]) -> list[str]:
    """Names of the estimator output topics the plant waits for before advancing (fast pacing)."""
    from hawt_bringup.graph_topics import sync_topics

    return [t.name for t in sync_topics(cfg)]


def write_scenario(cfg: dict[str, Any], directory: str) -> str:
    """Write the resolved scenario to ``directory``/scenario.yaml and return its path."""
    path = os.path.join(directory, "scenario.yaml")
    with open(path, "w") as fh:
        yaml.safe_dump(cfg, fh, sort_keys=False)
    return path


def launch(
    cfg: dict[str, Any],
    *,
    record: str | Path | None = None,
    in_process: bool = False,
    timeout_s: float | None = None,
    quiet: bool = True,
    foxglove: int | None = None,
) -> LaunchResult:
    """Run the graph for the scenario ``cfg`` (validated) and return when it is done (a farm,
    ``farm.turbines`` > 1: :func:`hawt_bringup.farm.launch_farm`); ``foxglove``: the port of
    the live view to start with it (:func:`foxglove_specs`, one turbine only)."""
    from hawt_bringup.farm_config import resolve_clock_start
    from hawt_bringup.preflight import preflight

    if cfg["farm"]["turbines"] > 1:
        if foxglove is not None:  # (hawt_bringup.farm starts no view yet: hawt view beside it)
            raise LaunchError("--foxglove: expected one turbine, found a farm (run hawt view)")
        if in_process:
            raise LaunchError("--in-process: a farm (farm.turbines > 1) runs a process per node")
        from hawt_bringup.farm import launch_farm

        return launch_farm(cfg, record=record, timeout_s=timeout_s, quiet=quiet)
    cfg = resolve_clock_start(cfg)  # clock.start: now -> one date for every node
    preflight(cfg)  # before anything is created
    specs = graph_specs(cfg) + foxglove_specs(foxglove)
    bag = Path(record) if record is not None else None
    if bag is not None and bag.exists():
        raise LaunchError(f"record: bag directory {str(bag)!r} already exists; expected a new path")
    if bag is not None:
        bag.parent.mkdir(parents=True, exist_ok=True)
    expected = expected_subscribers(specs, bag is not None, cfg)
    steps = n_steps(cfg)
    if timeout_s is None:
        timeout_s = 120.0 + (
            steps * cfg["sample_time"] * 1.5 if cfg["pacing"] == "realtime" else steps * 0.05
        )
    if in_process:
        return _launch_in_process(cfg, specs, bag, expected, timeout_s)
    return _launch_processes(cfg, specs, bag, expected, timeout_s, quiet)


def _add_graph_nodes(
    cfg: dict[str, Any], specs: list[NodeSpec], expected: list[str], ctx: Context, nodes: list[Node]
) -> PlantNode:
    """Create the nodes of ``specs`` and then the plant in ``ctx``, appending each to ``nodes``
    (so that the caller shuts down those already made if one fails); return the plant."""
    from hawt_fdi_common.registry import resolve
    from hawt_plant_sim.plant_node import PlantNode
    from rclpy.parameter import Parameter

    ns = cfg["namespace"]
    for spec in specs:
        overrides = [Parameter(k, value=v) for k, v in spec.extra.items()] + [
            Parameter("expected_subscribers", value=expected)
        ]
        nodes.append(
            resolve(spec.factory)(cfg, context=ctx, namespace=ns, parameter_overrides=overrides)
        )
    plant = PlantNode(
        cfg,
        context=ctx,
        namespace=ns,
        parameter_overrides=[
            Parameter("expected_subscribers", value=expected),
            Parameter("sync_topics", value=sync_names(cfg) or [""]),
        ],
    )
    nodes.append(plant)
    return plant


def _spin_until_done(
    executor: Executor, plant: PlantNode, flag: StopFlag, t0: float, timeout_s: float
) -> None:
    """Spin until the plant is done or ``flag`` is set; LaunchError after ``timeout_s`` [s]."""
    while not flag and not plant.done:
        executor.spin_once(timeout_sec=0.1)
        if time.monotonic() - t0 > timeout_s:
            raise LaunchError(
                f"graph did not finish within {timeout_s:.0f} s (plant at step {plant.k})"
            )


def _launch_in_process(
    cfg: dict[str, Any],
    specs: list[NodeSpec],
    bag: Path | None,
    expected: list[str],
    timeout_s: float,
) -> LaunchResult:
    """Run every node (and the recorder) in this process on one executor."""
    from hawt_common.runtime import (
        StopFlag,
        drain,
        init_context,
        install_signal_handlers,
        shutdown,
        wait_acked,
    )
    from rclpy.executors import SingleThreadedExecutor

    flag = StopFlag()
    install_signal_handlers(flag)
    os.environ.update(child_environment(cfg))  # this process is the graph: same discovery
    ctx = init_context()
    # one executor for every node: the SingleThreadedExecutor (see runtime.make_executor)
    executor = SingleThreadedExecutor(context=ctx)
    nodes: list[Node] = []
    recorder = None
    t0 = time.monotonic()
    try:
        if bag is not None:
            from hawt_bringup.recorder_node import Recorder

            recorder = Recorder(recorded_topics(cfg), str(bag), context=ctx)
            nodes.append(recorder)
        plant = _add_graph_nodes(cfg, specs, expected, ctx, nodes)
        for n in nodes:
            executor.add_node(n)
        from hawt_common.node_base import DuplicateNamespaceError

        try:
            _spin_until_done(executor, plant, flag, t0, timeout_s)
        except DuplicateNamespaceError as exc:  # another graph on the domain: one line
            raise LaunchError(f"refused to start: {exc}") from None
        drain(executor)
        wait_acked(nodes)
        drain(executor)
        st = plant.loop_stats()
        return LaunchResult(
            plant.k, time.monotonic() - t0, bag, {}, bool(flag), st["loop_wall_s"], st["missed"]
        )
    finally:
        if recorder is not None:
            recorder.close()
        shutdown(executor, nodes, ctx)


def child_environment(cfg: dict[str, Any], base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of the nodes: ``ROS_DOMAIN_ID`` from the scenario's ``ros.domain_id``
    (else the environment's), ``ROS_AUTOMATIC_DISCOVERY_RANGE`` from ``ros.discovery_range``
    (localhost by default) unless the environment sets it."""
    env = dict(os.environ if base is None else base)
    ros = cfg["ros"]
    if ros["domain_id"] is not None:
        env["ROS_DOMAIN_ID"] = str(ros["domain_id"])
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", ros["discovery_range"].upper())
    return env


def _spawn_graph(
    cfg: dict[str, Any],
    specs: list[NodeSpec],
    bag: Path | None,
    expected: list[str],
    files: tuple[str, str],
    sup: Supervisor,
) -> None:
    """Start the recorder, the nodes of ``specs`` and the plant last, each in its own supervised
    process; ``files``: the scenario file they read and the plant's stats file. The recorder
    restarts into the next file of the bag (``--resume``); the plant is never restarted."""
    from hawt_common.runtime import READY_LINE
    from hawt_common.scenario_node import ros_args

    from hawt_bringup.supervisor import RestartPolicy

    scenario, stats_file = files
    ns = cfg["namespace"]
    policy = RestartPolicy.from_config(cfg["supervision"])
    if bag is not None:
        topic_args = [f"{n}:{t}:{q}" for n, t, q in recorded_topics(cfg)]
        args = ["--bag", str(bag), "--resume", "--topic", *topic_args]
        sup.start("recorder", "hawt_bringup.recorder_node", args, policy, ready_marker=READY_LINE)
    for spec in specs:
        args = ros_args(scenario, ns, extra={**spec.extra, "expected_subscribers": expected})
        sup.start(spec.name, spec.module, [*args, "-r", f"__node:={spec.name}"], policy)
    plant_params = {
        "expected_subscribers": expected,
        "stats_file": stats_file,
        "sync_topics": sync_names(cfg) or [""],
    }
    sup.start(
        "plant",
        "hawt_plant_sim.plant_node",
        ros_args(scenario, ns, plant_params),
        RestartPolicy.from_config(cfg["supervision"], restart="no"),
    )


class _PauseGuard:
    """Pauses the plant (SIGSTOP: the clock stops, nothing more is published) while the
    recorder is down, and resumes it (SIGCONT) once the restarted recorder announced that its
    subscriptions matched (or after ``limit_s``): a restarted recorder loses only the messages
    in flight. (A restarted estimator needs no pause: in fast pacing the plant waits for its
    outputs anyway.)"""

    def __init__(self, sup: Supervisor, limit_s: float = 15.0) -> None:
        self.sup = sup
        self.limit_s = limit_s
        self.paused_at: float | None = None
        self.pauses = 0

    def update(self) -> None:
        """Pause or resume the plant by the state of the recorder."""
        rec, plant = self.sup.children.get("recorder"), self.sup.children["plant"]
        if rec is None or not plant.alive:
            return
        if self.paused_at is None and not rec.alive:
            plant.proc.send_signal(signal.SIGSTOP)
            self.paused_at, self.pauses = time.monotonic(), self.pauses + 1
        elif self.paused_at is not None and (
            (rec.alive and rec.ready) or time.monotonic() - self.paused_at > self.limit_s
        ):
            self.resume()

    def resume(self) -> None:
        """Resume a paused plant (idempotent)."""
        plant = self.sup.children.get("plant")
        if self.paused_at is not None and plant is not None and plant.alive:
            plant.proc.send_signal(signal.SIGCONT)
        self.paused_at = None


def _wait_plant(sup: Supervisor, flag: StopFlag, t0: float, timeout_s: float) -> bool:
    """Supervise until the plant process finishes; on a stop request (``flag``) interrupt it and
    return True. Other nodes are restarted by their policy (the plant is paused while the
    recorder restarts); LaunchError if one exceeds it, if the plant fails (the run then ends:
    the caller stops the graph and the bag is closed), or on timeout."""
    from hawt_bringup.supervisor import SupervisionError

    plant = sup.children["plant"]
    guard = _PauseGuard(sup)
    try:
        while plant.alive:
            if flag:
                guard.resume()
                sup.stop(["plant"])
                return True
            try:
                sup.poll()
            except SupervisionError as exc:
                raise LaunchError(str(exc)) from None
            guard.update()
            if time.monotonic() - t0 > timeout_s:
                raise LaunchError(f"graph did not finish within {timeout_s:.0f} s")
            time.sleep(0.02)
    finally:
        guard.resume()
    code = plant.proc.returncode if plant.proc else None
    if code not in (0, None):
        raise LaunchError(
            f"plant (the clock master) exited with code {code}; the run ended and the graph was "
            f"stopped: {plant.output()}"
        )
    return False


def _stop_graph(sup: Supervisor, specs: list[NodeSpec], timeout: float) -> None:
    """Stop the processes in data-flow order: plant and loop nodes, estimators, recorder."""
    by_stage: dict[int, list[str]] = {1: ["plant"], 2: [], 3: ["recorder"]}
    for spec in specs:
        by_stage[1 if spec.stage == 1 else 2].append(spec.name)
    for stage in (1, 2, 3):
        sup.stop(by_stage[stage], timeout)


def _close_bag(sup: Supervisor, bag: Path | None) -> None:
    """Close the bag's files if the recorder did not (it was killed and not restarted)."""
    rec = sup.children.get("recorder")
    if bag is None or rec is None or rec.proc is None or rec.proc.returncode == 0:
        return
    from hawt_bag.recover import recover_bag

    if any(bag.glob("*.mcap")):
        recover_bag(bag)


def _launch_processes(
    cfg: dict[str, Any],
    specs: list[NodeSpec],
    bag: Path | None,
    expected: list[str],
    timeout_s: float,
    quiet: bool,
) -> LaunchResult:
    """Run every node (and the recorder) in its own supervised process; Ctrl-C/SIGTERM stop the
    graph."""
    from hawt_common.stop_signals import catch_stop_signals

    from hawt_bringup.supervisor import Supervisor

    sup = Supervisor(child_environment(cfg), quiet=quiet)
    interrupted = False
    flag, restore_signals = catch_stop_signals()
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="hawt-launch-") as tmp:
        scenario = write_scenario(cfg, tmp)
        stats_file = os.path.join(tmp, "plant_stats.json")
        try:
            _spawn_graph(cfg, specs, bag, expected, (scenario, stats_file), sup)
            interrupted = _wait_plant(sup, flag, t0, timeout_s)
        finally:
            _stop_graph(sup, specs, cfg["supervision"]["stop_timeout"])
            _close_bag(sup, bag)
            restore_signals()
        stats = {"steps": -1, "loop_wall_s": 0.0, "missed": 0}
        if os.path.exists(stats_file):
            with open(stats_file) as fh:
                stats = json.load(fh)
    report = {
        n: [dict(r, at=r["at"] - t0) for r in rows] for n, rows in sup.restart_report().items()
    }
    return LaunchResult(
        stats["steps"],
        time.monotonic() - t0,
        bag,
        sup.returncodes(),
        interrupted,
        stats["loop_wall_s"],
        stats["missed"],
        report,
    )
