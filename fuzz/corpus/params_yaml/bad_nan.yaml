vehicle:
  cT: .nan
