waypoints:
  - [1, 2]
