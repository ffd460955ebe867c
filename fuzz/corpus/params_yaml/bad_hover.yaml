vehicle:
  mass: 40
