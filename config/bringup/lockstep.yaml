# The suite in lockstep: the driver advances one control period only when the controller's command
# for that period has arrived, as fast as the loop computes; deterministic closed loop, sim time.
name: lockstep
description: lockstep sim time, closed-loop circle with a tip-load step, as fast as it computes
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
    parameters: {file: circle_load_step, start_time: 0.0, lookahead: 0.5}
