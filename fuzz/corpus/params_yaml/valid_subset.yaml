vehicle:
  mass: 0.8
motor:
  kv: 1000
actuator:
  model: ideal
