# quadjoule controller settings
name: default
Ts: 0.005                  # inner sample time [s]
outer_every: 1               # position loop every k inner steps
horizon: 4                  # MPC horizon [steps]
Q: [0.1016, 0.1016, 2.324]   # roll, pitch, yaw error weights [1/rad^2]
S: [7231, 7231, 9685]   # terminal weights
R: [0.01896, 0.01896, 0.01896]   # moment-increment weights [1/(N m)^2]
pole1: [-12, -12, -12]   # position-loop poles x, y, z [1/s]
pole2: [-12, -12, -12]
accel_feedforward: true
preview: true
plan_feedforward: true
schedule_on_attitude: true
lag_compensation: true
actuator_time_constant: 0.0125   # [s]
du_max: 0                # [N m] per step, 0 = none
qp_max_iterations: 0
warm_start: true
