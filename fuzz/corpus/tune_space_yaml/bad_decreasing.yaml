horizon: [10, 4]
