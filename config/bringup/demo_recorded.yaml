# `make demo`: the lockstep suite (driver, controller, observer, static solver) on the feasible circle
# with a tip-load step (circle_load_step: a 4 mm circle, 0.15 N lateral load from 6 s, a 4 s hold),
# recorded by flop_recorder (zstd MCAP; bags/ by default, `--record DIR` names the bag; bags/demo_circle
# is one such run). The run ends
# with the scenario; then `flop_analyze BAG` prints the metrics and writes the plots.
name: demo_recorded
description: lockstep sim time, closed-loop circle with a tip-load step, recorded to MCAP
params_files: [stiff_flop.yaml]
parameters: {use_sim_time: true}
# every topic of the suite but /markers (the backbone Path carries the shape): a bag of ~2 MB
record:
  compression: zstd
  topics: [/clock, /tip_pose, /state, /tip_setpoint, /pressure_command, /applied_pressure, /applied_wrench,
           /external_wrench, /estimated_wrench, /wrench_setpoint, /backbone, /diagnostics,
           /flop_static_solver/equilibrium/tip_pose, /flop_static_solver/equilibrium/backbone]
nodes:
  - executable: stiff_flop_driver
    # starts at rest under the controller's common mode (75 kPa): the loop starts without a pressure step
    parameters: {use_sim_time: false, publish_clock: true, realtime_factor: 0.0, lockstep: true,
                 initial_pressure: 75000.0}
  - executable: flop_controller
    parameters: {mode: position, lockstep: true}
    params_files: [controller.yaml]
  - executable: flop_observer
    params_files: [observer.yaml]
  - executable: flop_static_solver
  - executable: flop_scenario
    # setpoints sent 0.5 s ahead (stamped; the controller applies them at their stamps): a scenario process
    # starved for a moment on a loaded machine leaves no gap in the setpoint
    parameters: {file: circle_load_step, start_time: 0.0, lookahead: 0.5}
