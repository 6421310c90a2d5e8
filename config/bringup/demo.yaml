# The suite demo's run (flop_suite_demo): the lockstep suite on the circle-and-load-step scenario,
# except that the scenario keeps holding its last setpoint at its end, so the demo can ask the static
# solver about the final rest before it stops the run itself.
name: demo
description: lockstep sim time, closed-loop circle with a tip-load step, stopped by flop_suite_demo
params_files: [stiff_flop.yaml]
parameters: {use_sim_time: true}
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
    parameters: {file: circle_load_step, start_time: 0.0, exit_at_end: false, lookahead: 0.5}
