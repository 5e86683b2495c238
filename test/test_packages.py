"""Every package declares what it imports, and the packages form no cycle (colcon orders them)."""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").exists())
# third-party modules and the rosdep key package.xml names them by
KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "numba": "python3-numba",
    "zstandard": "python3-zstandard",
    "lz4": "python3-lz4",
    "rosbags": "python3-rosbags",
    "mcap": "python3-mcap",
    "matplotlib": "python3-matplotlib",
    "filterpy": "python3-filterpy",
    "asyncua": "python3-asyncua",
    "cryptography": "python3-cryptography",
    "distributed": "python3-distributed",  # hawt evaluate --scheduler (Dask)
    "foxglove": "python3-foxglove-sdk-pip",  # hawt view (pip only: no distribution package)
}
ROS = {"rclpy", "std_msgs", "sensor_msgs", "diagnostic_msgs", "rosgraph_msgs",
       "builtin_interfaces", "launch", "launch_ros"}  # fmt: skip


def imported(pkg: str) -> set[str]:
    """Top-level modules imported anywhere in a package (lazy imports included)."""
    out: set[str] = set()
    for path in (SRC / pkg).rglob("*.py"):
        if "test" in path.relative_to(SRC / pkg).parts:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.add(node.module.split(".")[0])
    return out


def declared(pkg: str) -> set[str]:
    """The exec_depend keys of a package.xml."""
    return set(
        re.findall(r"<exec_depend>([\w-]+)</exec_depend>", (SRC / pkg / "package.xml").read_text())
    )


def test_every_import_is_declared():
    missing = {}
    for pkg in PACKAGES:
        mods = imported(pkg) - set(sys.stdlib_module_names) - {pkg, "setuptools"}
        need = {KEYS.get(m, m) for m in mods if m in KEYS or m in ROS or m in PACKAGES}
        unknown = mods - set(KEYS) - ROS - set(PACKAGES)
        assert not unknown, f"{pkg} imports {sorted(unknown)}: add them to KEYS and package.xml"
        if need - declared(pkg):
            missing[pkg] = sorted(need - declared(pkg))
    assert not missing, f"imported but not in package.xml: {missing}"


def test_packages_form_no_cycle():
    deps = {p: declared(p) & set(PACKAGES) for p in PACKAGES}
    done: set[str] = set()
    while len(done) < len(PACKAGES):
        ready = [p for p in PACKAGES if p not in done and deps[p] <= done]
        assert ready, f"dependency cycle among {sorted(set(PACKAGES) - done)}"
        done |= set(ready)


def test_the_core_packages_do_not_import_rclpy():
    for pkg in ("hawt_bag",):
        assert "rclpy" not in imported(pkg)
    # the SCADA bridge's functional core and OPC UA server: ROS only in its node
    for path in (SRC / "hawt_scada" / "hawt_scada").glob("*.py"):
        if path.name != "node.py":  # its ROS shell (the benchmark is in bench/)
            tree = ast.parse(path.read_text())
            mods = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
                    for a in n.names}  # fmt: skip
            mods |= {n.module.split(".")[0] for n in ast.walk(tree)
                     if isinstance(n, ast.ImportFrom) and n.module}  # fmt: skip
            assert not mods & ROS, f"{path.name} imports {sorted(mods & ROS)}"
