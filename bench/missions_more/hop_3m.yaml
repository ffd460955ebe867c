# A short hop: 3 m across, 1 m up.
goal: [3, 0, 1]
