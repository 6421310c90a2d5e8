# flop_controller parameters (defaults shown). Use with the suite's model file:
#   flop_controller --ros-args --params-file config/stiff_flop.yaml --params-file config/controller.yaml
# Doubles keep their decimal point. Quote strings YAML would read otherwise ('off' unquoted is false).
/**/flop_controller:  # any namespace (a bare `flop_controller:` matches only the root one)
  ros__parameters:
    mode: 'position'           # off | position | configuration | force (run time)
    axes: 'xy'                 # 'xy': the common-mode row holds the height, a setpoint's z is not commanded
    kp: 7500.0                 # [1/s^2]  three closed-loop poles at 50 rad/s, every timing mode (docs/control.md)
    kd: 150.0                  # [1/s]
    ki: 125000.0               # [1/s^3]
    pressure_min: 0.0          # [Pa]
    pressure_max: 150000.0     # [Pa]  keep <= the driver's pressure_max
    common_mode: 75000.0       # [Pa]  mean chamber pressure per module (sets the height with axes 'xy')
    reference_filter: 0.0      # [s]   setpoint prefilter; 0.05 smooths step setpoints
    axial_damping: 0.0         # [Pa s/m] (the arm's material damping and the lag-aware law hold the axial mode)
    actuator_time_constant: 0.01  # [s]  the driver's actuator_time_constant (the law inverts the lag)
    command_delay: -1.0        # [s]  negative: automatic (0 in lockstep, one period otherwise)
    lag_compensation: 1.0      # fraction of the way to Eq. 23's pressures per period (1: deadbeat)
    disturbance_gain: 1.0      # tip-force disturbance estimate's gain per period (0: off)
    error_limit: 0.001         # [m]  the error the PID acts on, per axis (an unreachable setpoint is held at the edge)
    model_youngs_scale: 0.95   # the model's E over the arm's
    configuration_node: 'm0_mid'
    outer_gain: 0.0            # [1/s] configuration mode; 0 = automatic
    force_axes: 'x'            # force mode
    force_ki: 30.0             # [1/s]
    contact_kd: 100.0          # [1/s]  kd T < 2 at the 4 ms period (1000 rings at 250 Hz)
    tip_source: 'state'        # 'tip_pose': act on the measured tip (the driver's noise_std included)
    lockstep: false            # true with the driver's lockstep (and use_sim_time: true)
    rate_hz: 250.0             # [Hz] without lockstep
    state_timeout: 0.1         # [s]
    setpoint_horizon: 600.0    # [s]
