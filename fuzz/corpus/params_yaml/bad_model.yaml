actuator:
  model: magic
