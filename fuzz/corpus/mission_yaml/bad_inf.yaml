start: [0, 0, .inf]
