# Random mission 49 of seed 1 (bench/random_missions.cpp): 2 waypoints, 2 cylinders.
start: [0.00, 0.00, 2.00]
goal: [13.22, -46.14, 7.74]
z_min: 0.5
tf_max: 300
waypoints:
  - [5.18, -15.16, 14.23]
  - [-4.00, -34.43, 14.99]
cylinders:
  - {center: [3.68, -9.71], radius: 1.93}
  - {center: [1.19, -37.15], radius: 1.12}
bounds:
  speed_max: 8.0
