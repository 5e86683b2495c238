"""The product installs only what the graph needs: no product module imports the lab's libraries
(matplotlib, filterpy, rosbags), and ``hawt launch`` and ``hawt replay`` run with them refused.

The benchmarks (``bench/``), studies (``studies/``) and the thesis reproduction (``hawt_thesis``)
may use them; the figures of ``hawt report`` / ``evaluate`` use matplotlib (hawt_analysis) and the
bag library falls back to rosbags' typestore for message types it does not table (hawt_bag).
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hawt_fdi_common.registry import kind_names

SRC = Path(__file__).resolve().parents[1] / "src"
LAB_LIBRARIES = ("matplotlib", "filterpy", "rosbags")
# the packages of the live graph: nodes, launcher, estimators, plant, controller, SCADA bridge
GRAPH_PACKAGES = sorted(
    p.name
    for p in SRC.iterdir()
    if (p / "package.xml").exists() and p.name not in ("hawt_analysis", "hawt_bag", "hawt_thesis")
)
HAWT = [sys.executable, "-m", "hawt_bringup.cli"]

REFUSING_SITECUSTOMIZE = '''
import os
import sys

REFUSED = {refused!r}


class RefuseLabLibraries:
    """A meta path finder that refuses (and logs) every import of the lab's libraries."""

    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in REFUSED:
            with open(os.environ["HAWT_REFUSED_LOG"], "a") as log:
                log.write(f"{{os.getpid()}} {{name}} {{' '.join(sys.argv)}}\\n")
            raise ImportError(f"{{name}}: refused (a product process imported it)", name=name)
        return None


sys.meta_path.insert(0, RefuseLabLibraries())
with open(os.environ["HAWT_REFUSED_LOG"] + ".processes", "a") as log:
    log.write(" ".join(sys.argv) + "\\n")
'''


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at any level (functions, branches, TYPE_CHECKING)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
    return out


def test_no_graph_package_imports_a_lab_library():
    assert {"hawt_common", "hawt_bringup", "hawt_fdi_kf", "hawt_plant_sim"} <= set(GRAPH_PACKAGES)
    found = {
        f"{path.relative_to(SRC)}: {mod}"
        for pkg in GRAPH_PACKAGES
        for path in (SRC / pkg).rglob("*.py")
        if "test" not in path.relative_to(SRC / pkg).parts
        for mod in _imports(path)
        if mod.partition(".")[0] in LAB_LIBRARIES
    }
    assert not found, f"expected no import of {LAB_LIBRARIES} in the graph, found {found}"


def test_no_product_package_needs_the_lab():
    lab_modules = {p.stem for d in ("bench", "studies") for p in (SRC.parent / d).glob("*.py")}
    assert {"bench_kf", "bench_suite", "gap_study", "calibration_kf"} <= lab_modules
    for pkg in (p.name for p in SRC.iterdir() if (p / "package.xml").exists()):
        if pkg == "hawt_thesis":
            continue
        deps = set(re.findall(r"<exec_depend>([\w-]+)</", (SRC / pkg / "package.xml").read_text()))
        assert "hawt_thesis" not in deps, f"{pkg}: expected no dependency on hawt_thesis"
        if pkg in GRAPH_PACKAGES:
            bad = deps & {f"python3-{lib}" for lib in LAB_LIBRARIES}
            assert not bad, f"{pkg}: expected no dependency on {sorted(bad)}"
        for path in (SRC / pkg).rglob("*.py"):
            if "test" in path.relative_to(SRC / pkg).parts:
                continue
            tops = {m.partition(".")[0] for m in _imports(path)}
            assert not tops & (lab_modules | {"hawt_thesis"}), f"{path} imports the lab"


@pytest.fixture
def refusing_env(tmp_path):
    """The environment of a process (and its ``python -m`` children) that refuses the lab's
    libraries; every refused import is logged to ``HAWT_REFUSED_LOG``."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(REFUSING_SITECUSTOMIZE.format(refused=LAB_LIBRARIES))
    log = tmp_path / "refused.log"
    log.touch()
    path = os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, "PYTHONPATH": path, "HAWT_REFUSED_LOG": str(log)}
    probe = subprocess.run(
        [sys.executable, "-c", "import matplotlib"], env=env, capture_output=True, text=True
    )
    assert probe.returncode != 0 and "refused" in probe.stderr  # the finder is in force
    log.write_text("")
    return env, log


def _run(argv: list[str], env: dict[str, str], timeout: float = 180) -> None:
    r = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]


def _replay(bag: Path, out: Path, env: dict[str, str], log: Path, kinds: tuple[str, ...]) -> None:
    for kind in kinds:
        _run([*HAWT, "replay", str(bag), "--estimator", kind, "--out", str(out / kind)], env)
        assert (out / kind / "metadata.yaml").exists()
    assert log.read_text() == "", f"refused imports:\n{log.read_text()}"


@pytest.mark.slow
def test_replay_of_an_offline_bag_without_the_lab_libraries(refusing_env, tmp_path):
    from hawt_analysis.sim_bag import write_run_bag
    from hawt_common.config import load_scenario
    from hawt_controller.closed_loop import simulate

    env, log = refusing_env
    bag = write_run_bag(simulate(load_scenario(None, ["duration=20"])), tmp_path / "bag")
    _replay(bag, tmp_path / "out", env, log, kind_names())  # every estimator kind


@pytest.mark.slow
def test_launch_and_replay_without_the_lab_libraries(refusing_env, tmp_path):
    env, log = refusing_env
    bag = tmp_path / "bag"
    _run([*HAWT, "launch", "--duration", "5", "--record", str(bag)], env)
    assert log.read_text() == "", f"refused imports:\n{log.read_text()}"
    assert (bag / "metadata.yaml").exists()
    processes = Path(f"{log}.processes").read_text()  # the nodes ran under the refusal too
    assert "hawt_plant_sim.plant_node" in processes and "hawt_fdi_kf" in processes, processes
    _replay(bag, tmp_path / "out", env, log, ("kf", "imm_gain"))
