/* quadjoule C API for flight code: the tracking controller (position loop + LPV-MPC attitude loop) and the
 * error-state Kalman filter (IMU + position/heading fixes, docs/estimation.md), each behind an opaque
 * handle. create() allocates everything; step(), predict() and fuse_fix() allocate nothing and are safe to
 * call from a real-time loop at the controller's sample time (qj_controller_sample_time). All quantities SI. */
#ifndef QUADJOULE_C_H
#define QUADJOULE_C_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct qj_controller qj_controller;

/* What the controller measures each step (inertial frame z up; ZYX Euler angles). */
typedef struct {
  double position[3];    /* m */
  double velocity[3];    /* m/s, inertial */
  double euler[3];       /* phi, theta, psi [rad] */
  double body_rate[3];   /* p, q, r [rad/s] */
  double rotor_speed[4]; /* rad/s */
} qj_measurement;

typedef enum {
  QJ_OK = 0,
  QJ_QP_FALLBACK = 1,      /* QP infeasible or at its limit: previous moments, saturated */
  QJ_BAD_MEASUREMENT = -1, /* non-finite measurement refused: the last safe command is held */
  QJ_INVALID_ARGUMENT = -2, /* null pointer */
  QJ_NONFINITE_COMMAND = -3 /* finite measurement, but the command came out non-finite: last safe command held */
} qj_status;

typedef struct {
  double rotor_speed_cmd[4]; /* to the ESCs [rad/s], finite and within the rotor-speed range */
  double wrench[4];          /* U1 [N], U2..U4 [N m] asked for */
  double attitude_ref[3];    /* rad */
  int saturated;             /* 1 when a rotor speed had to be clipped */
  int qp_iterations;
} qj_command;

/* Creates a controller for the plan in `plan_dir` (a `quadjoule plan` output directory), with the default
 * preset or the settings file `controller_yaml` (may be NULL), on the parameters the plan records (the
 * model it was solved on; the built-in ones for a plan file that records none). `params_yaml` (may be
 * NULL) must then hold the same parameters: one that differs is refused, naming each key, as
 * `track --plan DIR --params FILE` is. Returns NULL on failure with a one-line reason in `error` (if not
 * NULL, `error_size` bytes). */
qj_controller* qj_controller_create(const char* plan_dir, const char* controller_yaml, const char* params_yaml,
                                    char* error, size_t error_size);
/* One step at t = k Ts, k counting the steps since create or reset. */
qj_status qj_controller_step(qj_controller* c, const qj_measurement* m, qj_command* out);
void qj_controller_reset(qj_controller* c);
double qj_controller_sample_time(const qj_controller* c);
/* Duration of the plan [s]. */
double qj_controller_plan_duration(const qj_controller* c);
void qj_controller_destroy(qj_controller* c);

/* --- the Kalman filter ------------------------------------------------------------------------------ */
typedef struct qj_estimator qj_estimator;

typedef struct {
  double position[3];   /* m, inertial */
  double velocity[3];   /* m/s */
  double euler[3];      /* phi, theta, psi [rad] */
  double accel_bias[3]; /* m/s^2 */
  double gyro_bias[3];  /* rad/s */
} qj_nav_state;

typedef enum {
  QJ_FIX_FUSED = 0,
  QJ_FIX_OUTLIER = 1,    /* NIS above the gate: refused */
  QJ_FIX_TOO_OLD = 2,    /* older than the kept history: refused */
  QJ_FIX_RESET = 3,      /* after too many outliers in a row the filter reset to the fix */
  QJ_FIX_NONFINITE = -1  /* refused */
} qj_fix_status;

/* A filter at rest, level, at `position` [m] with heading `yaw` [rad], with the default sensor figures:
 * 2 cm fixes, 1 deg heading, a MEMS IMU (include/quadjoule/estimate/ekf.hpp). NULL on a null pointer. */
qj_estimator* qj_estimator_create(const double position[3], double yaw);
/* Advances by dt [s] with the IMU's mean body rate [rad/s] and specific force [m/s^2] over the interval.
 * QJ_BAD_MEASUREMENT: a non-finite sample was refused and the last good one used. */
qj_status qj_estimator_predict(qj_estimator* e, const double gyro[3], const double accel[3], double dt);
/* Fuses a position [m] and heading [rad] fix taken `steps_ago` predictions ago; `nis` may be NULL. */
qj_fix_status qj_estimator_fuse_fix(qj_estimator* e, const double position[3], double yaw, int steps_ago, double* nis);
void qj_estimator_state(const qj_estimator* e, qj_nav_state* out);
/* The controller's measurement from the estimate, a raw gyro sample (its bias removed) and the ESCs'
 * rotor speeds. */
qj_status qj_estimator_measurement(const qj_estimator* e, const double gyro[3], const double rotor_speed[4], qj_measurement* out);
void qj_estimator_destroy(qj_estimator* e);

#ifdef __cplusplus
}
#endif

#endif /* QUADJOULE_C_H */
