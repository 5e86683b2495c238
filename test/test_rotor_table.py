"""The rotor tables (hawt_turbine.rotor_table): the reader, the spline and the design point."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hawt_turbine.parameters import TurbineParameters
from hawt_turbine.rotor_table import PRESETS, RotorTableError, load_table, read_table

# The table prints 6 significant digits (Cq ~ 0.05: a rounding of 5e-7), so a derivative from the
# interpolating spline carries a rounding error of about 5e-7 / h, h the grid step (1 deg =
# 0.0175 rad in pitch, 0.5 in TSR): 3e-5 on dCq/dtheta (1e-4 of -0.290), 1e-6 on dCq/dlambda
# (3e-4 of -3.74e-3). Measured: at most 2.8e-4 (dCq/dlambda). 1e-3 covers the rounding with margin.
RTOL = 1e-3
REST = "# TSR vector\n1 2 3 4\n# Power coefficient\n# Thrust coefficient\n# Torque coefficient\n"
COEFFS = ("Cq", "Ct", "dCq_dtheta", "dCq_dlambda", "dCt_dtheta", "dCt_dlambda")


def test_presets_read() -> None:
    for name in PRESETS:
        t = load_table(name)
        assert t.cp.shape == t.ct.shape == t.cq.shape == (len(t.tsr), len(t.pitch))
        assert t.pitch[0] < 0.0 < t.pitch[-1] < math.pi / 2  # radians
    thesis = load_table("thesis_6mw")
    assert len(thesis.pitch) == 34 and len(thesis.tsr) == 13
    assert thesis.cp.max() <= 0.4954
    assert load_table(str(PRESETS["nrel_5mw"])).cq.shape == (26, 36)


def test_design_point_is_the_thesis() -> None:
    p = TurbineParameters()
    c = load_table("thesis_6mw").coefficients(1.162 * 64.5 / 14.53, 0.136)
    for k in COEFFS:
        assert getattr(c, k) == pytest.approx(getattr(p, k), rel=RTOL), k


def test_spline_interpolates_the_grid() -> None:
    t = load_table("nrel_5mw")
    lam, th = np.meshgrid(t.tsr, t.pitch, indexing="ij")
    assert np.allclose(t.spline("cq").ev(lam, th), t.cq, atol=1e-12)
    # Cq = Cp / lambda (3.2)-(3.4): to the print rounding in the thesis table; ROSCO's NREL
    # table computes Cq separately, within 8e-4
    thesis = load_table("thesis_6mw")
    assert np.allclose(thesis.cp / thesis.tsr[:, None], thesis.cq, atol=1e-6)
    assert np.allclose(t.cp / t.tsr[:, None], t.cq, atol=1e-3)


def test_refuses_outside_the_grid() -> None:
    t = load_table("thesis_6mw")
    with pytest.raises(RotorTableError, match=r"expected TSR in \[2, 8\].*found TSR 8.5"):
        t.coefficients(8.5, 0.1)
    with pytest.raises(RotorTableError, match="pitch in .* deg"):
        t.value("ct", 5.0, math.radians(31.0))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "expected a '# pitch angle vector' section"),
        ("1 2 3\n", "expected numbers only under a known"),
        ("# Pitch angle vector\n1 2 x 4\n", "expected numbers separated by spaces"),
        (f"# Pitch angle vector\n1 2\n{REST}", "at least 4 numbers"),
        (f"# Pitch angle vector\n1 3 2 4\n{REST}", "strictly increasing"),
    ],
)
def test_malformed(tmp_path, text: str, match: str) -> None:
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(RotorTableError, match=match):
        read_table(f)


def test_malformed_matrix(tmp_path) -> None:
    lines = PRESETS["thesis_6mw"].read_text().splitlines()
    i = next(i for i, ln in enumerate(lines) if ln.startswith("# Thrust"))
    f = tmp_path / "short.txt"
    f.write_text("\n".join(lines[: i - 2] + lines[i:]))  # one Cp row less
    with pytest.raises(RotorTableError, match="expected the Cp matrix as 13 rows"):
        read_table(f)
    with pytest.raises(RotorTableError, match="expected a preset"):
        load_table(tmp_path / "missing.txt")
