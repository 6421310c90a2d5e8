# The paper's planar test, open loop in lockstep sim time: the scenario answers every state with the
# pressure of its profile (1 N tip load, input 1 stepped to 150 kPa: an S shape). The static solver
# runs beside it so its answer can be compared with where the driver settles (`flop solve ...`).
name: planar_s_shape
description: planar S shape under a 1 N tip load (paper Sec. V, Fig. 1 and 3), open loop
params_files: [stiff_flop.yaml]
parameters: {use_sim_time: true}
nodes:
  - executable: stiff_flop_driver
    parameters: {use_sim_time: false, publish_clock: true, realtime_factor: 0.0, lockstep: true}
  - executable: flop_static_solver
    parameters: {pressures: [150000.0, 0.0, 0.0], tip_force: [1.0, 0.0, 0.0]}
  - executable: flop_scenario
    parameters: {file: planar_s_shape, start_time: 0.0, lockstep: true}
