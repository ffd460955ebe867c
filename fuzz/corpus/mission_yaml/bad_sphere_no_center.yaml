spheres:
  - {radius: 2}
