"""The ``farm`` section of the schema and the launcher's expansion of a scenario (docs/farm.md).

``hawt launch --turbines N``: N turbines in namespaces /wt01 ... /wtNN on one domain and one
clock, each with its own validated scenario (:func:`turbine_scenarios`: its namespace, its seed
``farm.seeds[i]`` (null: seed + i) and its ``farm.overrides``, e.g.
``{wt02: ["faults.gain.kind=none"]}``). :func:`resolve_clock_start` gives every node of a launch
the same ``clock.start``. The section is registered in ``hawt.schema`` by this package's
setup.cfg.

Example:
    >>> from hawt_common.config import load_scenario
    >>> farm_namespaces(load_scenario(None, ["farm.turbines=3"]))
    ['/wt01', '/wt02', '/wt03']
"""

from __future__ import annotations

import copy
import datetime as _dt
from typing import Any

from hawt_common.clock import now_start_ns
from hawt_common.config import apply_overrides, validate
from hawt_common.fields import Field, Section, choice, number
from hawt_common.scenario_yaml import ConfigError

FARM_LAYOUTS = ("per_node", "shared_fdi", "shared")
# fields one clock and one launcher impose on every turbine of a farm (overrides may not change)
FARM_SHARED = ("duration", "sample_time", "pacing", "pitch_timeout", "clock", "ros", "supervision")

_FARM = {
    "turbines": Field(
        int,
        1,
        lambda v: 1 <= v <= 999,
        "an integer in [1, 999]",
        doc="turbines of the farm, in namespaces /wt01 ... /wtNN (1: the scenario's namespace)",
    ),
    "seeds": Field(
        list, None, nullable=True, doc="seed of each turbine (null: seed + i for turbine i)"
    ),
    "overrides": Field(
        dict,
        None,
        nullable=True,
        doc="per-turbine --set overrides, e.g. {wt02: ['faults.gain.kind=none']} (null: none)",
    ),
    "bag_per_turbine": Field(bool, False, doc="one bag per turbine instead of one for the farm"),
    "layout": choice(
        "per_node",
        FARM_LAYOUTS,
        "processes: per_node (each node of each turbine its own), shared_fdi (one process per "
        "estimator serving every turbine), shared (one process per node kind: plants, "
        "controllers, injectors and each estimator, each serving every turbine)",
    ),
    # then a node refuses to start beside a duplicate namespace or a second graph on the domain
    "discovery_wait": number(
        1.0,
        lambda v: 0 <= v <= 60,
        "a wait in [0, 60] s",
        doc="wall time a node waits for discovery before it checks that no other node "
        "publishes on its topics [s]",
    ),
}


def farm_namespaces(cfg: dict[str, Any]) -> list[str]:
    """The namespaces of a farm's turbines: /wt01 ... /wtNN (one turbine: the scenario's)."""
    n = cfg["farm"]["turbines"]
    if n == 1:
        return [cfg["namespace"]]
    width = max(2, len(str(n)))
    return [f"/wt{i:0{width}d}" for i in range(1, n + 1)]


def turbine_scenarios(cfg: dict[str, Any]) -> list[dict[str, Any]]:
    """The validated scenario of each turbine of the farm ``cfg``: its namespace, its seed
    (``farm.seeds[i]``, else seed + i) and its ``farm.overrides``; ConfigError naming it."""
    farm = cfg["farm"]
    out = []
    for i, ns in enumerate(farm_namespaces(cfg)):
        data = copy.deepcopy(cfg)
        data["farm"] = dict(farm, turbines=1, seeds=None, overrides=None)
        data["namespace"] = ns
        data["seed"] = farm["seeds"][i] if farm["seeds"] is not None else cfg["seed"] + i
        sets = (farm["overrides"] or {}).get(ns.strip("/"), [])
        try:
            out.append(validate(apply_overrides(data, sets)))
        except ConfigError as exc:
            raise ConfigError(f"farm.overrides.{ns.strip('/')}: {exc}") from None
    return out


def resolve_clock_start(cfg: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``cfg`` whose ``clock.start`` is a date (``now`` resolved), so that every node
    of a launch gets the same start."""
    out = copy.deepcopy(cfg)
    if out["clock"]["start"] == "now":
        t = _dt.datetime.fromtimestamp(now_start_ns() // 1_000_000_000, _dt.UTC)
        out["clock"]["start"] = t.strftime("%Y-%m-%dT%H:%M:%SZ")
    return out


def _check_seeds(farm: dict[str, Any]) -> None:
    n, seeds = farm["turbines"], farm["seeds"]
    if seeds is not None and (
        len(seeds) != n
        or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63 for s in seeds)
    ):
        raise ConfigError(
            f"farm.seeds: expected null or a list of {n} integers in [0, 2^63) (one per "
            f"turbine), found {seeds!r}"
        )


def _check_farm(cfg: dict[str, Any]) -> None:
    """One seed per turbine, overrides of known turbines that leave the shared fields alone,
    and each turbine's scenario valid."""
    farm = cfg["farm"]
    n = farm["turbines"]
    _check_seeds(farm)
    names = [ns.strip("/") for ns in farm_namespaces(cfg)]
    shared = [*FARM_SHARED, "farm", "namespace"]
    for key, sets in (farm["overrides"] or {}).items():
        if key not in names:
            raise ConfigError(
                f"farm.overrides.{key}: unknown turbine; expected one of {names[:3]}"
                f"{' ... ' + names[-1] if n > 3 else ''}"
            )
        if not isinstance(sets, list) or not all(isinstance(s, str) and "=" in s for s in sets):
            raise ConfigError(
                f"farm.overrides.{key}: expected a list of 'key=value' strings, found {sets!r}"
            )
        for text in sets:
            if text.split("=", 1)[0].strip().split(".")[0] in shared:
                raise ConfigError(
                    f"farm.overrides.{key}: {text!r} changes a field the farm shares "
                    f"(one of {shared})"
                )
    if n > 1:
        turbine_scenarios(cfg)  # each turbine's scenario is valid


FARM = Section(
    _FARM,
    _check_farm,
    "a farm of turbines on one domain and one clock (hawt launch --turbines N, hawt_bringup.farm)",
)
