"""The measurements and commands an estimator can read, one record each.

An estimator kind declares the inputs of its ``advance()`` in order
(:attr:`~hawt_fdi_common.registry.EstimatorKind.inputs`); the live node subscribes to their
topics, bag replay decodes them, and the pairer pairs them by stamp, all from these records.
Two inputs may share a topic: the generator speed is the second joint of the rotor-speed message.

What a message without the input's joint gives:
- ``inf`` for the contract's own inputs (a wrong joint name): the estimators' guard refuses it as
  implausible (``input_invalid``), live and in replay alike;
- NaN for a sensor that not every turbine or bag has (the generator speed of an older bag):
  absent, never failed.

A bag without the topic of an optional input replays with that input NaN throughout.

Example:
    >>> [i.name for i in CORE_INPUTS]
    ['rotor_speed', 'acc_nodding', 'pitch_command']
    >>> [(t.name, [i.name for i in ins]) for t, ins in by_topic(INPUTS)][0]
    ('measurements/rotor_speed', ['rotor_speed', 'generator_speed'])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hawt_common.topics import Topic

from hawt_common import topics as T

POSITION, VELOCITY = 0, 1  # JointState fields, as hawt_bag.cdr_batch.joint_state_field reads them


@dataclass(frozen=True)
class Input:
    """One input: its topic, where in the message it lies, and what its absence gives."""

    name: str  # the argument of advance()
    topic: Topic
    joint: str | None  # the JointState joint; None: the Imu's linear_acceleration.x
    field: int  # POSITION or VELOCITY (JointState)
    absent: float  # a message without the joint (or an Imu in another frame): inf or NaN
    required: bool  # a bag without the topic cannot be replayed (else the input is NaN)
    description: str


ROTOR_SPEED = Input("rotor_speed", T.ROTOR_SPEED, T.ROTOR_JOINT, VELOCITY, math.inf, True,
                    "measured rotor speed [rad/s]")  # fmt: skip
GENERATOR_SPEED = Input("generator_speed", T.ROTOR_SPEED, T.GENERATOR_JOINT, VELOCITY, math.nan,
                        False, "measured generator speed on the slow shaft [rad/s]")  # fmt: skip
ACC_NODDING = Input("acc_nodding", T.TOWER_ACCELERATION, None, 0, math.inf, True,
                    "measured tower-top nodding acceleration [m/s^2]")  # fmt: skip
PITCH_COMMAND = Input("pitch_command", T.PITCH_COMMAND, T.PITCH_JOINT, POSITION, math.inf, True,
                      "the controller's pitch command [rad]")  # fmt: skip
PITCH_ANGLE = Input("pitch_angle", T.PITCH_ANGLE, T.PITCH_JOINT, POSITION, math.inf, False,
                    "measured blade pitch [rad]")  # fmt: skip

INPUTS = (ROTOR_SPEED, GENERATOR_SPEED, ACC_NODDING, PITCH_COMMAND, PITCH_ANGLE)
# the thesis's three, the advance() of every sigma estimator and IMM bank
CORE_INPUTS = (ROTOR_SPEED, ACC_NODDING, PITCH_COMMAND)


def by_topic(inputs: tuple[Input, ...]) -> list[tuple[Topic, list[Input]]]:
    """The inputs grouped by their topic, topics in the order of their first input."""
    groups: dict[str, tuple[Topic, list[Input]]] = {}
    for inp in inputs:
        groups.setdefault(inp.topic.name, (inp.topic, []))[1].append(inp)
    return list(groups.values())


def probe_value(inp: Input, omega: float, theta: float) -> float:
    """A plausible value of ``inp`` at the operating point (rotor speed ``omega``, pitch
    ``theta``): what :func:`~hawt_fdi_common.estimator.warm_up` steps an estimator with."""
    if inp.topic.unit == "rad/s":
        return omega
    if inp.topic.unit == "rad":
        return theta
    return 0.0
