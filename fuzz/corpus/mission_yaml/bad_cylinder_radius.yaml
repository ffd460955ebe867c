cylinders:
  - {center: [1, 2], radius: -1}
