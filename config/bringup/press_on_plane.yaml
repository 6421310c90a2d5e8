# Pushing on tissue (issue 15's contact environment), open loop in lockstep sim time: the driver's tip
# meets a soft plane 1.9 mm below its rest (contact_* parameters); the scenario lengthens the module
# onto it, slides the tip along it and lifts it off. contact_wrench carries the plane's force,
# applied_wrench the whole tip load; the static solver answers for the same plane (`flop solve`).
name: press_on_plane
description: open-loop push onto a 300 N/m contact plane, slide with friction, lift off
params_files: [stiff_flop.yaml]
parameters: {use_sim_time: true, contact_enabled: true, contact_point: [0.0, 0.0, 0.046],
             contact_normal: [0.0, 0.0, -1.0], contact_stiffness: 300.0, contact_damping: 2.0,
             contact_friction: 0.3}
nodes:
  - executable: stiff_flop_driver
    parameters: {use_sim_time: false, publish_clock: true, realtime_factor: 0.0, lockstep: true}
  - executable: flop_static_solver
    parameters: {pressures: [60000.0, 60000.0, 60000.0]}
  - executable: flop_scenario
    parameters: {file: press_on_plane, start_time: 0.0, lockstep: true}
