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
        )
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
