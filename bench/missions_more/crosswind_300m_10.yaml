# 300 m across a 10 m/s steady crosswind known to the plan.
goal: [300, 0, 20]
wind: [0, 10, 0]
