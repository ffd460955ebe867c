#include "quadjoule/control/controller.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include "lpv_mpc.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/model/aero.hpp"
#include "quadjoule/model/dynamics.hpp"
#include "quadjoule/model/mixer.hpp"

namespace quadjoule {

ControllerSettings seed_preset() {
  ControllerSettings s;
  s.name = "seed";
  s.Ts = 0.1;
  s.outer_every = 4;
  s.horizon = 4;
  s.Q = s.S = s.R = Vec3::Ones();
  s.pole1 = Vec3::Constant(-1.0);
  s.pole2 = Vec3::Constant(-2.0);
  s.accel_feedforward = false;
  s.preview = false;
  s.plan_feedforward = false;
  s.schedule_on_attitude = false;
  s.lag_compensation = false;
  s.position_integral_gain = 0.0;
  s.realized_moments = false;
  s.rotor_accel_limit = false;
  s.warm_start = true;
  return s;
}

ControllerSettings default_preset() { return ControllerSettings{}; }

ControllerSettings preset(const std::string& name) {
  if (name == "seed") return seed_preset();
  if (name == "default") return default_preset();
  throw InputError(fmt::format("--preset: unknown preset '{}' (seed, default)", name));
}

Measurement measure(const PlantState& x) {
  Measurement m;
  m.position = x.segment<3>(ps::x);
  m.velocity = inertial_velocity(x);
  m.euler = x.segment<3>(ps::phi);
  m.body_rate = x.segment<3>(ps::p);
  m.rotor_speed = x.segment<4>(ps::O1);
  return m;
}

namespace {
Vec3 euler_rate_of(const Vec3& euler, const Vec3& body_rate) {
  const double sp = std::sin(euler(0)), cp = std::cos(euler(0)), st = std::sin(euler(1)), ct = std::cos(euler(1));
  return euler_rates(sp, cp, st, ct, body_rate(0), body_rate(1), body_rate(2));
}
double wrap_near(double angle, double target) {
  return target + std::remainder(angle - target, 2.0 * std::numbers::pi);
}
bool finite(const Measurement& m) {
  return m.position.allFinite() && m.velocity.allFinite() && m.euler.allFinite() && m.body_rate.allFinite() &&
         m.rotor_speed.allFinite();
}
}  // namespace

Controller::Controller(const Params& params, const ControllerSettings& settings, ReferenceTable reference)
    : params_(params), settings_(settings), reference_(std::move(reference)), has_aero_(!params.aero.none()) {
  if (!(settings_.Ts > 0.0) || settings_.horizon < 1 || settings_.outer_every < 1)
    throw InputError(fmt::format("controller: need Ts > 0, horizon >= 1, outer_every >= 1 (got {}, {}, {})",
                                 settings_.Ts, settings_.horizon, settings_.outer_every));
  if (reference_.points.empty()) throw InputError("controller: empty reference");
  if (std::abs(reference_.Ts - settings_.Ts) > 1e-9 * settings_.Ts)
    throw InputError(fmt::format("controller: the reference table is sampled every {} s but the controller steps every {} s "
                                 "(make_reference with the controller's Ts)", reference_.Ts, settings_.Ts));
  mpc_ = std::make_unique<LpvMpc>(params_, settings_);
  lag_decay_ = std::exp(-settings_.Ts / settings_.actuator_time_constant);
  reset();
}

Controller::~Controller() = default;
Controller::Controller(Controller&&) noexcept = default;
Controller& Controller::operator=(Controller&&) noexcept = default;

void Controller::reset() {
  k_ = 0;
  virtual_input_.setZero();
  outer_offset_.setZero();
  error_integral_.setZero();
  mpc_->w_prev.setZero();
  const ReferencePoint& r0 = reference_.at(0);
  attitude_ref_ = r0.euler;
  last_ = ControlOutput{};
  last_.rotor_speed_cmd = Vec4::Constant(params_.hover_speed());
  last_.wrench = r0.wrench;
}

ControlOutput Controller::step(const Measurement& m) noexcept {
  const long k = k_++;
  if (!finite(m)) {
    ControlOutput out = last_;
    out.status = ControlStatus::BadMeasurement;
    return out;
  }
  const VehicleParams& v = params_.vehicle;
  const double g = v.gravity;
  const ControllerSettings& s = settings_;
  const ReferencePoint& ref = reference_.at(k);

  // Position loop.
  if (k % s.outer_every == 0) {
    const Vec3 kp = s.pole1.cwiseProduct(s.pole2);
    const Vec3 kd = -(s.pole1 + s.pole2);
    const Vec3 e = ref.position - m.position;
    virtual_input_ = kd.cwiseProduct(ref.velocity - m.velocity) + kp.cwiseProduct(e);
    if (s.position_integral_gain > 0.0) {
      error_integral_ += e * (s.Ts * s.outer_every);
      virtual_input_ += s.position_integral_gain * error_integral_;
    }
    if (s.accel_feedforward) virtual_input_ += ref.acceleration;
    // The plan's drag as feed-forward: the rotors must also cancel F_aero at the reference velocity in the
    // plan's wind, so the thrust direction and magnitude below follow v - F_aero(v_ref) / m. At the
    // reference velocity, not the measured one: deviations keep the physical damping the drag gives them
    // (cancelling it with the measured velocity made 15 of 40 turbulent flights diverge).
    if (has_aero_) virtual_input_ -= aero_force(params_.aero, ref.velocity, reference_.wind) * (1.0 / v.mass);
    virtual_input_(2) = std::max(virtual_input_(2), -0.9 * g);  // never ask for less than 10% of g
    const double a = virtual_input_(0) / (virtual_input_(2) + g), b = virtual_input_(1) / (virtual_input_(2) + g);
    const double c = std::cos(ref.euler(2)), d = std::sin(ref.euler(2));
    const double ac_bd = a * c + b * d;
    attitude_ref_ = Vec3(std::atan((a * d - b * c) / std::sqrt(1.0 + ac_bd * ac_bd)), std::atan(ac_bd), ref.euler(2));
    outer_offset_ = attitude_ref_ - ref.euler;
    outer_offset_(2) = 0.0;
  }
  const double U1 = std::min(v.mass * (virtual_input_(2) + g) / (std::cos(m.euler(0)) * std::cos(m.euler(1))),
                             4.0 * v.cT * v.rotor_speed_max * v.rotor_speed_max);

  // Attitude loop.
  LpvMpc& mpc = *mpc_;
  const Vec3 rate = euler_rate_of(m.euler, m.body_rate);
  const double Or = m.rotor_speed(0) - m.rotor_speed(1) + m.rotor_speed(2) - m.rotor_speed(3);
  mpc.x0 << m.euler(0), rate(0), m.euler(1), rate(1), m.euler(2), rate(2);
  mpc.discretise(rate(0), rate(1), Or, m.euler(0), m.euler(1));
  mpc.thrust = U1;
  const int N = s.horizon;
  for (int j = 0; j < N; ++j) {
    const ReferencePoint& rj = reference_.at(k + j + 1);
    Vec3 r = s.preview ? Vec3(rj.euler + outer_offset_) : attitude_ref_;
    r(2) = wrap_near(r(2), m.euler(2));
    mpc.ref.col(j) = r;
    if (s.plan_feedforward) {
      const ReferencePoint& pj = reference_.at(k + j);
      mpc.u_ff.col(j) = pj.wrench.tail<3>();
      // Offset that makes the model exact along the plan: c_j = x_{j+1} - Ad x_j - Bd u_j.
      Vec6 xj, xn;
      xj << pj.euler(0), pj.euler_rate(0), pj.euler(1), pj.euler_rate(1), pj.euler(2), pj.euler_rate(2);
      xn << rj.euler(0), rj.euler_rate(0), rj.euler(1), rj.euler_rate(1), rj.euler(2), rj.euler_rate(2);
      mpc.offset.col(j) = xn - mpc.Ad() * xj - mpc.Bd() * pj.wrench.tail<3>();
    } else {
      mpc.u_ff.col(j).setZero();
      mpc.offset.col(j).setZero();
    }
  }
  if (!s.plan_feedforward && k == 0) mpc.w_prev = ref.wrench.tail<3>();  // start from the hover moments (zero)
  mpc.rotor_speed = m.rotor_speed;
  mpc.rotor_offset = s.plan_feedforward ? Vec4(s.Ts * ref.rotor_accel) : Vec4::Zero();
  if (s.realized_moments && s.lag_compensation && k > 0) {
    // With the lag inverted the rotors reach each step's target, so their moments are the last correction
    // plus this step's feed-forward; where they fell short (acceleration or speed limit) this is the truth.
    mpc.w_prev = mix(v, m.rotor_speed.cwiseAbs2()).tail<3>() - mpc.u_ff.col(0);
  }
  ControlOutput out;
  out.qp = mpc.solve();
  out.qp_seconds = mpc.last_qp_seconds();
  out.status = out.qp.status == QpStatus::Optimal ? ControlStatus::Ok : ControlStatus::QpFallback;
  const Vec3 moments = mpc.moments();
  out.wrench << U1, moments;
  out.attitude_ref = attitude_ref_;

  // Mixer inverse, rotor bounds, and the rotor-lag inversion.
  const Vec4 sq = unmix(v, out.wrench);
  const double lo2 = v.rotor_speed_min * v.rotor_speed_min, hi2 = v.rotor_speed_max * v.rotor_speed_max;
  out.saturated = (sq.array() < lo2 - 1e-6).any() || (sq.array() > hi2 + 1e-6).any();
  Vec4 speed = sq.cwiseMax(lo2).cwiseMin(hi2).cwiseSqrt();
  if (s.lag_compensation) {
    // Hold the command over one step so the lagged rotor speed lands on the target at its end:
    // O(t + Ts) = cmd + (O - cmd) e^{-Ts/tau}  =>  cmd = (target - O e^{-Ts/tau}) / (1 - e^{-Ts/tau}).
    const Vec4 target = speed + (s.plan_feedforward ? Vec4(s.Ts * ref.rotor_accel) : Vec4::Zero());
    speed = (target - lag_decay_ * m.rotor_speed) / (1.0 - lag_decay_);
  }
  out.rotor_speed_cmd = speed.cwiseMax(v.rotor_speed_min).cwiseMin(v.rotor_speed_max);
  if (!out.rotor_speed_cmd.allFinite()) {  // never send a NaN to the rotors
    out = last_;
    out.status = ControlStatus::NonFiniteCommand;
    return out;
  }
  last_ = out;
  return out;
}

}  // namespace quadjoule
