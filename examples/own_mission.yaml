# A short hop past a mast: one waypoint, a keep-out sphere, a 3 m/s crosswind the plan knows, 6 m/s at most.
# The wind acts on the plan through the drag, so plan and fly it on the drag model (README, "Plan your own mission").
start: [0, 0, 2]                 # m, inertial frame, z up; hover, yaw 0
goal: [12, 16, 8]                # m; hover, yaw 0
waypoints:
  - [6, 4, 5]                    # m, passed through in order
spheres:
  - {center: [9, 10, 6.5], radius: 1.5}   # m, keep-out ball on the straight line to the goal
wind: [0, -3, 0]                 # m/s, steady wind the plan knows (inertial)
bounds:
  speed_max: 6                   # m/s, bound on the inertial speed
