"""Turbine presets: a turbine as data (``turbine.preset``), one YAML file per turbine here.

A preset holds every :class:`~hawt_turbine.parameters.TurbineParameters` value with its source,
the name of its rotor table (``turbine.aero_table``) and the pitch controller's tuning
(``controller.K_PD``, ``tau_PD``, ``gain_schedule``). Its design point (``V_w``, ``theta_p``,
``Cq``, ``Ct`` and the four derivatives of (3.19)-(3.20)) is either typed in (``design: null``,
the thesis's section-3.4 values, which its table is built to reproduce) or computed from the
rotor table at ``design.wind`` (:func:`hawt_turbine.operating_point.linearized_parameters`,
holding ``design.power``), so that the linearization and the table agree.

In a scenario the ``turbine`` fields default to null, "the preset's": :func:`resolve_turbine`
fills every null field from the preset, so ``turbine.<field>`` overrides still apply on top of
it. A computed design point is computed after the overrides of the other fields (a changed
``rho`` moves it) and at ``turbine.V_w`` when that is given. Gain schedules are stored as
ROSCO gives them (high-speed shaft) and returned on the slow shaft (:func:`gain_schedule`).

Example:
    >>> p = preset_parameters("nrel_5mw")
    >>> round(p.R_b, 1), round(p.V_w, 1), round(p.theta_p, 3)
    (63.0, 18.0, 0.263)
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from hawt_common.errors import HawtError
from hawt_common.scenario_yaml import yaml_load

from hawt_turbine.parameters import TurbineParameters

PRESET_DIR = Path(__file__).resolve().parent
PRESETS = ("thesis_6mw", "nrel_5mw")
DEFAULT_PRESET = "thesis_6mw"
# the operating-point fields a computed design point sets (linearized_parameters)
DESIGN_FIELDS = (
    "V_w",
    "theta_p",
    "Cq",
    "Ct",
    "dCq_dtheta",
    "dCq_dlambda",
    "dCt_dtheta",
    "dCt_dlambda",
)
PARAMETER_FIELDS = tuple(f.name for f in fields(TurbineParameters))


class PresetError(HawtError, ValueError):
    """A preset file is missing, malformed or gives no steady state at its design wind."""


@dataclass(frozen=True)
class Preset:
    """One turbine preset: parameter values (design point excluded when computed), their
    sources, the rotor table, the design wind and power (None: typed in) and the controller."""

    name: str
    values: dict[str, float]
    sources: dict[str, str]
    aero_table: str
    design_wind: float | None
    design_power: float | str | None  # a power [W] or "P_nom"
    controller: dict[str, Any]


def _value(entry: Any, where: str) -> tuple[Any, str]:
    """(value, source) of a ``{value, source}`` entry."""
    if not isinstance(entry, dict) or set(entry) != {"value", "source"}:
        raise PresetError(f"{where}: expected a mapping {{value, source}}, found {entry!r}")
    return entry["value"], str(entry["source"])


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PresetError(f"{where}: expected a finite number, found {value!r}")
    return float(value)


def _design(data: dict[str, Any], where: str) -> tuple[float | None, float | str | None]:
    d = data.get("design")
    if d is None:
        return None, None
    if not isinstance(d, dict) or set(d) != {"wind", "power"}:
        raise PresetError(f"{where}: design: expected null or {{wind, power}}, found {d!r}")
    wind = _number(_value(d["wind"], f"{where}: design.wind")[0], f"{where}: design.wind")
    power, _ = _value(d["power"], f"{where}: design.power")
    if power != "P_nom":
        power = _number(power, f"{where}: design.power")
    return wind, power


def _parameters(data: dict[str, Any], computed: bool, where: str) -> tuple[dict, dict]:
    raw = data.get("parameters")
    if not isinstance(raw, dict):
        raise PresetError(f"{where}: expected a 'parameters' mapping, found {raw!r}")
    expected = set(PARAMETER_FIELDS) - (set(DESIGN_FIELDS) if computed else set())
    if set(raw) != expected:
        missing, extra = sorted(expected - set(raw)), sorted(set(raw) - expected)
        raise PresetError(
            f"{where}: expected the parameters {sorted(expected)}, found missing {missing} and "
            f"unexpected {extra} (a computed design point is not typed in)"
        )
    values, sources = {}, {}
    for name, entry in raw.items():
        v, sources[name] = _value(entry, f"{where}: parameters.{name}")
        values[name] = _number(v, f"{where}: parameters.{name}")
    return values, sources


@functools.cache
def load_preset(name: str) -> Preset:
    """The preset ``name`` (one of :data:`PRESETS`), read from its YAML file."""
    if name not in PRESETS:
        raise PresetError(f"turbine preset: expected one of {list(PRESETS)}, found {name!r}")
    path = PRESET_DIR / f"{name}.yaml"
    where = str(path)
    try:
        data = yaml_load(path.read_text(encoding="utf-8"))  # YAML 1.2 floats (4.9e5)
    except Exception as exc:  # OSError, or yaml.YAMLError (hawt_common's YAML parser)
        raise PresetError(f"{where}: expected a readable YAML preset, found: {exc}") from None
    if not isinstance(data, dict) or data.get("name") != name:
        raise PresetError(f"{where}: expected a mapping with name {name!r}, found {data!r:.80}")
    wind, power = _design(data, where)
    values, sources = _parameters(data, wind is not None, where)
    controller = data.get("controller")
    if not isinstance(controller, dict):
        raise PresetError(f"{where}: expected a 'controller' mapping, found {controller!r}")
    return Preset(name, values, sources, str(data["aero_table"]), wind, power, controller)


def design_point(preset: Preset, values: dict[str, float], wind: float | None) -> dict:
    """The computed design point of ``preset`` for the physical ``values``, at ``wind``
    (None: the preset's design wind), as a mapping of :data:`DESIGN_FIELDS`."""
    from hawt_turbine.operating_point import OperatingPointError, linearized_parameters
    from hawt_turbine.rotor_table import RotorTableError, load_table

    assert preset.design_wind is not None
    V = preset.design_wind if wind is None else wind
    physical = {k: values[k] for k in PARAMETER_FIELDS if k not in DESIGN_FIELDS}
    p = TurbineParameters.from_mapping(physical)
    power = p.P_nom if preset.design_power == "P_nom" else preset.design_power
    table = load_table(values["aero_table"])  # RotorTableError: the table's fault, not ours
    try:
        q = linearized_parameters(p, table, V, power)
    except (OperatingPointError, RotorTableError) as exc:
        raise PresetError(
            f"turbine preset {preset.name}: expected a full-load steady state at the design "
            f"wind {V:g} m/s, found none: {exc}"
        ) from None
    return {k: getattr(q, k) for k in DESIGN_FIELDS}


def resolve_turbine(turbine: dict[str, Any]) -> dict[str, Any]:
    """Fill the null fields of a scenario's ``turbine`` section from its preset, in place
    (idempotent), and return it."""
    preset = load_preset(turbine.get("preset") or DEFAULT_PRESET)
    if turbine.get("aero_table") is None:
        turbine["aero_table"] = preset.aero_table
    for name in PARAMETER_FIELDS:
        if turbine.get(name) is None and name in preset.values:
            turbine[name] = preset.values[name]
    todo = [k for k in DESIGN_FIELDS if turbine.get(k) is None]
    if todo:
        point = design_point(preset, turbine, turbine.get("V_w"))
        for name in todo:
            turbine[name] = point[name]
    return turbine


def preset_parameters(name: str) -> TurbineParameters:
    """The parameters of preset ``name`` with its design point."""
    turbine = resolve_turbine({"preset": name})
    return TurbineParameters.from_mapping({k: turbine[k] for k in PARAMETER_FIELDS})


def gain_schedule(name: str) -> list[list[float]]:
    """The pitch gain schedule of preset ``name`` on the slow shaft, [[pitch rad, KP, KI]] in
    the project's form (:mod:`hawt_controller.pi`); [] if it has none. ROSCO's gains act on the
    generator speed error (high-speed shaft), so KP and KI are multiplied by the gearbox ratio."""
    gs = load_preset(name).controller.get("gain_schedule")
    if gs is None:
        return []
    where = f"turbine preset {name}: controller.gain_schedule"
    n = _number(_value(gs["gearbox_ratio"], f"{where}.gearbox_ratio")[0], where)
    angles, kp, ki = (gs[k] for k in ("PC_GS_angles", "PC_GS_KP", "PC_GS_KI"))
    if not len(angles) == len(kp) == len(ki) >= 1:
        raise PresetError(
            f"{where}: expected PC_GS_angles, PC_GS_KP and PC_GS_KI of one length >= 1, found "
            f"{len(angles)}, {len(kp)} and {len(ki)}"
        )
    return [
        [_number(a, where), n * _number(p, where), n * _number(i, where)]
        for a, p, i in zip(angles, kp, ki)
    ]


def controller_gains(name: str, theta_p: float) -> tuple[float, float]:
    """(K_PD, tau_PD) of preset ``name``: typed in, or its gain schedule's at the design pitch
    ``theta_p`` [rad] (K_PD = KI, tau_PD = KP / KI, :func:`hawt_controller.pi.schedule_gains`
    interpolation)."""
    c = load_preset(name).controller
    if "K_PD" in c:
        k = _number(_value(c["K_PD"], "controller.K_PD")[0], "K_PD")
        tau = _number(_value(c["tau_PD"], "controller.tau_PD")[0], "tau_PD")
        return k, tau
    import numpy as np

    s = np.array(gain_schedule(name))
    kp, ki = (float(np.interp(theta_p, s[:, 0], s[:, j])) for j in (1, 2))
    return ki, kp / ki
