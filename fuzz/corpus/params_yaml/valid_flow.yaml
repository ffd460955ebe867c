vehicle: {mass: 0.75, cT: 7e-6}
actuator: {time_constant: 0.02, accel_max: 8000}
