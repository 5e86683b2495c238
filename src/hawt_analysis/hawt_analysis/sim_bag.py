"""Write an offline closed-loop run as a bag with the live graph's topics (no ROS needed).

The messages carry what the plant and controller nodes would publish for the same run: the
measurements, the command, the applied pitch and the truth, with log time = sample time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hawt_bag.cdr import encode_clock, encode_float64, encode_imu, encode_joint_state
from hawt_controller.closed_loop import Run

from hawt_bag import BagWriter
from hawt_common import topics as T

_TOPICS = (
    T.ROTOR_SPEED,
    T.TOWER_ACCELERATION,
    T.PITCH_ANGLE,
    T.PITCH_COMMAND,
    T.PITCH_APPLIED,
    T.TRUTH_WIND,
    T.TRUTH_GAIN,
    T.TRUTH_DELAY,
)


def write_run_bag(run: Run, path: str | Path, cfg: dict[str, Any] | None = None) -> Path:
    """Write ``run`` as a bag at ``path`` (a new directory); returns ``path``."""
    cfg = cfg or run.cfg
    excited = cfg["controller"]["excitation"]["kind"] != "none"  # + control/excitation, last
    names = {t: T.resolve(cfg["namespace"], t) for t in (*_TOPICS, *([T.EXCITATION] * excited))}
    path = Path(path)
    with BagWriter(path) as w:
        w.add_topic("/clock", T.CLOCK.type, T.CLOCK.qos)
        for t, name in names.items():
            w.add_topic(name, t.type, t.qos)
        for k, stamp in enumerate(run.stamps_ns.tolist()):
            w.write("/clock", stamp, encode_clock(stamp))
            for t, data in _sample_messages(run, k, stamp, cfg):
                w.write(names[t], stamp, data)
            if excited:
                r = float(run["excitation"][k])
                w.write(names[T.EXCITATION], stamp, encode_joint_state(
                    stamp, "", [T.PITCH_JOINT], position=[r]))  # fmt: skip
    return path


def _sample_messages(run: Run, k: int, stamp: int, cfg: dict[str, Any]) -> list[tuple[Any, bytes]]:
    """(topic, CDR) of sample ``k`` as the plant and controller nodes publish them, in the order
    the bag has always held them."""
    var = cfg["noise"]["std_acceleration"] ** 2 if cfg["noise"]["enabled"] else 0.0
    cov = (var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 0.0)
    unmeasured = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    acc = (float(run["acc_nodding"][k]), float(run["acc_naying"][k]), 0.0)

    def joint(name: str, **values: list[float]) -> bytes:
        return encode_joint_state(stamp, "", [name], **values)

    return [
        (T.TRUTH_WIND, encode_float64(float(run["wind_speed"][k]))),
        (T.TRUTH_GAIN, encode_float64(float(run["pitch_gain"][k]))),
        (T.TRUTH_DELAY, encode_float64(float(run["pitch_delay"][k]))),
        (T.ROTOR_SPEED, encode_joint_state(stamp, "", [T.ROTOR_JOINT, T.GENERATOR_JOINT],
                                           velocity=[float(run["rotor_speed"][k]),
                                                     float(run["generator_speed"][k])])),
        (T.PITCH_COMMAND, joint(T.PITCH_JOINT, position=[float(run["pitch_command"][k])])),
        (T.PITCH_APPLIED, joint(T.PITCH_JOINT, position=[float(run["pitch_applied"][k])])),
        (
            T.TOWER_ACCELERATION,
            encode_imu(
                stamp,
                T.TOWER_FRAME,
                acc,
                cov,
                orientation_covariance=unmeasured,
                angular_velocity_covariance=unmeasured,
            ),
        ),
        (T.PITCH_ANGLE, joint(T.PITCH_JOINT, position=[float(run["pitch_angle"][k])])),
    ]
