# Pushing on tissue, open loop: the tip hangs 1.9 mm above a soft plane (the driver's contact
# environment, bringup press_on_plane: 300 N/m, 2 N s/m, friction 0.3, at z = 46.0 mm facing the base).
# All three chambers are ramped to 60 kPa: the module lengthens into the plane and presses on it
# (contact_wrench rises to 0.22 N along -z). Then input 1 bends the tip toward -x: it slides on the
# plane against Coulomb friction (0.36 N at the end of the bend). Then everything is released and the
# tip lifts off.
name: press_on_plane
description: elongate onto a 300 N/m plane (60 kPa on all chambers), slide with input 1, lift off
duration: 10.0
rate_hz: 50.0
n_modules: 1
profiles:
  pressure_command:
    - {type: step, start: 0.0, value: [0.0, 0.0, 0.0]}
    - {type: ramp, start: 1.0, duration: 2.0, to: [60000.0, 60000.0, 60000.0]}
    - {type: ramp, start: 4.0, duration: 2.0, to: [100000.0, 60000.0, 60000.0]}
    - {type: ramp, start: 7.0, duration: 1.0, to: [0.0, 0.0, 0.0]}
