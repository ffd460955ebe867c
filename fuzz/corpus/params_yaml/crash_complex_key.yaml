vehicle:
  mass: 0.8
motor:
 ? v: 1000
actuator:
  !modÿÿÿÿÿÿÿ%el: idea
