# Robustness campaign (issue 10): `hawt evaluate ros2_ws/config/robustness.yaml [--out DIR] [--jobs N]`.
#
# The default estimators and detectors at every point of the wind, noise and plant envelope; the
# estimators keep the nominal model and R everywhere (the envelope changes the simulator only).
# Per point: 20 seeds x 1800 s fault-free (10 h per estimator), and 20 seeds of each fault with
# the fault at 900 s, after the adaptive detectors have learnt 15 min of their conditions (a
# deployed detector has run for hours when a fault comes; its first 10 min lean on the prior).
# Report: docs/evaluation/robustness.md (python studies/robustness_report.py DIR).
name: robustness
base: default.yaml
seeds: 20
warmup: 60.0                # s at the start of every run excluded from false alarms
variants:
  default: {overrides: []}
  ti_0.05: {overrides: ["wind.turbulence_intensity=0.05"]}
  ti_0.15: {overrides: ["wind.turbulence_intensity=0.15"]}
  ti_0.25: {overrides: ["wind.turbulence_intensity=0.25"]}
  rotor_avg_0: {overrides: ["wind.rotor_averaging=0.0"]}
  rotor_avg_0.5: {overrides: ["wind.rotor_averaging=0.5"]}
  p3_0.1: {overrides: ["wind.p3_fraction=0.1"]}
  eog_5min: {overrides: ["wind.eog_period=300.0"]}
  von_karman: {overrides: ["wind.spectrum=von_karman"]}
  noise_x2: {overrides: ["noise.scale=2.0"]}
  dCq_dtheta_+10: {overrides: ["plant_error.dCq_dtheta=0.1"]}
  dCq_dtheta_-10: {overrides: ["plant_error.dCq_dtheta=-0.1"]}
  c_t_+10: {overrides: ["plant_error.c_t=0.1"]}
  c_t_-10: {overrides: ["plant_error.c_t=-0.1"]}
  J_r_+10: {overrides: ["plant_error.J_r=0.1"]}
  J_r_-10: {overrides: ["plant_error.J_r=-0.1"]}
  c_d_+10: {overrides: ["plant_error.c_d=0.1"]}
  c_d_-10: {overrides: ["plant_error.c_d=-0.1"]}
scenarios:
  fault_free:
    description: no fault (20 x 1800 s = 10 h per estimator and point)
    duration: 1800.0
    overrides: ["faults.gain.kind=none", "faults.delay.kind=none"]
    estimators: [kf, imm_gain, imm_delay]
  gain_abrupt_0.67:
    description: abrupt gain fault sigma 1 -> 2/3 at t = 900 s
    overrides: ["faults.gain.kind=abrupt", "faults.gain.value=0.6666666666666666", "faults.gain.start=900.0", "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
  gain_abrupt_0.5:
    description: abrupt gain fault sigma 1 -> 1/2 at t = 900 s
    overrides: ["faults.gain.kind=abrupt", "faults.gain.value=0.5", "faults.gain.start=900.0", "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
  gain_incipient:
    description: incipient gain drift sigma 1 -> 2/3 over 60 s from t = 900 s
    overrides: ["faults.gain.kind=incipient", "faults.gain.value=0.6666666666666666", "faults.gain.start=900.0", "faults.gain.ramp=60.0",
                "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
  delay_abrupt_0.4:
    description: abrupt delay fault T 0.2 s -> 0.4 s at t = 900 s
    overrides: ["faults.gain.kind=none", "faults.delay.kind=abrupt", "faults.delay.value=0.4", "faults.delay.start=900.0"]
    estimators: [imm_delay]
defaults:
  duration: 1100.0          # s, for the fault scenarios (200 s after the onset)
targets:
  - {estimator: kf, scenario: gain_abrupt_0.67, metric: median_delay, op: "<=", value: 3.0}
  - {estimator: imm_gain, scenario: gain_abrupt_0.67, metric: median_delay, op: "<=", value: 2.0}
  - {estimator: kf, scenario: gain_abrupt_0.67, metric: missed, op: "<=", value: 0}
  - {estimator: imm_gain, scenario: gain_abrupt_0.67, metric: missed, op: "<=", value: 0}
  - {estimator: imm_delay, scenario: delay_abrupt_0.4, metric: median_delay, op: "<=", value: 20.0}
  - {estimator: imm_delay, scenario: delay_abrupt_0.4, metric: isolated, op: ">=", value: 1.0}
  - {estimator: kf, metric: false_alarms, op: "<=", value: 0, min_hours: 10.0}
  - {estimator: imm_gain, metric: false_alarms, op: "<=", value: 0, min_hours: 10.0}
  - {estimator: imm_delay, metric: false_alarms, op: "<=", value: 0, min_hours: 10.0}
