# The paper's two-module manipulator, open loop in lockstep sim time (n_modules: 2 for every node).
name: two_modules
description: two modules bent in different planes with a tip-load step (paper Sec. V, Fig. 4e), open loop
params_files: [stiff_flop.yaml]
parameters: {use_sim_time: true, n_modules: 2}
nodes:
  - executable: stiff_flop_driver
    parameters: {use_sim_time: false, publish_clock: true, realtime_factor: 0.0, lockstep: true}
  - executable: flop_static_solver
  - executable: flop_scenario
    parameters: {file: two_modules, start_time: 0.0, lockstep: true}
