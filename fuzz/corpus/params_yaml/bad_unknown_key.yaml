vehicle:
  masss: 1
