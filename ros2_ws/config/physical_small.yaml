# The physical-plant campaign (issue 20) reduced to a smoke test: a minute of CPU or less, one
# seed, short runs. `hawt evaluate ros2_ws/config/physical_small.yaml [--out DIR] [--jobs N]`.
# The numbers it gives say nothing (minutes of fault-free time, one fault run per cell); the
# full campaign is robustness.yaml's axes. Same syntax: `axes` (every combination a variant
# cell, minus `exclude`), scenarios with `axes: true`, targets with `cells:`.
name: physical_small
base: default.yaml
seeds: 1
warmup: 30.0                # s at the start of every run excluded from false alarms and bias
axes:
  actuator:
    pade: {overrides: ["actuator.model=pade"]}
    transport: {overrides: ["actuator.model=transport"]}
  rotor:
    linear: {overrides: ["plant.model=linear"]}
    # on the nonlinear rotor the estimators run scheduled on the operating point they find
    nonlinear: {overrides: ["plant.model=nonlinear", "controller.pitch_min=0.0",
                            "estimator_model.schedule=operating_point"]}
  wind:
    mean_14.53: {overrides: ["wind.mean=14.53"]}
    ramp_13_20: {overrides: ["wind.mean=13.0", "wind.mean_profile=[[0,13.0],[240,20.0]]"]}
  estimator_model:
    transport: {overrides: ["estimator_model.actuator=transport"]}
exclude:
  - {rotor: linear, wind: ramp_13_20}   # the linear rotor is the design point's linearization
operating_points:
  bin_width: 1.0            # m/s
  wind_axis: wind
  faults: {gain: gain_abrupt_0.6, delay: delay_abrupt_0.4}
  limits: {bias: 0.1, gain_delay: 10.0, delay_delay: 30.0}   # the figure's dotted lines
scenarios:
  fault_free:
    description: no fault
    duration: 240.0
    overrides: ["faults.gain.kind=none", "faults.delay.kind=none"]
    estimators: [kf, imm_gain, imm_delay]
    axes: true
  gain_abrupt_0.6:
    description: abrupt gain fault sigma 1 -> 0.6 at t = 100 s
    overrides: ["faults.gain.kind=abrupt", "faults.gain.value=0.6", "faults.gain.start=100.0", "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
    axes: true
  delay_abrupt_0.4:
    description: abrupt delay fault T 0.2 s -> 0.4 s at t = 100 s
    overrides: ["faults.gain.kind=none", "faults.delay.kind=abrupt", "faults.delay.value=0.4", "faults.delay.start=100.0"]
    estimators: [imm_delay]
    axes: true
defaults:
  duration: 160.0           # s, for the fault scenarios (60 s after the onset)
targets:                    # issue 20's, per cell
  - {estimator: kf, metric: false_alarms_per_hour, op: "<=", value: 0.1, min_hours: 10.0, cells: {}}
  - {estimator: imm_gain, metric: false_alarms_per_hour, op: "<=", value: 0.1, min_hours: 10.0, cells: {}}
  - {estimator: imm_delay, metric: false_alarms_per_hour, op: "<=", value: 0.1, min_hours: 10.0, cells: {}}
  - {estimator: kf, metric: bias, op: "<=", value: 0.1, cells: {}}
  - {estimator: imm_gain, metric: bias, op: "<=", value: 0.1, cells: {}}
  - {estimator: kf, scenario: gain_abrupt_0.6, metric: median_delay, op: "<=", value: 10.0, cells: {}}
  - {estimator: imm_gain, scenario: gain_abrupt_0.6, metric: median_delay, op: "<=", value: 10.0, cells: {}}
  - {estimator: kf, scenario: gain_abrupt_0.6, metric: missed, op: "<=", value: 0, cells: {rotor: nonlinear}}
  - {estimator: imm_gain, scenario: gain_abrupt_0.6, metric: missed, op: "<=", value: 0, cells: {rotor: nonlinear}}
  - {estimator: imm_delay, scenario: delay_abrupt_0.4, metric: median_delay, op: "<=", value: 30.0, cells: {actuator: transport}}
