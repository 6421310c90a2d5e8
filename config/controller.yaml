# flop_controller parameters (defaults shown). Use with the suite's model file:
#   flop_controller --ros-args --params-file config/stiff_flop.yaml --params-file config/controller.yaml
# Doubles keep their decimal point. Quote strings YAML would read otherwise ('off' unquoted is false).
/**/flop_controller:  # any namespace (a bare `flop_controller:` matches only the root one)
  ros__parameters:
    mode: 'position'           # off | position | configuration | force (run time)
    axes: 'xy'                 # 'xy': the common-mode row holds the height, a setpoint's z is not commanded
    kp: 4800.0                 # [1/s^2]  three closed-loop poles at 40 rad/s (stable behind the 10 ms actuator lag)
    kd: 120.0                  # [1/s]
    ki: 64000.0                # [1/s^3]
    pressure_min: 0.0          # [Pa]
    pressure_max: 150000.0     # [Pa]  keep <= the driver's pressure_max
    common_mode: 75000.0       # [Pa]  mean chamber pressure per module (sets the height with axes 'xy')
    reference_filter: 0.0      # [s]   setpoint prefilter; 0.05 smooths step setpoints
    axial_damping: 3000.0      # [Pa s/m] lockstep; 0.0 in real time (with kp 1200.0, kd 60.0, ki 8000.0)
    model_youngs_scale: 0.95   # the model's E over the arm's
    configuration_node: 'm0_mid'
    outer_gain: 0.0            # [1/s] configuration mode; 0 = automatic
    force_axes: 'x'            # force mode
    force_ki: 30.0             # [1/s]
    contact_kd: 1000.0         # [1/s]
    tip_source: 'state'        # 'tip_pose': act on the measured tip (the driver's noise_std included)
    lockstep: false            # true with the driver's lockstep (and use_sim_time: true)
    rate_hz: 250.0             # [Hz] without lockstep
    state_timeout: 0.1         # [s]
    setpoint_horizon: 600.0    # [s]
