? t: 10
t]f_max: 5
