# The paper's two-module manipulator (Sec. V, Fig. 4e): needs `n_modules: 2` (config/bringup/two_modules.yaml).
# Open loop: module 0 bends toward -x (its input 1 at 120 kPa), module 1 toward its input 2 at 120 kPa;
# a 0.5 N tip load in +x is stepped on at 4 s; from 6 s module 1's inputs sweep (sines 120 degrees
# apart) so the distal module circles on top of the bent proximal one.
name: two_modules
description: two modules bent in different planes, 0.5 N tip-load step, distal module sweeping
duration: 16.0
rate_hz: 50.0
n_modules: 2
profiles:
  pressure_command:
    - {type: ramp, start: 0.0, duration: 2.0, from: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
       to: [120000.0, 0.0, 0.0, 0.0, 120000.0, 0.0]}
    - {type: ramp, start: 4.5, duration: 1.5, to: [120000.0, 0.0, 0.0, 60000.0, 111961.52, 8038.48]}
    - {type: sine, start: 6.0, duration: 8.0, offset: [120000.0, 0.0, 0.0, 60000.0, 60000.0, 60000.0],
       amplitude: [0.0, 0.0, 0.0, 60000.0, 60000.0, 60000.0], frequency: 0.25,
       phase: [0.0, 0.0, 0.0, 0.0, 2.0943951, -2.0943951]}
  external_wrench:
    - {type: step, start: 0.0, value: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
    - {type: step, start: 4.0, value: [0.5, 0.0, 0.0, 0.0, 0.0, 0.0]}
