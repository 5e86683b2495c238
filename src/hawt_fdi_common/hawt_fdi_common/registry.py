"""The estimator registry: every estimator kind, declared once by the FDI package that holds it.

An FDI package declares each of its kinds in one :class:`EstimatorKind` record next to its code
(``hawt_fdi_kf/kinds.py``) and registers the record in the entry-point group
:data:`ENTRY_POINT_GROUP` of its ``setup.cfg``::

    [options.entry_points]
    hawt.estimators =
        kf = hawt_fdi_kf.kinds:KF

This module reads the group, once, in one place. The launcher (``hawt launch`` and
``launch/hawt.launch.py``), bag replay, the graph's topic lists, the SCADA bridge, the
``estimators`` section of the schema and the CLI's choice lists all iterate over :func:`kinds`.
A record names its estimator and node classes as ``"module:attribute"`` strings, so reading the
registry imports neither rclpy nor the estimator cores.

Example:
    >>> "kf" in kind_names() and get("kf").section
    'estimators.kf'
    >>> get("imm_gain").node_name, get("imm_gain").parameters
    ('imm_gain', {'kind': 'gain'})
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any

from hawt_common.fields import Section
from hawt_common.scenario_yaml import ConfigError
from hawt_common.topics import Topic

from hawt_fdi_common.inputs import CORE_INPUTS, Input

if TYPE_CHECKING:
    from hawt_fdi_common.estimator import Estimator

ENTRY_POINT_GROUP = "hawt.estimators"


class RegistryError(ConfigError):
    """An estimator kind that is not registered, or a registration that is not a record."""


@dataclass(frozen=True)
class OutputLayout:
    """What a node of the kind publishes per sample, in order: each ``Output.values`` key on its
    Float64 topic, then the labelled Float64MultiArray ``array`` of ``array_keys`` (labelled
    ``array_labels``), last, which is the kind's sync topic."""

    scalars: dict[str, Topic]
    array: Topic
    array_keys: tuple[str, ...]
    array_labels: tuple[str, ...]


@dataclass(frozen=True)
class ScadaValue:
    """A value the SCADA bridge shows under the turbine's ``FDI`` folder: its browse name, the
    topic (its unit is the topic's) and what it is."""

    name: str
    topic: Topic
    description: str


@dataclass(frozen=True)
class EstimatorKind:
    """One estimator kind: its schema section, core, node, executable, topics and SCADA view."""

    kind: str  # one spelling: estimators.<kind>, hawt replay --estimator <kind>
    doc: str
    label: str  # short display name (figures, reports): 'KF (sigma_hat)'
    fault: str  # the actuator parameter it estimates and alarms on: 'gain' | 'delay'; 'all'
    # for the diagnosis (every fault)
    bank: bool  # a bank of models with mode probabilities (IMM), else a sigma estimator
    schema: dict[str, Any]  # the fields of estimators.<kind>
    estimator: str  # "module:Class" with Class.from_config(cfg, **estimator_args)
    node: str  # "module:Class": the ROS node (python -m module, or in-process)
    package: str  # the ROS package and console script of the node (ros2 run / launch)
    executable: str
    node_name: str
    topics: tuple[Topic, ...]  # every output topic, the alarm included
    alarm: Topic
    sync: Topic  # the last headerless output per sample: the plant waits for it in fast pacing
    layout: Callable[[Estimator], OutputLayout]  # what the node (and replay) publishes
    check: Callable[[dict[str, Any], str], None] | None = None  # cross-field check of the section
    preflight: str | None = None  # "module:function(cfg, kind)" raising ValueError (preflight)
    estimator_args: dict[str, Any] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)  # ROS parameters of the node
    scada_values: tuple[ScadaValue, ...] = ()
    scada_modes: ScadaValue | None = None  # mode probabilities: a folder of one value per mode
    inputs: tuple[Input, ...] = CORE_INPUTS  # the arguments of advance() after the stamp

    @property
    def detector_family(self) -> str:
        """The campaign's name of its detector family (``sweep.kf`` / ``sweep.imm`` grids)."""
        return "imm" if self.bank else "kf"

    @property
    def section(self) -> str:
        """The dotted path of the kind's schema section."""
        return f"estimators.{self.kind}"

    @property
    def module(self) -> str:
        """The node's module (``python -m``)."""
        return self.node.partition(":")[0]

    @property
    def scada_path(self) -> str:
        """The alarm's path between ``fdi/`` and ``/alarm`` (``imm/gain``)."""
        return self.alarm.name.removeprefix("fdi/").removesuffix("/alarm")

    def enabled(self, cfg: dict[str, Any]) -> bool:
        """Whether the scenario runs this kind."""
        return bool(cfg["estimators"][self.kind]["enabled"])

    def make_estimator(self, cfg: dict[str, Any]) -> Estimator:
        """The estimator core of this kind built from the scenario."""
        return resolve(self.estimator).from_config(cfg, **self.estimator_args)


def resolve(ref: str) -> Any:
    """The object named by ``"module:attribute"``."""
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


@cache
def _registry() -> dict[str, EstimatorKind]:
    found: dict[str, EstimatorKind] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        record = ep.load()
        if not isinstance(record, EstimatorKind) or record.kind != ep.name:
            raise RegistryError(
                f"entry point {ENTRY_POINT_GROUP}:{ep.name} ({ep.value}): expected an "
                f"EstimatorKind of kind {ep.name!r}, found {record!r}"
            )
        found[ep.name] = record
    return dict(sorted(found.items()))


def kinds() -> tuple[EstimatorKind, ...]:
    """Every registered kind, in the order of their names."""
    return tuple(_registry().values())


def kind_names() -> tuple[str, ...]:
    """The names of every registered kind (the CLI's choices)."""
    return tuple(_registry())


def get(kind: str) -> EstimatorKind:
    """The record of ``kind``; :class:`RegistryError` naming the registered kinds otherwise."""
    try:
        return _registry()[kind]
    except KeyError:
        raise RegistryError(
            f"estimator: expected one of {list(kind_names())}, found {kind!r}"
        ) from None


def enabled_kinds(cfg: dict[str, Any]) -> list[EstimatorKind]:
    """The kinds the scenario enables."""
    return [k for k in kinds() if k.enabled(cfg)]


def _check_estimators(cfg: dict[str, Any]) -> None:
    for k in kinds():
        if k.check is not None:
            k.check(cfg["estimators"][k.kind], k.section)


def estimator_section() -> Section:
    """The ``estimators`` section of the schema: one sub-section per registered kind (registered
    in ``hawt.schema`` by this package)."""
    return Section(
        {k.kind: k.schema for k in kinds()},
        _check_estimators,
        "the estimators, one section per registered kind (hawt_fdi_common.registry)",
    )
