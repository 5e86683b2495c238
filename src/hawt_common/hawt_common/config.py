"""Scenario files: one YAML source of truth for turbine, noise, wind, faults, pacing and tuning.

A scenario is validated against :func:`schema` (also :data:`SCHEMA`) before anything starts; a
bad file is refused with a :class:`ConfigError` naming the field, what was expected and what was
found. Every field has a default, so an empty file is the default scenario. ``--set key=value``
overrides use dotted paths (``faults.gain.value=0.5``), parsed as YAML scalars.

This module holds the root fields (name, duration, sample_time, seed, namespace, pacing,
pitch_timeout) and the field machinery only. Every other section is declared by the package
whose code reads it, next to that code, and registered in the entry-point group
:data:`~hawt_common.fields.SCHEMA_GROUP` (``hawt.schema``): ``turbine``, ``actuator``,
``noise``, ``wind``, ``plant_error`` and ``faults`` by :mod:`hawt_plant_sim.schema`,
``controller`` by :mod:`hawt_controller.schema`, ``guard`` by :mod:`hawt_fdi_common.schema`,
``estimators`` by :mod:`hawt_fdi_common.registry`, ``supervision`` and ``ros`` by
:mod:`hawt_bringup.schema`, ``farm`` by :mod:`hawt_bringup.farm_config`, ``clock`` by
:mod:`hawt_common.clock` and ``scada`` by :mod:`hawt_scada.schema`. A field that moved keeps its
old key as a :class:`~hawt_common.fields.Moved`: files and ``--set`` overrides that use it are
mapped to the new path.
"""

from __future__ import annotations

import copy
import math
import re
from functools import cache
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import yaml

from hawt_common.fields import SCHEMA_GROUP, Field, Moved, Section, choice, positive
from hawt_common.scenario_yaml import ConfigError, read_scenario_file, yaml_load

__all__ = ["ConfigError", "read_scenario_file"]  # (defined in hawt_common.scenario_yaml)

# Memory budget of one run: BYTES_PER_SAMPLE covers the simulator's signals, the wind series
# and the estimators' outputs (about 16 float64 arrays); duration / sample_time must fit.
MEMORY_BUDGET_BYTES = 4 << 30
BYTES_PER_SAMPLE = 128

# ROS 2 namespace rules (rcl): absolute, tokens of letters, digits and underscores that do not
# start with a digit, separated by single slashes, no trailing slash.
_NAMESPACE = re.compile(r"/(?:[A-Za-z_][A-Za-z0-9_]*(?:/[A-Za-z_][A-Za-z0-9_]*)*)?")


def valid_namespace(value: str) -> bool:
    """True if ``value`` is an absolute ROS 2 namespace (``/wt01``, ``/farm/wt_01``)."""
    return len(value) <= 200 and _NAMESPACE.fullmatch(value) is not None


_CORE: dict[str, Any] = {
    "name": Field(str, "default", doc="name of the scenario (reports, bag metadata)"),
    "duration": positive(300.0, "simulated time of the run [s]"),
    "sample_time": positive(
        0.1, "sample time Ts of the plant, controller and estimators [s] (whole ns)"
    ),
    "seed": Field(
        int,
        1,
        lambda v: 0 <= v < 2**63,
        "an integer in [0, 2^63)",
        doc="seed of the wind and measurement noise",
    ),
    "namespace": Field(
        str,
        "/wt01",
        valid_namespace,
        "an absolute ROS 2 namespace like /wt01 (letters, digits, '_'; no leading digit)",
        doc="ROS 2 namespace of the turbine's nodes and topics",
    ),
    "pacing": choice(
        "fast",
        ("fast", "realtime"),
        "fast: lockstep as fast as the nodes go; realtime: one sample per sample_time of wall time",
    ),
    "pitch_timeout": positive(
        2.0, "bounded wait of the plant for the applied pitch of a sample [s wall]"
    ),
}


