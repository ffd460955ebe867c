# A 2 km leg climbing 50 m (tf_max from the route: max(60 s, length / 1 m/s)).
goal: [1600, 1200, 50]
