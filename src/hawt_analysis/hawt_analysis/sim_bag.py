"""Write an offline closed-loop run as a bag with the live graph's topics (no ROS needed).

The messages carry what the plant and controller nodes would publish for the same run: the
measurements, the command, the applied pitch and the truth, with log time = sample time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hawt_bag import BagWriter
from hawt_bag.cdr import encode_clock, encode_float64, encode_imu, encode_joint_state
from hawt_controller.closed_loop import Run

from hawt_common import topics as T


def write_run_bag(run: Run, path: str | Path, cfg: dict[str, Any] | None = None) -> Path:
    cfg = cfg or run.cfg
    ns = cfg["namespace"]
    var = cfg["noise"]["std_acceleration"] ** 2 if cfg["noise"]["enabled"] else 0.0
    cov = (var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 0.0)
    unmeasured = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    names = {
        t: T.resolve(ns, t)
        for t in (
            T.ROTOR_SPEED,
            T.TOWER_ACCELERATION,
            T.PITCH_COMMAND,
            T.PITCH_APPLIED,
            T.TRUTH_WIND,
            T.TRUTH_GAIN,
            T.TRUTH_DELAY,
        )
    }
    path = Path(path)
    with BagWriter(path) as w:
        w.add_topic("/clock", T.CLOCK.type, T.CLOCK.qos)
        for t, name in names.items():
            w.add_topic(name, t.type, t.qos)
        for k, stamp in enumerate(run.stamps_ns.tolist()):
            w.write("/clock", stamp, encode_clock(stamp))
            w.write(names[T.TRUTH_WIND], stamp, encode_float64(float(run["wind_speed"][k])))
            w.write(names[T.TRUTH_GAIN], stamp, encode_float64(float(run["pitch_gain"][k])))
            w.write(names[T.TRUTH_DELAY], stamp, encode_float64(float(run["pitch_delay"][k])))
            w.write(
                names[T.ROTOR_SPEED],
                stamp,
                encode_joint_state(
                    stamp, "", [T.ROTOR_JOINT], velocity=[float(run["rotor_speed"][k])]
                ),
            )
            w.write(
                names[T.PITCH_COMMAND],
                stamp,
                encode_joint_state(
                    stamp, "", [T.PITCH_JOINT], position=[float(run["pitch_command"][k])]
                ),
            )
            w.write(
                names[T.PITCH_APPLIED],
                stamp,
                encode_joint_state(
                    stamp, "", [T.PITCH_JOINT], position=[float(run["pitch_applied"][k])]
                ),
            )
            acc = (float(run["acc_nodding"][k]), float(run["acc_naying"][k]), 0.0)
            w.write(
                names[T.TOWER_ACCELERATION],
                stamp,
                encode_imu(
                    stamp,
                    T.TOWER_FRAME,
                    acc,
                    cov,
                    orientation_covariance=unmeasured,
                    angular_velocity_covariance=unmeasured,
                ),
            )
    return path
