log10_Q: [-1, 5]
log10_S: [-1, 6]
log10_R: [-2, 4]
horizon: [3, 20]
Ts: [0.005, 0.05]
outer_every: [1, 4]
pole: [-12, -0.5]
pole_ratio: [1, 3]
search_switches: true
