# The suite in sim time: the driver owns /clock (realtime_factor 2: twice as fast as the wall clock
# when the CPU allows), every other node follows it (use_sim_time). Same scenario as suite.yaml.
name: sim_time
description: sim time at 2x, closed-loop circle with a tip-load step
params_files: [stiff_flop.yaml]
parameters: {use_sim_time: true}
nodes:
  - executable: stiff_flop_driver
    parameters: {use_sim_time: false, publish_clock: true, realtime_factor: 2.0, initial_pressure: 75000.0}
  - executable: flop_controller
    # the controller's defaults: the same gains as lockstep (the law predicts across the period of delay)
    parameters: {mode: position}
    params_files: [controller.yaml]
  - executable: flop_observer
    params_files: [observer.yaml]
  - executable: flop_static_solver
  - executable: flop_scenario
    parameters: {file: circle_load_step, start_time: 0.0, lookahead: 0.1}
