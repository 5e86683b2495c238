"""The turbine graph for a real ROS 2 Jazzy install: ``ros2 launch hawt_bringup hawt.launch.py``.

Arguments: ``scenario:=PATH`` (a scenario YAML, default: the schema's defaults) and
``record:=DIR`` (a new bag directory; empty: no recording). The scenario is validated before
any node starts, exactly as ``hawt launch`` does; the nodes are the same console scripts, with
the same parameters (:func:`hawt_bringup.launch.graph_specs`, which takes the estimator
nodes from the registry, :mod:`hawt_fdi_common.registry`). ``hawt launch`` remains the
supervised launcher of this project; this file is for sites that use ``ros2 launch``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

if TYPE_CHECKING:
    from launch import LaunchContext


def _nodes(context: LaunchContext, *args, **kwargs) -> list[Node]:  # noqa: ANN002, ANN003 - launch's signature
    import tempfile

    from hawt_common.config import load_scenario

    from hawt_bringup.launch import (
        expected_subscribers,
        graph_specs,
        recorded_topics,
        sync_names,
        write_scenario,
    )

    path = LaunchConfiguration("scenario").perform(context) or None
    record = LaunchConfiguration("record").perform(context) or None
    cfg = load_scenario(path)  # refuses a bad file before any node starts
    scenario = write_scenario(cfg, tempfile.mkdtemp(prefix="hawt-launch-"))
    ns = cfg["namespace"]
    specs = graph_specs(cfg)
    expected = expected_subscribers(specs, record is not None, cfg)
    actions = []
    if record is not None:
        topics = [f"{n}:{t}:{q}" for n, t, q in recorded_topics(cfg)]
        actions.append(
            Node(
                package="hawt_bringup",
                executable="recorder",
                name="recorder",
                arguments=["--bag", record, "--topic", *topics],
            )
        )
    for spec in specs:
        params = {"scenario": scenario, "expected_subscribers": expected, **spec.extra}
        actions.append(
            Node(
                package=spec.package,
                executable=spec.executable,
                name=spec.name,
                namespace=ns,
                parameters=[params],
            )
        )
    plant = {
        "scenario": scenario,
        "expected_subscribers": expected,
        "sync_topics": sync_names(cfg) or [""],
    }
    actions.append(
        Node(
            package="hawt_plant_sim",
            executable="plant",
            name="plant",
            namespace=ns,
            parameters=[plant],
        )
    )
    return actions


def generate_launch_description() -> LaunchDescription:
    """The launch description: the two arguments, then the graph of the scenario."""
    return LaunchDescription(
        [
            DeclareLaunchArgument("scenario", default_value="", description="scenario YAML file"),
            DeclareLaunchArgument(
                "record", default_value="", description="new bag directory ('' = none)"
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
