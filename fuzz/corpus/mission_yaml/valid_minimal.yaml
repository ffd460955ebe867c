goal: [5, 0, 2]
goal_yaw_deg: 90
