pole: -3
