# 60 m along x between alternating poles (vertical cylinders).
goal: [60, 0, 5]
start: [0, 0, 1]
z_min: 0.5
cylinders:
  - {center: [12, 1.5], radius: 2}
  - {center: [24, -1.5], radius: 2}
  - {center: [36, 1.5], radius: 2}
  - {center: [48, -1.5], radius: 2}
