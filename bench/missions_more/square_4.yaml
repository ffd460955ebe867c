# A 20 m square at 10 m, corner to corner, back beside the start.
goal: [2, 0, 10]
waypoints:
  - [20, 0, 10]
  - [20, 20, 10]
  - [0, 20, 10]
