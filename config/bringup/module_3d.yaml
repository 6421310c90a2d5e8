# The paper's 3D motion of one module, open loop in lockstep sim time, with Table I's 3D-test values
# (outer radius 12 mm, chamber offset 9 mm, end cap 2 g).
name: module_3d
description: 3D motion of one module (paper Sec. V, Fig. 4a-d), open loop
params_files: [stiff_flop.yaml]
parameters: {use_sim_time: true, outer_radius: 0.012, chamber_offset: 0.009, tip_mass: 0.002}
nodes:
  - executable: stiff_flop_driver
    parameters: {use_sim_time: false, publish_clock: true, realtime_factor: 0.0, lockstep: true}
  - executable: flop_static_solver
  - executable: flop_scenario
    parameters: {file: module_3d, start_time: 0.0, lockstep: true}
