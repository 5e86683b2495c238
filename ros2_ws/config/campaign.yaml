# Evaluation campaign: `hawt evaluate ros2_ws/config/campaign.yaml [--out DIR] [--jobs N]`.
#
# Every run is one seeded closed-loop simulation (hawt_controller.closed_loop.simulate) of the
# base scenario with the scenario's and the variant's overrides; the listed estimators run on it
# sample by sample with the same cores as the nodes. Seeds 1..seeds (or an explicit list).
# Estimators: kf, imm_gain, imm_delay. Full cost on 2 cores: about 25-35 min.
name: default
base: default.yaml          # scenario file, relative to this file (null: built-in defaults)
seeds: 20                   # wind/noise seeds per scenario and variant (1..20)
warmup: 0.0                 # s at the start of every run excluded from false alarms and VAF
variants:
  standard: {overrides: []}                       # standard measurement noise
  no_noise: {overrides: ["noise.enabled=false"], seeds: 3, max_duration: 1800.0}
scenarios:
  fault_free:
    description: no fault, long runs (20 x 2.5 h = 50 h per estimator)
    duration: 9000.0
    overrides: ["faults.gain.kind=none", "faults.delay.kind=none"]
    estimators: [kf, imm_gain, imm_delay]
  gain_abrupt_0.67:
    description: abrupt gain fault sigma 1 -> 2/3 at t = 150 s
    overrides: ["faults.gain.kind=abrupt", "faults.gain.value=0.6666666666666666", "faults.gain.start=150.0", "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
  gain_abrupt_0.5:
    description: abrupt gain fault sigma 1 -> 1/2 at t = 150 s
    overrides: ["faults.gain.kind=abrupt", "faults.gain.value=0.5", "faults.gain.start=150.0", "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
  gain_abrupt_0.33:
    description: abrupt gain fault sigma 1 -> 1/3 at t = 150 s
    overrides: ["faults.gain.kind=abrupt", "faults.gain.value=0.3333333333333333", "faults.gain.start=150.0", "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
  gain_incipient:
    description: incipient gain drift sigma 1 -> 2/3 over 60 s from t = 150 s
    overrides: ["faults.gain.kind=incipient", "faults.gain.value=0.6666666666666666", "faults.gain.start=150.0", "faults.gain.ramp=60.0",
                "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
  gain_intermittent:
    description: intermittent gain fault sigma = 2/3 in [150 s, 200 s)
    overrides: ["faults.gain.kind=intermittent", "faults.gain.value=0.6666666666666666", "faults.gain.start=150.0", "faults.gain.end=200.0",
                "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
  delay_abrupt_0.3:
    description: abrupt delay fault T 0.2 s -> 0.3 s at t = 150 s
    overrides: ["faults.gain.kind=none", "faults.delay.kind=abrupt", "faults.delay.value=0.3", "faults.delay.start=150.0"]
    estimators: [imm_delay]
  delay_abrupt_0.4:
    description: abrupt delay fault T 0.2 s -> 0.4 s at t = 150 s
    overrides: ["faults.gain.kind=none", "faults.delay.kind=abrupt", "faults.delay.value=0.4", "faults.delay.start=150.0"]
    estimators: [imm_delay]
defaults:
  duration: 300.0           # s, for scenarios without their own
# Offline sweep of the detection rule on the stored statistic (sigma_hat for the KF, 1 - mu_nominal
# for the IMMs): false alarms per hour (all fault-free time, standard noise) vs median detection delay.
sweep:
  kf: {thresholds: [0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9], holds: [0.0, 0.5, 1.0, 2.0, 5.0]}
  imm: {thresholds: [0.5, 0.7, 0.8, 0.9, 0.95, 0.99], holds: [0.0, 0.5, 1.0, 2.0, 5.0]}
  delay_scenario: {kf: gain_abrupt_0.67, imm_gain: gain_abrupt_0.67, imm_delay: delay_abrupt_0.4}
# Targets of the issue. metric: median_delay (missed runs count as infinite), missed, isolated
# (fraction of detected runs whose most likely mode at the alarm is the true one), false_alarms
# (all fault-free time under standard noise, with min_hours of it required).
targets:
  - {estimator: kf, scenario: gain_abrupt_0.67, metric: median_delay, op: "<=", value: 2.0}
  - {estimator: kf, scenario: gain_abrupt_0.67, metric: missed, op: "<=", value: 0}
  - {estimator: imm_gain, scenario: gain_abrupt_0.67, metric: median_delay, op: "<=", value: 1.0}
  - {estimator: imm_gain, scenario: gain_abrupt_0.67, metric: missed, op: "<=", value: 0}
  - {estimator: imm_delay, scenario: delay_abrupt_0.4, metric: median_delay, op: "<=", value: 20.0}
  - {estimator: imm_delay, scenario: delay_abrupt_0.4, metric: isolated, op: ">=", value: 1.0}
  - {estimator: kf, metric: false_alarms, op: "<=", value: 0, min_hours: 50.0}
  - {estimator: imm_gain, metric: false_alarms, op: "<=", value: 0, min_hours: 50.0}
  - {estimator: imm_delay, metric: false_alarms, op: "<=", value: 0, min_hours: 50.0}
