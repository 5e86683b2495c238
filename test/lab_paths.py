"""The repository's lab folders, which are not installed, on ``sys.path``: ``bench/`` (the
benchmarks, ``hawt bench``) and ``studies/`` (studies and calibrations). A test that imports
one of their modules imports this module first."""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / "bench"
STUDIES = REPO / "studies"

for _folder in (BENCH, STUDIES):
    if str(_folder) not in sys.path:
        sys.path.append(str(_folder))
