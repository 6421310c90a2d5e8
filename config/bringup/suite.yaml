# The whole suite in real time: driver, controller (tip position), observer and static solver, with
# the circle-and-load-step scenario; the run ends when the scenario does (18 s).
name: suite
description: real time, closed-loop 4 mm circle with a 0.15 N tip-load step
params_files: [stiff_flop.yaml]
nodes:
  - executable: stiff_flop_driver
    parameters: {initial_pressure: 75000.0}  # at rest under the controller's common mode
  - executable: flop_controller
    # real time: flop_ros.nodes.control_loop.REALTIME_GAINS (poles at 20 rad/s, no axial damping)
    parameters: {mode: position, kp: 1200.0, kd: 60.0, ki: 8000.0, axial_damping: 0.0}
    params_files: [controller.yaml]
  - executable: flop_observer
    params_files: [observer.yaml]
  - executable: flop_static_solver
  - executable: flop_scenario
    parameters: {file: circle_load_step, lookahead: 0.1}
