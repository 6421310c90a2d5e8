# The suite in real time for watching and driving it (make demo-live, with flop_bringup --view): as
# suite.yaml, but the run goes on after the circle-and-load-step scenario (18 s) ends, so the setpoint
# handle, the sliders and the mode of the web cockpit take over; Ctrl-C ends the run.
name: live
description: real time, closed-loop circle then hold, driven from the web cockpit
params_files: [stiff_flop.yaml]
nodes:
  - executable: stiff_flop_driver
    parameters: {initial_pressure: 75000.0}  # at rest under the controller's common mode
  - executable: flop_controller
    parameters: {mode: position, kp: 1200.0, kd: 60.0, ki: 8000.0, axial_damping: 0.0}
    params_files: [controller.yaml]
  - executable: flop_observer
    params_files: [observer.yaml]
  - executable: flop_static_solver
  - executable: flop_scenario
    parameters: {file: circle_load_step, lookahead: 0.1, exit_at_end: false}
