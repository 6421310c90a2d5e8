# A short closed-loop circle for studies (config/studies/): 0.5 s at the rest height, a 0.5 s ramp out to
# a 4 mm radius, then two turns of a 2.5 s circle (1-6 s). No tip load of its own: a study adds one
# (`tip_load`). Run it with flop_controller in `position` mode.
name: circle_short
description: 4 mm tip circle at the rest height, two 2.5 s turns after a 0.5 s ramp, 6 s in all
duration: 6.0
rate_hz: 50.0
n_modules: 1
profiles:
  tip_setpoint:
    - {type: step, start: 0.0, value: [0.0, 0.0, 0.0441]}
    - {type: ramp, start: 0.5, duration: 0.5, to: [0.004, 0.0, 0.0441]}
    - {type: circle, start: 1.0, duration: 5.0, center: [0.0, 0.0, 0.0441], radius: 0.004, period: 2.5}
