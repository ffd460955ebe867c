# A descent from a 30 m perch to a landing spot 2 m above the ground, 22 m away.
start: [0, 0, 30]
goal: [20, 10, 2]
