vehicle:
  rotor_speed_min: 900
  rotor_speed_max: 800
