horizon: [4, 10]
search_switches: false
