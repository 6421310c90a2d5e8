# The paper's general 3D motion of one module (Sec. V, Fig. 4a-d; run it with the 3D-test values of
# Table I, as config/bringup/module_3d.yaml does). Open loop: the three inputs ramp to a 60 kPa common
# pressure and on to the sines' starting values; then each follows a 60 kPa sine about 60 kPa at
# 0.25 Hz, 120 degrees apart, so the tip sweeps round the axis (two turns) while the module stays
# elongated; then they ramp back to 60 kPa each.
name: module_3d
description: one module, inputs 120 degrees out of phase (tip sweeps round the axis)
duration: 14.0
rate_hz: 50.0
n_modules: 1
profiles:
  pressure_command:
    - {type: ramp, start: 0.0, duration: 2.0, from: [0.0, 0.0, 0.0], to: [60000.0, 60000.0, 60000.0]}
    - {type: ramp, start: 2.0, duration: 2.0, to: [60000.0, 111961.52, 8038.48]}
    - {type: sine, start: 4.0, duration: 8.0, offset: [60000.0, 60000.0, 60000.0],
       amplitude: [60000.0, 60000.0, 60000.0], frequency: 0.25,
       phase: [0.0, 2.0943951, -2.0943951]}
    - {type: ramp, start: 12.0, duration: 1.0, to: [60000.0, 60000.0, 60000.0]}
