# flop_observer parameters (defaults shown). Use with the suite's model file:
#   flop_observer --ros-args --params-file config/stiff_flop.yaml --params-file config/observer.yaml
# Trust the lateral components of estimated_wrench (force.x, force.y); force.z is weakly observable.
/**/flop_observer:  # any namespace (a bare `flop_observer:` matches only the root one)
  ros__parameters:
    tip_source: 'tip_pose'     # tip_pose (noisy, as a sensor) | state (q and q_dot: the momentum observer on them)
    estimator: 'momentum'      # momentum (the generalized-momentum observer) | split (the former estimate)
    momentum_gain: 80.0        # [1/s] K_O: the estimate follows the force as K_O / (s + K_O)
    cutoff_hz: 30.0            # [Hz] Butterworth filter of the measured tip
    axial: 'stiffness'         # stiffness | internal | decoupled | coupled
    axial_prior: 0.0           # [N] known axial tip force
    axial_limit: 2.0           # [N] clamp of the reported axial component
    force_filter: 0.002        # [s]
    max_step: 0.001            # [s] longest model step per tick
    pressure_max: 150000.0     # [Pa] applied pressures outside [0, pressure_max] are rejected (the driver's)
