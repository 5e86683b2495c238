# Small campaign for the test suite: a few seeds, short runs (a few seconds in total).
name: small
base: default.yaml
seeds: 2
warmup: 0.0
variants:
  standard: {overrides: []}
  no_noise: {overrides: ["noise.enabled=false"], seeds: 1}
scenarios:
  fault_free:
    description: no fault
    duration: 120.0
    overrides: ["faults.gain.kind=none", "faults.delay.kind=none"]
    estimators: [kf, imm_gain, imm_delay]
  gain_abrupt_0.67:
    description: abrupt gain fault sigma 1 -> 2/3 at t = 30 s
    overrides: ["faults.gain.kind=abrupt", "faults.gain.value=0.6666666666666666", "faults.gain.start=30.0", "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
  gain_intermittent:
    description: intermittent gain fault sigma = 2/3 in [30 s, 50 s)
    overrides: ["faults.gain.kind=intermittent", "faults.gain.value=0.6666666666666666", "faults.gain.start=30.0", "faults.gain.end=50.0",
                "faults.delay.kind=none"]
    estimators: [kf, imm_gain]
    variants: [standard]
  delay_abrupt_0.4:
    description: abrupt delay fault T 0.2 s -> 0.4 s at t = 30 s
    duration: 90.0
    overrides: ["faults.gain.kind=none", "faults.delay.kind=abrupt", "faults.delay.value=0.4", "faults.delay.start=30.0"]
    estimators: [imm_delay]
    variants: [standard]
defaults:
  duration: 80.0
sweep:
  kf: {thresholds: [0.7, 0.8], holds: [0.0, 0.5]}
  imm: {thresholds: [0.8, 0.9], holds: [0.5, 1.0]}
  delay_scenario: {kf: gain_abrupt_0.67, imm_gain: gain_abrupt_0.67, imm_delay: delay_abrupt_0.4}
targets:
  - {estimator: kf, scenario: gain_abrupt_0.67, metric: median_delay, op: "<=", value: 2.0}
  - {estimator: imm_gain, scenario: gain_abrupt_0.67, metric: missed, op: "<=", value: 0}
  - {estimator: imm_delay, scenario: delay_abrupt_0.4, metric: isolated, op: ">=", value: 1.0}
  - {estimator: kf, metric: false_alarms, op: "<=", value: 0, min_hours: 50.0}
