# 150 m with a 4 m/s steady crosswind known to the plan.
goal: [150, 0, 20]
wind: [0, 4, 0]
tf_max: 200
