# Robustness campaign (issue 10): `hawt evaluate ros2_ws/config/robustness.yaml [--out DIR] [--jobs N]`.
#
# The default estimators and detectors at every point of the wind, noise and plant envelope; the
# estimators keep the nominal model and R everywhere (the envelope changes the simulator only).
# Per point: 20 seeds x 1800 s fault-free (10 h per estimator), and 20 seeds of each fault with
# the fault at 900 s, after the adaptive detectors have learnt 15 min of their conditions (a
# deployed detector has run for hours when a fault comes; its first 10 min lean on the prior).
# Report: docs/evaluation/robustness.md (python studies/robustness_report.py DIR).
#
# The physical plant (issue 20): `axes` below, whose every combination not excluded is a variant
# cell (named "actuator=...,rotor=...,wind=...,estimator_model=..."), run by the scenarios with
# `axes: true`; report.md's "Per operating point" section (per cell and bin of the local mean
# wind) and operating_points.png; the targets with `cells:` are checked on every matching cell.
# A smoke-sized copy: physical_small.yaml. Syntax: hawt_analysis.axes, hawt_analysis.op_points.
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
axes:                       # the physical plant (docs/physical_plant.md); simulator only but
  actuator:                 # estimator_model, the estimators' delay model
    pade: {overrides: ["actuator.model=pade"]}
    transport: {overrides: ["actuator.model=transport"]}
    second_order: {overrides: ["actuator.model=second_order"]}
  rotor:
    linear: {overrides: ["plant.model=linear"]}
    # on the nonlinear rotor the estimators run scheduled on the operating point they find
    nonlinear: {overrides: ["plant.model=nonlinear", "controller.pitch_min=0.0",
                            "estimator_model.schedule=operating_point"]}
  wind:                     # constant means over full load (rated ~12.3 m/s), a ramp, 10-min steps
    mean_12.5: {overrides: ["wind.mean=12.5"]}
    mean_14.53: {overrides: ["wind.mean=14.53"]}
    mean_16: {overrides: ["wind.mean=16.0"]}
    mean_18: {overrides: ["wind.mean=18.0"]}
    mean_20: {overrides: ["wind.mean=20.0"]}
    mean_22: {overrides: ["wind.mean=22.0"]}
    mean_24: {overrides: ["wind.mean=24.0"]}
    ramp_13_20: {overrides: ["wind.mean=13.0", "wind.mean_profile=[[0,13.0],[1800,20.0]]"]}
    steps_13_19: {overrides: ["wind.mean=13.0",
                              "wind.mean_profile=[[0,13.0],[600,13.0],[600,19.0],[1200,19.0],[1200,16.0],[1800,16.0]]"]}
  estimator_model:
    pade: {overrides: ["estimator_model.actuator=pade"]}
    transport: {overrides: ["estimator_model.actuator=transport"]}
    second_order: {overrides: ["estimator_model.actuator=second_order"]}
exclude:                    # the linear rotor is the design point's linearization: only there
  - {rotor: linear, wind: [mean_12.5, mean_16, mean_18, mean_20, mean_22, mean_24, ramp_13_20, steps_13_19]}
operating_points:
  bin_width: 1.0            # m/s: a sample's local mean wind, binned [k, k + 1)
  wind_axis: wind           # the figure: one line per combination of the other axes
  faults: {gain: gain_abrupt_0.6, delay: delay_abrupt_0.4}
  limits: {bias: 0.1, gain_delay: 10.0, delay_delay: 30.0}   # the figure's dotted lines
scenarios:
  fault_free:
    description: no fault (20 x 1800 s = 10 h per estimator and point)
    duration: 1800.0
    overrides: ["faults.gain.kind=none", "faults.delay.kind=none"]
    estimators: [kf, imm_gain, imm_delay]
    axes: true
  gain_abrupt_0.6:
    description: abrupt gain fault sigma 1 -> 0.6 at t = 900 s (issue 20; the axis cells only)
    overrides: ["faults.gain.kind=abrupt", "faults.gain.value=0.6", "faults.gain.start=900.0", "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
    variants: []
    axes: true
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
    axes: true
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
  # issue 20, per axis cell (hawt_analysis.targets: `cells` selects the cells; {} every cell)
  - {estimator: kf, metric: false_alarms_per_hour, op: "<=", value: 0.1, min_hours: 10.0, cells: {}}
  - {estimator: imm_gain, metric: false_alarms_per_hour, op: "<=", value: 0.1, min_hours: 10.0, cells: {}}
  - {estimator: imm_delay, metric: false_alarms_per_hour, op: "<=", value: 0.1, min_hours: 10.0, cells: {}}
  - {estimator: kf, metric: bias, op: "<=", value: 0.1, cells: {}}
  - {estimator: imm_gain, metric: bias, op: "<=", value: 0.1, cells: {}}
  - {estimator: kf, scenario: gain_abrupt_0.6, metric: median_delay, op: "<=", value: 10.0,
     cells: {actuator: [transport, second_order], wind: [mean_14.53, mean_18]}}
  - {estimator: imm_gain, scenario: gain_abrupt_0.6, metric: median_delay, op: "<=", value: 10.0,
     cells: {actuator: [transport, second_order], wind: [mean_14.53, mean_18]}}
  - {estimator: kf, scenario: gain_abrupt_0.6, metric: missed, op: "<=", value: 0, cells: {}}
  - {estimator: imm_gain, scenario: gain_abrupt_0.6, metric: missed, op: "<=", value: 0, cells: {}}
  - {estimator: imm_delay, scenario: delay_abrupt_0.4, metric: median_delay, op: "<=", value: 30.0,
     cells: {actuator: transport}}