@cache
def _sections() -> dict[str, Section]:
    """The sections the packages register in the entry-point group ``hawt.schema``."""
    found: dict[str, Section] = {}
    for ep in entry_points(group=SCHEMA_GROUP):
        section = ep.load()
        section = section() if callable(section) else section
        if not isinstance(section, Section):
            raise ConfigError(
                f"entry point {SCHEMA_GROUP}:{ep.name} ({ep.value}): expected a Section, "
                f"found {section!r}"
            )
        if ep.name in _CORE:
            raise ConfigError(
                f"entry point {SCHEMA_GROUP}:{ep.name} ({ep.value}): expected a section name, "
                f"found the root field {ep.name!r}"
            )
        found[ep.name] = section
    return dict(sorted(found.items()))


@cache
def schema() -> dict[str, Any]:
    """The whole schema: the core fields and every registered section."""
    return {**_CORE, **{name: sec.fields for name, sec in _sections().items()}}


def __getattr__(name: str) -> Any:
    if name == "SCHEMA":  # the schema is assembled on first use (the sections import this module)
        return schema()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def defaults(schema_: dict[str, Any] | None = None) -> dict[str, Any]:
    """The scenario (or the sub-schema ``schema_``) with every field at its default."""
    schema_ = schema() if schema_ is None else schema_
    out: dict[str, Any] = {}
    for key, spec in schema_.items():
        if isinstance(spec, dict):
            out[key] = defaults(spec)
        elif isinstance(spec, Field):
            out[key] = copy.deepcopy(spec.default)
    return out


def _describe(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _move(out: dict[str, Any], key: str, to: str, path: str) -> None:
    """Put the value of the moved ``key`` of the raw mapping ``out`` at its new path ``to``."""
    value = out.pop(key)
    *parents, leaf = to.split(".")
    node, where = out, path
    for part in parents:
        where = _join(where, part)
        child = node.get(part)
        if child is not None and not isinstance(child, dict):
            raise ConfigError(f"{where}: expected a mapping, found {_describe(child)}")
        node[part] = node = dict(child or {})
    new = _join(path, to)
    if leaf in node:
        raise ConfigError(
            f"{new}: expected one value, found it given twice, as {new} and as "
            f"{_join(path, key)} (its old path)"
        )
    node[leaf] = value


def migrate(data: Any, schema_: dict[str, Any] | None = None, path: str = "") -> Any:
    """A copy of the raw scenario ``data`` with every moved field at its new path (the old and
    the new path both given: ConfigError naming the new one)."""
    schema_ = schema() if schema_ is None else schema_
    if not isinstance(data, dict):
        return data
    out = dict(data)
    for key, spec in schema_.items():
        if isinstance(spec, Moved) and key in out:
            _move(out, key, spec.to, path)
    for key, spec in schema_.items():
        if isinstance(spec, dict) and isinstance(out.get(key), dict):
            out[key] = migrate(out[key], spec, _join(path, key))
    return out


def _validate_value(spec: Field, value: Any, where: str) -> Any:
    """The checked value of one field (ints of a number field as float)."""
    kinds = spec.kind if isinstance(spec.kind, tuple) else (spec.kind,)
    if isinstance(value, bool) and bool not in kinds:
        expect = spec.expect or "a number"
        raise ConfigError(f"{where}: expected {expect}, found {_describe(value)}")
    if not isinstance(value, kinds):
        names = "/".join(k.__name__ for k in kinds)
        raise ConfigError(f"{where}: expected {spec.expect or names}, found {_describe(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, found {value!r}")
    if int in kinds and float in kinds:
        try:
            value = float(value)
        except OverflowError:
            raise ConfigError(f"{where}: expected a finite number, found {value!r}") from None
    if spec.check is not None and not spec.check(value):
        raise ConfigError(f"{where}: expected {spec.expect}, found {_describe(value)}")
    return value


def _validate(data: Any, schema: dict[str, Any], path: str) -> dict[str, Any]:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'scenario'}: expected a mapping, found {_describe(data)}")
    known = sorted(k for k, spec in schema.items() if not isinstance(spec, Moved))
    unknown = sorted((str(k) for k in data if k not in known), key=str)
    if unknown:
        raise ConfigError(f"{_join(path, unknown[0])}: unknown field; expected one of {known}")
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        where = _join(path, key)
        if isinstance(spec, dict):
            out[key] = _validate(data.get(key), spec, where)
            continue
        if not isinstance(spec, Field):
            continue
        value = data.get(key, copy.deepcopy(spec.default))
        if value is None:
            if spec.nullable or spec.default is None:
                out[key] = None
                continue
            raise ConfigError(f"{where}: expected {spec.expect or spec.kind}, found null")
        out[key] = _validate_value(spec, value, where)
    return out


