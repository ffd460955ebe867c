# The original model (docs/model.md without the aerodynamics): no aerodynamic drag and no speed bound (the
# built-in default differs only in its 15 m/s speed bound, which the default mission never reaches). The
# independent reference (the PSOPT solution of the default mission, 3293.5 J in 3.548 s;
# docs/ocp.md#reference-values) was computed on it. Use: quadjoule plan --params presets/seed_model.yaml
vehicle:
  speed_max: 0          # m/s; 0: no bound
aero:
  linear_drag: [0, 0, 0]   # N s/m
  quadratic_drag: 0        # N s^2/m^2
