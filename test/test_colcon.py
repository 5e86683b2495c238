"""The packages are real ament_python packages: colcon builds them (on a copy of src/)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = sorted(
    p.name
    for p in (Path(__file__).resolve().parents[1] / "src").iterdir()
    if (p / "package.xml").exists()
)


@pytest.mark.slow
def test_colcon_build_on_a_copy(tmp_path):
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        pytest.fail("colcon is not installed in the project venv (requirements.txt)")
    ws = tmp_path / "ws"
    for pkg in PACKAGES:
        shutil.copytree(
            REPO / "src" / pkg,
            ws / "src" / pkg,
            ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"),
            symlinks=True,
        )
    shutil.copytree(REPO / "test", ws / "test", ignore=shutil.ignore_patterns("__pycache__"))
    for lab in ("bench", "studies"):  # not packages, but tests import them (test/lab_paths.py)
        shutil.copytree(REPO / lab, ws / lab, ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PATH=f"{colcon.parent}:{os.environ['PATH']}")
    r = subprocess.run(
        [str(colcon), "build"], cwd=ws, env=env, capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert f"Summary: {len(PACKAGES)} packages finished" in r.stdout
    for pkg in PACKAGES:
        assert (ws / "install" / pkg / "share" / pkg / "package.xml").exists()
        assert (
            ws / "install" / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg
        ).exists()
    assert (ws / "install" / "hawt_plant_sim" / "lib" / "hawt_plant_sim" / "plant").exists()
    assert (
        ws / "install" / "hawt_controller" / "lib" / "hawt_controller" / "fault_injector"
    ).exists()
    launch_file = ws / "install" / "hawt_bringup" / "share" / "hawt_bringup" / "launch"
    assert (launch_file / "hawt.launch.py").exists()
    # colcon test finds the suite through src/hawt_bringup/test -> ../../test (a fast subset here)
    r = subprocess.run(
        [
            str(colcon),
            "test",
            "--packages-select",
            "hawt_bringup",
            "--pytest-args",
            "-k",
            "doctest",
        ],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    r = subprocess.run(
        [str(colcon), "test-result", "--all", "--verbose"],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert "tests, 0 errors, 0 failures" in r.stdout and " 0 tests" not in r.stdout, r.stdout


def test_launch_file_starts_every_node_of_the_graph(monkeypatch, tmp_path):
    """hawt.launch.py maps every node the launcher starts to an installed console script."""
    import importlib.util
    import re
    import types

    launch = types.ModuleType("launch")
    launch.LaunchDescription = list
    actions = types.ModuleType("launch.actions")
    actions.DeclareLaunchArgument = actions.OpaqueFunction = lambda *a, **k: (a, k)
    subst = types.ModuleType("launch.substitutions")
    subst.LaunchConfiguration = lambda name: None
    ros_actions = types.ModuleType("launch_ros.actions")
    ros_actions.Node = lambda **k: k
    for name, mod in [
        ("launch", launch),
        ("launch.actions", actions),
        ("launch.substitutions", subst),
        ("launch_ros", types.ModuleType("x")),
        ("launch_ros.actions", ros_actions),
    ]:
        monkeypatch.setitem(sys.modules, name, mod)
    path = REPO / "src" / "hawt_bringup" / "launch" / "hawt.launch.py"
    spec = importlib.util.spec_from_file_location("hawt_launch_file", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from hawt_common.config import load_scenario
    from hawt_fdi_common.registry import kind_names, kinds

    from hawt_bringup.launch import graph_specs

    cfg = load_scenario(None, [f"estimators.{k}.enabled=true" for k in kind_names()])
    scripts = {}
    for setup in (REPO / "src").glob("*/setup.cfg"):
        for exe, target in re.findall(r"^\s+(\w+) = ([\w.]+):main$", setup.read_text(), re.M):
            scripts[(setup.parent.name, exe)] = target
    specs = graph_specs(cfg)
    assert {s.name for s in specs} >= {"controller", "fault_injector", "kf_estimator", "imm_gain"}
    for node_spec in specs:
        assert scripts[(node_spec.package, node_spec.executable)] == node_spec.module
    assert scripts[("hawt_plant_sim", "plant")] == "hawt_plant_sim.plant_node"
    # the launch file's own node list: every registered kind, with its executable and parameters
    scenario = tmp_path / "all.yaml"
    lines = "".join(f"  {k}: {{enabled: true}}\n" for k in kind_names())
    scenario.write_text("estimators:\n" + lines)
    args = {"scenario": str(scenario), "record": ""}
    mod.LaunchConfiguration = lambda name: types.SimpleNamespace(perform=lambda ctx: args[name])
    nodes = mod._nodes(None)
    by_name = {n["name"]: n for n in nodes}
    for k in kinds():
        node = by_name[k.node_name]
        assert (node["package"], node["executable"]) == (k.package, k.executable)
        assert k.parameters.items() <= node["parameters"][0].items()
