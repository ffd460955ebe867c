start: [0, 0, 0]          # m
goal: [10, 25, 15]        # m
start_yaw_deg: 0          # deg, [-360, 360]
goal_yaw_deg: 0
waypoints:                # passed through in order; each ends a phase (positions fixed, all else continuous)
  - [8, 5, 5]
final_time: 5.0           # s; omit for free final time
tf_min: 0.5               # s, bounds on the free final time
tf_max: 60
z_min: 0                  # altitude floor [m]
geofence: {min: [-50, -50, 0], max: [50, 50, 40]}    # box the path stays in [m]
spheres:                  # keep-out spheres
  - {center: [5, 12.5, 7.5], radius: 2}
cylinders:                # keep-out vertical cylinders of infinite height
  - {center: [2, 5], radius: 1}
bounds: {rotor_margin: 0.1, accel_fraction: 0.8, angle_max_deg: 60}