def _size_checks(cfg: dict[str, Any]) -> None:
    """Whole nanoseconds per sample, at least one sample, and the run within the memory budget."""
    Ts, dur = cfg["sample_time"], cfg["duration"]
    if not 1e-6 <= Ts <= 3600.0 or abs(round(Ts * 1e9) - Ts * 1e9) > 1e-3:
        raise ConfigError(
            f"sample_time: expected a whole number of nanoseconds in [1 us, 3600 s], found {Ts!r}"
        )
    if dur < Ts:
        raise ConfigError(f"duration: expected at least one sample_time ({Ts} s), found {dur!r}")
    samples = dur / Ts
    if samples * BYTES_PER_SAMPLE > MEMORY_BUDGET_BYTES:
        limit = MEMORY_BUDGET_BYTES // BYTES_PER_SAMPLE
        raise ConfigError(
            f"duration: expected duration / sample_time <= {limit} samples (memory budget "
            f"{MEMORY_BUDGET_BYTES / 2**30:g} GiB at {BYTES_PER_SAMPLE} B per sample, i.e. "
            f"<= {limit * Ts:g} s at sample_time {Ts:g} s), found {dur!r} s = {samples:.4g} "
            f"samples ({samples * BYTES_PER_SAMPLE / 2**30:.4g} GiB)"
        )


def validate(data: Any) -> dict[str, Any]:
    """Return the complete scenario (defaults filled in) or raise ConfigError naming the field:
    the fields, the run's size, then each section's cross-field check."""
    cfg = _validate(migrate(data), schema(), "")
    _size_checks(cfg)
    for section in _sections().values():
        if section.check is not None:
            section.check(cfg)
    return cfg


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split a ``--set`` override 'a.b=value' into its key path and YAML-parsed value."""
    if "=" not in text:
        raise ConfigError(f"--set: expected key=value, found {text!r}")
    key, raw = text.split("=", 1)
    try:
        value = yaml_load(raw)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {key}: value {raw!r} is not a YAML scalar: {exc}") from None
    return key.strip().split("."), value


def override_path(keys: list[str]) -> list[str]:
    """The schema path of a ``--set`` key path, each moved key replaced by its new path
    (ConfigError naming the first unknown key)."""
    spec: Any = schema()
    out: list[str] = []
    todo = list(keys)
    while todo:
        k = todo.pop(0)
        if not isinstance(spec, dict) or k not in spec:
            raise ConfigError(f"--set {'.'.join(keys)}: unknown field {'.'.join([*out, k])!r}")
        if isinstance(spec[k], Moved):
            todo = spec[k].to.split(".") + todo
            continue
        out.append(k)
        spec = spec[k]
    return out


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """A copy of the raw scenario ``data`` (moved fields at their new paths) with the ``--set``
    overrides applied (keys checked, moved keys mapped)."""
    data = copy.deepcopy(migrate(data)) if data else {}
    for text in overrides:
        keys, value = parse_override(text)
        path = override_path(keys)
        node: Any = data
        for i, k in enumerate(path[:-1]):
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ConfigError(
                    f"--set {'.'.join(keys)}: {'.'.join(path[: i + 1])} is not a mapping"
                )
        node[path[-1]] = value
    return data


def load_scenario(
    path: str | Path | None, overrides: list[str] | None = None, seed: int | None = None
) -> dict[str, Any]:
    """Read, override and validate a scenario file (None: the built-in default scenario)."""
    data: Any = {}
    if path is not None:
        data = read_scenario_file(path)
    data = apply_overrides(data, overrides or [])
    if seed is not None:
        data["seed"] = seed
    return validate(data)


def n_steps(cfg: dict[str, Any]) -> int:
    """Number of samples of the run: duration / sample_time, rounded."""
    return int(round(cfg["duration"] / cfg["sample_time"]))


def sample_time_ns(cfg: dict[str, Any]) -> int:
    """The sample time in integer nanoseconds."""
    return int(round(cfg["sample_time"] * 1e9))
