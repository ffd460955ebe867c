horizon: 0
