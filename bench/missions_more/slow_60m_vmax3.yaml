# 60 m and 10 m up under a mission speed bound of 3 m/s: a slow leg with the bound active over the cruise.
goal: [60, 0, 10]
bounds:
  speed_max: 3
