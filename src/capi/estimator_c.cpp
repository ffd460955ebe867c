// C API of the error-state Kalman filter (include/quadjoule/capi/quadjoule_c.h).
#include <cmath>

#include "quadjoule/capi/quadjoule_c.h"
#include "quadjoule/estimate/ekf.hpp"
#include "quadjoule/model/params.hpp"

struct qj_estimator {
  quadjoule::Ekf ekf;
};

namespace {
quadjoule::Vec3 vec3(const double* v) { return {v[0], v[1], v[2]}; }
void put3(const quadjoule::Vec3& v, double* out) {
  for (int i = 0; i < 3; ++i) out[i] = v(i);
}
}  // namespace

extern "C" {

qj_estimator* qj_estimator_create(const double position[3], double yaw) {
  using namespace quadjoule;
  if (!position || !std::isfinite(yaw) || !vec3(position).allFinite()) return nullptr;
  NavState x;
  x.position = vec3(position);
  x.attitude = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Vec3::UnitZ()));
  return new qj_estimator{Ekf(EkfSettings{}, x, VehicleParams{}.gravity)};
}

qj_status qj_estimator_predict(qj_estimator* e, const double gyro[3], const double accel[3], double dt) {
  if (!e || !gyro || !accel) return QJ_INVALID_ARGUMENT;
  return e->ekf.predict(vec3(gyro), vec3(accel), dt) == quadjoule::ImuStatus::Ok ? QJ_OK : QJ_BAD_MEASUREMENT;
}

qj_fix_status qj_estimator_fuse_fix(qj_estimator* e, const double position[3], double yaw, int steps_ago, double* nis) {
  if (!e || !position) return QJ_FIX_NONFINITE;
  const quadjoule::FixInfo info = e->ekf.fuse_fix(vec3(position), yaw, steps_ago);
  if (nis) *nis = info.nis;
  return static_cast<qj_fix_status>(static_cast<int>(info.status));
}

void qj_estimator_state(const qj_estimator* e, qj_nav_state* out) {
  if (!e || !out) return;
  const quadjoule::NavState& x = e->ekf.state();
  put3(x.position, out->position);
  put3(x.velocity, out->velocity);
  put3(e->ekf.euler(), out->euler);
  put3(x.accel_bias, out->accel_bias);
  put3(x.gyro_bias, out->gyro_bias);
}

qj_status qj_estimator_measurement(const qj_estimator* e, const double gyro[3], const double rotor_speed[4], qj_measurement* out) {
  if (!e || !gyro || !rotor_speed || !out) return QJ_INVALID_ARGUMENT;
  const quadjoule::NavState& x = e->ekf.state();
  put3(x.position, out->position);
  put3(x.velocity, out->velocity);
  put3(e->ekf.euler(), out->euler);
  put3(e->ekf.body_rate(vec3(gyro)), out->body_rate);
  bool finite = true;
  for (int i = 0; i < 4; ++i) {
    out->rotor_speed[i] = rotor_speed[i];
    finite = finite && std::isfinite(rotor_speed[i]);
  }
  for (int i = 0; i < 3; ++i) finite = finite && std::isfinite(out->body_rate[i]);
  return finite ? QJ_OK : QJ_BAD_MEASUREMENT;
}

void qj_estimator_destroy(qj_estimator* e) { delete e; }

}  // extern "C"
