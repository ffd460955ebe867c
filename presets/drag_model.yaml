# The vehicle with aerodynamic drag (docs/model.md#aerodynamics-and-wind) and the 15 m/s speed bound: the
# model the mission benchmark set (bench/missions) is planned and tested on. F = -D (v - w) - c |v - w| (v - w):
#   D = 0.1 N s/m (rotor drag), c = 0.03 N s^2/m^2
#   (0.5 rho Cd A with Cd A about 0.05 m^2). Least-energy level cruise: about 13 m/s at 45 deg tilt.
# Estimates for a vehicle of this size, not measurements of a Hummingbird.
vehicle:
  speed_max: 15            # m/s
aero:
  linear_drag: [0.1, 0.1, 0.1]   # N s/m
  quadratic_drag: 0.03           # N s^2/m^2
