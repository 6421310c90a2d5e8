# Controller robustness map: how the lockstep suite's position controller (config/controller.yaml, its
# model at 0.95 E) tracks the 4 mm circle when the arm is off its nominal parameters and loaded.
#   flop_sweep config/studies/robustness.yaml --workers 2     (45 runs of 6 s; ~1-2 min on 2 cores)
# Factors: the arm's Young's modulus +-20 % (the controller keeps its model), the Kelvin-Voigt retardation
# time (the suite's material damping) x0.5-2, a constant lateral tip load (+x) of 0-0.4 N from the start,
# unknown to the controller.
# Rerun it when the closed-loop issue (16) changes the controller: the table keys on every input.
name: robustness
description: circle tracking against stiffness +-20 %, damping x0.5-2 and a 0-0.4 N tip load
run:
  backend: model
  scenario: circle_short
  settle: 1.0
  timeout: 120.0
factors:
  youngs_modulus: {values: [0.8, 0.9, 1.0, 1.1, 1.2], relative: true}
  retardation_time: {values: [0.5, 1.0, 2.0], relative: true}
  tip_load: {values: [0.0, 0.2, 0.4]}
design:
  kind: grid
outputs:
  plots:
    - {metric: tracking_rms_m, x: youngs_modulus}
    - {metric: tracking_rms_m, x: tip_load}
    - {metric: tracking_rms_m, x: youngs_modulus, y: tip_load}
    - {metric: tracking_max_m, x: youngs_modulus, y: retardation_time}
    - {metric: force_error_rms_n, x: youngs_modulus, y: tip_load}
    - {metric: command_at_max_fraction, x: youngs_modulus, y: tip_load}
