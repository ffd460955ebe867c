# quadjoule effective parameters (SI units; kv in rpm/V)
vehicle:
  mass: 0.698             # kg
  Ix: 0.0034               # kg m^2
  Iy: 0.0034               # kg m^2
  Iz: 0.006               # kg m^2
  Jtp: 1.302e-06              # N m s^2
  cT: 6.9471e-06               # N s^2
  cQ: 2.4474e-07               # N m s^2
  arm_length: 0.171       # m
  rotor_speed_min: 115.19  # rad/s
  rotor_speed_max: 900.59  # rad/s
  gravity: 9.81          # m/s^2
motor:
  resistance: 0.2       # ohm
  kv: 920               # rpm/V
  friction_torque: 0.04  # N m
  viscous_damping: 0.0002  # N m s/rad
  load_torque_coeff: 2.4474e-07 # N m s^2
  shaft_inertia: 3.9454e-05    # kg m^2
actuator:
  model: lag
  time_constant: 0.0125    # s
  accel_max: 5000        # rad/s^2
