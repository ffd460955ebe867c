# Outcome of: quadjoule tune --from seed --evaluations 2400 --seed 1 --time-limit 0 (scenarios: nominal, mass+10% with 20 ms lag, 5 ms lag, 2 random missions; before the windy scenario was added). Tracks the nominal plant to 0.03 mm RMS; diverges in steady 3 m/s wind from some directions (docs/tuner.md).
preset: default
# quadjoule controller settings
name: tuned
Ts: 0.005                  # inner sample time [s]
outer_every: 1               # position loop every k inner steps
horizon: 4                  # MPC horizon [steps]
Q: [0.1016306036, 0.1016306036, 2.32438828]   # roll, pitch, yaw error weights [1/rad^2]
S: [7231.433808, 7231.433808, 9685.494246]   # terminal weights
R: [0.01896461409, 0.01896461409, 0.01896461409]   # moment-increment weights [1/(N m)^2]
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
