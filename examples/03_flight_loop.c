/* Example 3: the Kalman filter and the controller from C, as flight code would call them. Usage:
 * 03_flight_loop PLAN_DIR (a `quadjoule plan` output directory). Here the vehicle "hovers" at the start: the
 * IMU reads level hover and the position fix (every second step, one step late) the start, which is enough
 * to show the calls and the outputs. */
#include <math.h>
#include <stdio.h>

#include "quadjoule/capi/quadjoule_c.h"

int main(int argc, char** argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s PLAN_DIR\n", argv[0]);
    return 2;
  }
  char error[256];
  qj_controller* c = qj_controller_create(argv[1], NULL, NULL, error, sizeof error);
  if (!c) {
    fprintf(stderr, "create failed: %s\n", error);
    return 1;
  }
  const double start[3] = {0, 0, 0}, gyro[3] = {0, 0, 0}, accel[3] = {0, 0, 9.81}, rotors[4] = {496.4, 496.4, 496.4, 496.4};
  qj_estimator* e = qj_estimator_create(start, 0.0);
  if (!e) {
    fprintf(stderr, "estimator create failed\n");
    return 1;
  }
  const double Ts = qj_controller_sample_time(c);
  qj_measurement m;
  qj_command cmd;
  int failures = 0;
  for (int k = 0; k < 20; ++k) {
    if (k > 0 && qj_estimator_predict(e, gyro, accel, Ts) != QJ_OK) ++failures;
    if (k > 0 && k % 2 == 1 && qj_estimator_fuse_fix(e, start, 0.0, 1, NULL) != QJ_FIX_FUSED) ++failures;
    if (qj_estimator_measurement(e, gyro, rotors, &m) != QJ_OK) ++failures;
    const qj_status s = qj_controller_step(c, &m, &cmd);
    for (int i = 0; i < 4; ++i)
      if (!isfinite(cmd.rotor_speed_cmd[i]) || cmd.rotor_speed_cmd[i] < 115.0 || cmd.rotor_speed_cmd[i] > 901.0) ++failures;
    if (s != QJ_OK) ++failures;
    if (k % 5 == 0)
      printf("k %2d  U1 %.3f N  rotors %.1f %.1f %.1f %.1f rad/s\n", k, cmd.wrench[0], cmd.rotor_speed_cmd[0],
             cmd.rotor_speed_cmd[1], cmd.rotor_speed_cmd[2], cmd.rotor_speed_cmd[3]);
  }
  const double bad[3] = {NAN, 0, 0};
  if (qj_estimator_fuse_fix(e, bad, 0.0, 0, NULL) != QJ_FIX_NONFINITE) ++failures;
  if (qj_estimator_predict(e, bad, accel, Ts) != QJ_BAD_MEASUREMENT) ++failures;
  qj_nav_state nav;
  qj_estimator_state(e, &nav);
  if (!isfinite(nav.position[0]) || fabs(nav.position[2]) > 0.1) ++failures;
  printf("estimate after %d steps: z %.4f m, vz %.4f m/s\n", 20, nav.position[2], nav.velocity[2]);
  qj_estimator_destroy(e);
  m.body_rate[0] = NAN;
  if (qj_controller_step(c, &m, &cmd) != QJ_BAD_MEASUREMENT || !isfinite(cmd.rotor_speed_cmd[0])) ++failures;
  if (qj_controller_step(NULL, &m, &cmd) != QJ_INVALID_ARGUMENT) ++failures;
  printf("Ts %.4f s, plan %.3f s, %d failures\n", qj_controller_sample_time(c), qj_controller_plan_duration(c), failures);
  qj_controller_destroy(c);
  if (qj_controller_create("/nonexistent", NULL, NULL, error, sizeof error) != NULL) ++failures;
  printf("bad plan dir: %s\n", error);
  return failures == 0 ? 0 : 1;
}
