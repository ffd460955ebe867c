# Straight up 150 m.
goal: [0, 0, 150]
