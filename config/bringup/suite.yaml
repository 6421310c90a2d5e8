# The whole suite in real time: driver, controller (tip position), observer and static solver, with
# the circle-and-load-step scenario; the run ends when the scenario does (18 s).
name: suite
description: real time, closed-loop 4 mm circle with a 0.15 N tip-load step
params_files: [stiff_flop.yaml]
nodes:
  - executable: stiff_flop_driver
    parameters: {initial_pressure: 75000.0}  # at rest under the controller's common mode
  - executable: flop_controller
    # the controller's defaults: the same gains as lockstep (the law predicts across the period of delay)
    parameters: {mode: position}
    params_files: [controller.yaml]
  - executable: flop_observer
    params_files: [observer.yaml]
  - executable: flop_static_solver
  - executable: flop_scenario
    parameters: {file: circle_load_step, lookahead: 0.1}
