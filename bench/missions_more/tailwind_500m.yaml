# 500 m with an 8 m/s steady tailwind known to the plan: the least-energy cruise would fly faster than the
# 15 m/s bound, so the speed bound is active over the whole cruise (docs/planner.md).
goal: [500, 0, 20]
wind: [8, 0, 0]
