# Physical parameters of the STIFF-FLOP module (Table I of Sadati et al., planar-test values), SI units.
# Shared by every node through the `/**:` wildcard; the field names are those of flop_ros.model.ModuleParams.
/**:
  ros__parameters:
    n_modules: 1
    length: 0.044              # l [m]
    outer_radius: 0.0125       # r_c2 [m] (3D tests: 0.012)
    inner_radius: 0.0045       # r_c1 [m]
    chamber_radius: 0.0025     # r_p1 [m]
    chamber_offset: 0.0085     # r_o [m] (3D tests: 0.009)
    youngs_modulus: 205000.0   # E [Pa]
    density: 1300.0            # sigma [kg/m^3]
    tip_mass: 0.011            # m_e [kg] (3D tests: 0.002)
    damping_linear: 0.001      # mu_v [N s/m]
    damping_angular: 0.00004   # mu_u [N m s/rad] (damping: lumped or distributed)
    retardation_time: 0.0015   # tau [s] of the Kelvin-Voigt material damping (damping: kelvin_voigt)
    gravity: [0.0, 0.0, 9.81]  # [m/s^2] in flop_base
    stretch_softening: true
    # pressure_area: 0.0       # A_p [m^2]; 0 (the default) means the chamber area pi r_p1^2
    # Model form, shared so that the driver integrates what the controller, observer and static solver
    # invert. Sheared at 3 points: its equilibrium is within 0.1 mm of the static solver for tip loads up
    # to 1 N (5 points: 0.01 mm, about 1.5-2x the step cost). shear: false is the paper's positions-only
    # form: about 4-5x cheaper per step, but ~2 mm/N off the statics under tip loads.
    shear: true
    points_per_module: 3
    stepper: rosenbrock2       # rosenbrock2 | implicit_euler | rk4
    # kelvin_voigt: material damping on the strain rates, tau times each strain's stiffness (silicone's loss
    # factor ~0.1 at the first bending mode); lumped / distributed: Table I's mu per module / per metre (Eq. 18)
    damping: kelvin_voigt
