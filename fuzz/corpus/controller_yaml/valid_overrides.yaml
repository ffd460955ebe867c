preset: default
horizon: 10
Q: [1, 1, 2]
pole1: [-2, -2, -3]
warm_start: false
