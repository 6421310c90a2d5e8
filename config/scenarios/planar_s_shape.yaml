# The paper's planar test (Sec. V, Fig. 1 and 3): one module under an extensive lateral tip load.
# Open loop: a 1 N tip load in +x is ramped on, then input 1 (which bends the tip toward -x) is
# pressurised in steps of 50 kPa. At 150 kPa against 1 N the backbone is a double curve ("S" shape):
# it leaves the base bending toward +x and turns back toward -x near the tip.
name: planar_s_shape
description: 1 N lateral tip load, input 1 stepped 0-50-100-150 kPa (S shape at 150 kPa)
duration: 10.0
rate_hz: 50.0
n_modules: 1
profiles:
  external_wrench:
    - {type: ramp, start: 0.0, duration: 1.0, from: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], to: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
  pressure_command:
    - {type: step, start: 0.0, value: [0.0, 0.0, 0.0]}
    - {type: step, start: 2.0, value: [50000.0, 0.0, 0.0]}
    - {type: step, start: 4.0, value: [100000.0, 0.0, 0.0]}
    - {type: step, start: 6.0, value: [150000.0, 0.0, 0.0]}
