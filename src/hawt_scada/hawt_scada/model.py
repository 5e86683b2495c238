"""The OPC UA address space of the bridge as plain data: which topic feeds which node.

Tree (namespace URI ``urn:hawt:fdi``), one branch per turbine, named after IEC 61400-25-2's
logical nodes (WROT rotor, WALM alarms; FDI holds the estimator outputs, which 61400-25-2 has
no logical node for)::

    Objects/WindPowerPlant/<turbine>/
        WROT/RotSpd                         measurements/rotor_speed       rad/s
        FDI/<value>                         the estimator kinds' SCADA values (registry)
          e.g. FDI/WindSpeed                fdi/kf/wind_speed              m/s
               FDI/PitchDelay               fdi/imm/pitch_delay            s
        FDI/ModeProbabilities/<bank>/<mode> fdi/imm/<bank>/mode_probabilities (labelled)
        WALM/<source>/Level, LevelName, FaultType, Estimate, OnsetTime, Acknowledged,
                      Suppressed, Alarm (AlarmConditionType)   fdi/<path>/alarm

``<turbine>`` is the ROS namespace without its leading slash (``/wt01`` -> ``wt01``; a nested
``/farm/wt01`` -> ``farm_wt01``). The alarm source is the path between ``fdi/`` and ``/alarm``
with ``/`` as ``_`` (``fdi/imm/gain/alarm`` -> ``imm_gain``); the operator's acknowledgement is
published beside the alarm, on ``fdi/<path>/acknowledge``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from hawt_common.topics import ROTOR_SPEED
from hawt_fdi_common.registry import kinds

NAMESPACE_URI = "urn:hawt:fdi"
PLANT = "WindPowerPlant"
ALARM_FOLDER = "WALM"
MODES_FOLDER = "ModeProbabilities"

# UNECE Recommendation 20 common codes (OPC UA Part 8, EUInformation)
UNECE_URI = "http://www.opcfoundation.org/UA/units/un/cefact"


@dataclass(frozen=True)
class Unit:
    """An engineering unit: UNECE common code, display name and description."""

    code: str
    symbol: str
    description: str

    @property
    def unit_id(self) -> int:
        """The EUInformation UnitId: the code's ASCII bytes as one integer (Part 8, 5.6.3)."""
        value = 0
        for ch in self.code:
            value = (value << 8) | ord(ch)
        return value


RAD_PER_S = Unit("2A", "rad/s", "radian per second")
M_PER_S = Unit("MTS", "m/s", "metre per second")
SECOND = Unit("SEC", "s", "second")
ONE = Unit("C62", "1", "one (dimensionless)")


@dataclass(frozen=True)
class ValueSpec:
    """One physical value: its folder and name under the turbine, its topic, unit and what."""

    folder: str
    name: str
    topic: str  # relative to the turbine namespace
    unit: Unit
    description: str


UNITS = {u.symbol: u for u in (RAD_PER_S, M_PER_S, SECOND, ONE)} | {"-": ONE}


def _estimator_values() -> tuple[ValueSpec, ...]:
    """The values every registered estimator kind shows (its SCADA view, in registry order)."""
    return tuple(
        ValueSpec("FDI", v.name, v.topic.name, UNITS[v.topic.unit], v.description)
        for k in kinds()
        for v in k.scada_values
    )


VALUES: tuple[ValueSpec, ...] = (
    ValueSpec("WROT", "RotSpd", ROTOR_SPEED.name, RAD_PER_S, "measured rotor speed"),
    *_estimator_values(),
)
VALUE_BY_TOPIC = {v.topic: v for v in VALUES}
# mode probability topics -> the folder of their bank under FDI/ModeProbabilities
MODE_TOPICS = {k.scada_modes.topic.name: k.scada_modes.name for k in kinds() if k.scada_modes}
# the alarm sources the bridge watches from the start (others are found by discovery)
ALARM_PATHS = tuple(k.scada_path for k in kinds())

# alarm fields under WALM/<source>: name -> (OPC UA built-in type name, unit or None)
ALARM_FIELDS: dict[str, tuple[str, Unit | None]] = {
    "Level": ("Int32", None),  # 0 OK, 1 WARN, 2 ERROR
    "LevelName": ("String", None),
    "FaultType": ("String", None),
    "Estimate": ("Double", None),  # sigma (1) or delay (s): the unit depends on the fault
    "OnsetTime": ("Double", SECOND),  # plant clock
    "Acknowledged": ("Boolean", None),
    "Suppressed": ("UInt32", None),  # chattering changes suppressed (ISA-18.2)
}

_ALARM = re.compile(r"^(/(?:[A-Za-z_][A-Za-z0-9_]*/)*?)fdi/((?:[A-Za-z_][A-Za-z0-9_]*/)+)alarm$")
# registered alarm topics named otherwise (the diagnosis's fdi/diagnosis): name -> source path
_OTHER_ALARMS = {k.alarm.name: k.scada_path for k in kinds() if not k.alarm.name.endswith("/alarm")}


def turbine_name(namespace: str) -> str:
    """The turbine's browse name: the namespace without slashes ('/wt01' -> 'wt01')."""
    name = namespace.strip("/").replace("/", "_")
    return name or "root"


def parse_alarm_topic(topic: str) -> tuple[str, str, str] | None:
    """(namespace, source, path) of an absolute alarm topic, None if it is not one.

    ``/wt01/fdi/imm/gain/alarm`` -> ``('/wt01', 'imm_gain', 'imm/gain')``."""
    m = _ALARM.match(topic)
    if m is not None:
        namespace, path = m.group(1).rstrip("/") or "/", m.group(2).rstrip("/")
        return namespace, path.replace("/", "_"), path
    for name, path in _OTHER_ALARMS.items():
        head = topic.removesuffix("/" + name)
        if head != topic and (head == "" or re.fullmatch(r"(/[A-Za-z_][A-Za-z0-9_]*)+", head)):
            return head or "/", path.replace("/", "_"), path
    return None


def alarm_topic(path: str) -> str:
    """The alarm topic of a source path, relative to the namespace."""
    other = [name for name, p in _OTHER_ALARMS.items() if p == path]
    return other[0] if other else f"fdi/{path}/alarm"


def acknowledge_topic(path: str) -> str:
    """Where the bridge publishes the operator's acknowledgement (beside the alarm)."""
    return f"fdi/{path}/acknowledge"


def mode_label(label: str) -> str:
    """A mode name as an OPC UA browse name (no '/', '.', ':' or spaces)."""
    cleaned = re.sub(r"[^A-Za-z0-9_=+-]", "_", label.strip())[:64]
    return cleaned or "mode"
