# A feasible closed-loop circle with a tip-load step (run it with flop_controller in `position` mode).
# The setpoint holds the rest height, moves out to the circle, runs three turns of a 4 mm circle
# (4 s per turn, 2-14 s) and holds its end point for the last 4 s. At t = 6 s a 0.15 N lateral tip
# load (+x) is switched on and stays on: the controller keeps tracking through the step, and the
# observer's `estimated_wrench` rises to ~0.15 N in x. In the final hold the arm rests where the
# static solver puts it for the applied pressures and load.
name: circle_load_step
description: 4 mm tip circle at the rest height, 0.15 N lateral tip-load step at 6 s, 4 s hold at the end
duration: 18.0
rate_hz: 50.0
n_modules: 1
profiles:
  tip_setpoint:
    - {type: step, start: 0.0, value: [0.0, 0.0, 0.0441]}
    - {type: ramp, start: 1.0, duration: 1.0, to: [0.004, 0.0, 0.0441]}
    - {type: circle, start: 2.0, duration: 12.0, center: [0.0, 0.0, 0.0441], radius: 0.004, period: 4.0}
  external_wrench:
    - {type: step, start: 0.0, value: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
    - {type: step, start: 6.0, value: [0.15, 0.0, 0.0, 0.0, 0.0, 0.0]}
