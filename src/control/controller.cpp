#include "quadjoule/control/controller.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>

#include "cascade_stages.hpp"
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
  s.disturbance_observer_time = 0.0;
  s.realized_moments = false;
  s.rotor_accel_limit = false;
  s.thrust_headroom = 0.0;
  s.offset_rate_max = 0.0;
  s.hover_tilt_limit = 0.0;
  s.hover_jerk_max = 0.0;
  s.plan_jerk_max = 0.0;
  s.warm_start = true;
  s.recovery.enabled = false;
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
/// Body -> inertial rotation of the measured attitude.
Eigen::Matrix3d attitude_of(const Measurement& m) {
  return rotation_matrix(std::sin(m.euler(0)), std::cos(m.euler(0)), std::sin(m.euler(1)), std::cos(m.euler(1)), std::sin(m.euler(2)),
                         std::cos(m.euler(2)));
}
bool finite(const Measurement& m) {
  return m.position.allFinite() && m.velocity.allFinite() && m.euler.allFinite() && m.body_rate.allFinite() &&
         m.rotor_speed.allFinite();
}
}  // namespace

RejoinBlend rejoin_blend(const Vec3& p0, const Vec3& v0, double T, double t) {
  // Quintic Hermite basis on s = t / T: h0 takes the offset from 1 to 0, h1 the rate from 1 to 0, both
  // with zero second derivative at either end.
  const double s = std::clamp(t / T, 0.0, 1.0), s2 = s * s, s3 = s2 * s;
  const double h0 = 1.0 - s3 * (10.0 - 15.0 * s + 6.0 * s2), d0 = -30.0 * s2 * (1.0 - s) * (1.0 - s),
               dd0 = -60.0 * s * (1.0 - s) * (1.0 - 2.0 * s);
  const double h1 = s - s3 * (6.0 - 8.0 * s + 3.0 * s2), d1 = 1.0 - s2 * (18.0 - 32.0 * s + 15.0 * s2),
               dd1 = -12.0 * s * (3.0 - 8.0 * s + 5.0 * s2);
  return {p0 * h0 + v0 * (T * h1), p0 * (d0 / T) + v0 * d1, p0 * (dd0 / (T * T)) + v0 * (dd1 / T)};
}

double rejoin_duration(const Vec3& p0, const Vec3& v0, double accel) {
  constexpr double kShortest = 1.0, kLongest = 30.0;  // [s]
  const auto peak = [&](double T) {
    double a = 0.0;
    for (int i = 0; i <= 40; ++i) a = std::max(a, rejoin_blend(p0, v0, T, T * i / 40.0).acceleration.norm());
    return a;
  };
  // The acceleration falls as 1/T^2 (offset) and 1/T (rate): grow T by 5 % until it fits.
  double T = kShortest;
  while (T < kLongest && peak(T) > accel) T *= 1.05;
  return std::min(T, kLongest);
}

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
  disturbance_.setZero();
  last_velocity_.setZero();
  last_model_accel_.setZero();
  observer_primed_ = false;
  mpc_->w_prev.setZero();
  const ReferencePoint& r0 = reference_.at(0);
  attitude_ref_ = r0.euler;
  clock_ = 0.0;
  clock_rate_ = 1.0;
  tracked_ = r0;
  planned_position_ = r0.position;
  recovering_ = holding_ = false;
  entries_ = 0;
  calm_time_ = unhealthy_time_ = recovery_time_ = 0.0;
  blend_p_.setZero();
  blend_v_.setZero();
  blend_T_ = blend_t_ = 0.0;
  offset_slewed_ = false;
  last_ = ControlOutput{};
  last_.rotor_speed_cmd = Vec4::Constant(params_.hover_speed());
  last_.wrench = r0.wrench;
}

// One control step, in stages: the recovery supervisor, the reference this step tracks, the position
// loop (every outer_every steps, every step while recovering), the attitude loop (LPV-MPC, or the
// recovery's geometric law), the disturbance observer's model, and the mixer with the lag inversion.
ControlOutput Controller::step(const Measurement& m) noexcept {
  const long k = k_++;
  if (!finite(m)) {
    if (!recovering_) clock_ += clock_rate_;  // the plan's time goes on
    observer_primed_ = false;  // the observer's last velocity is a step older now
    ControlOutput out = last_;
    out.status = ControlStatus::BadMeasurement;
    out.recovering = recovering_;
    return out;
  }
  const VehicleParams& v = params_.vehicle;
  const ControllerSettings& s = settings_;
  const Eigen::Matrix3d R = attitude_of(m);  // for the envelope, the recovery law and the observer
  if (s.recovery.enabled) supervise_recovery(m, R);
  const double clk = clock_;  // the plan's clock this step
  planned_position_ = sample(clk).position;
  const bool recovering = recovering_;
  const bool rejoining = !recovering && clock_rate_ < 1.0;
  if (!recovering) advance_reference(rejoining);
  // The plan's attitude preview and feed-forward are for the plan flown at its own speed.
  const bool on_plan_pace = !recovering && !rejoining;
  const bool preview = s.preview && on_plan_pace, feedforward = s.plan_feedforward && on_plan_pace;
  if (k % s.outer_every == 0 || recovering) position_loop(m, clk, recovering, rejoining);
  const double U1 = std::min(v.mass * (virtual_input_(2) + v.gravity) / (std::cos(m.euler(0)) * std::cos(m.euler(1))),
                             thrust_cap(s, v));  // (while recovering, recovery_wrench sets its own thrust)

  ControlOutput out;
  out.attitude_ref = attitude_ref_;
  out.recovering = recovering;
  if (recovering) {
    out.wrench = recovery_wrench(m, R);
  } else {
    attitude_loop(m, k, clk, U1, preview, feedforward, out);
  }
  if (s.disturbance_observer_time > 0.0) observe_model(m, R, out.wrench(0));
  const cascade::RotorCommand cmd = cascade::rotor_commands(v, out.wrench, s.lag_compensation, lag_decay_,
                                                            feedforward ? Vec4(s.Ts * tracked_.rotor_accel) : Vec4::Zero(),
                                                            m.rotor_speed);
  out.saturated = cmd.saturated;
  out.rotor_speed_cmd = cmd.speed;
  if (!out.rotor_speed_cmd.allFinite()) {  // never send a NaN to the rotors
    out = last_;
    out.status = ControlStatus::NonFiniteCommand;
    observer_primed_ = false;
    out.recovering = recovering;
    return out;
  }
  last_ = out;
  return out;
}

void Controller::supervise_recovery(const Measurement& m, const Eigen::Matrix3d& R) {
  unhealthy_time_ = m.navigation_healthy ? 0.0 : unhealthy_time_ + settings_.Ts;
  if (recovering_) {
    recovery_time_ += settings_.Ts;
    update_recovery(m);
  } else if (outside_envelope(m, R)) {
    enter_recovery(m);
  }
}

void Controller::advance_reference(bool rejoining) {
  const ControllerSettings& s = settings_;
  tracked_ = sample(clock_);
  if (rejoining) {
    // Rejoin after a recovery: the plan's clock speeds up from standstill, so the reference moves off
    // at sigma v and accelerates at sigma^2 a + sigma' v; sigma' keeps sigma' |v| within the budget.
    const double speed = tracked_.velocity.norm();
    const double d_rate = std::min(s.Ts / 0.5, s.recovery.rejoin_accel * s.Ts / std::max(speed, 1e-6));
    tracked_.acceleration = clock_rate_ * clock_rate_ * tracked_.acceleration + (d_rate / s.Ts) * tracked_.velocity;
    tracked_.velocity *= clock_rate_;
    tracked_.euler_rate *= clock_rate_;
    clock_ += clock_rate_;
    clock_rate_ = std::min(1.0, clock_rate_ + d_rate);
  } else {
    clock_ += 1.0;
  }
  if (blend_T_ > 0.0) {
    // ... and the vehicle's offset from where the plan's clock stopped goes to zero along a quintic.
    const RejoinBlend b = rejoin_blend(blend_p_, blend_v_, blend_T_, blend_t_);
    tracked_.position += b.position;
    tracked_.velocity += b.velocity;
    tracked_.acceleration += b.acceleration;
    blend_t_ += s.Ts;
    if (blend_t_ >= blend_T_ - 1e-12) blend_T_ = blend_t_ = 0.0;
  }
}

void Controller::position_loop(const Measurement& m, double clk, bool recovering, bool rejoining) {
  const ControllerSettings& s = settings_;
  const double plan_end = reference_.duration >= 0.0 ? reference_.duration
                                                     : static_cast<double>(reference_.points.size() - 1) * s.Ts;
  const bool past_end = !recovering && clk * s.Ts > plan_end;
  const Vec3 e = position_demand(m, recovering, past_end);
  limit_demand(e, recovering, past_end);
  set_attitude_reference(clk, plan_end, !recovering && !rejoining);
}

Vec3 Controller::position_demand(const Measurement& m, bool recovering, bool past_end) {
  const ControllerSettings& s = settings_;
  const ReferencePoint& ref = tracked_;
  Vec3 kp = s.pole1.cwiseProduct(s.pole2), kd = -(s.pole1 + s.pole2);
  if (recovering) {
    kp = s.recovery.pole.cwiseProduct(s.recovery.pole);
    kd = -2.0 * s.recovery.pole;
  }
  const Vec3 e = ref.position - m.position;
  virtual_input_ = kd.cwiseProduct(ref.velocity - m.velocity) + kp.cwiseProduct(e);
  // The hover at the goal: the horizontal feedback kd (v_cmd - v), v_cmd = v_ref + (kp / kd) e, grows
  // with the square root of the velocity error beyond a linear region, so that as the error closes the
  // demand falls no faster than the tilt's slew bound can follow.
  // While the plan is flown the same law (plan_jerk_max) keeps a large error's demand within what the
  // slew-bounded correction can follow and take back; the recovery has its own poles and tilt bound.
  const double jerk = past_end ? s.hover_jerk_max : recovering ? 0.0 : s.plan_jerk_max;
  if (jerk > 0.0) cascade::square_root_hover_law(virtual_input_, jerk, 0.5 * (kd(0) + kd(1)));
  if (s.position_integral_gain > 0.0) {
    if (!recovering) error_integral_ += e * (s.Ts * s.outer_every);  // held while recovering
    virtual_input_ += s.position_integral_gain * error_integral_;
  }
  if (s.accel_feedforward) virtual_input_ += ref.acceleration;
  // The plan's drag as feed-forward: the rotors must also cancel F_aero at the reference velocity in the
  // plan's wind, so the thrust direction and magnitude below follow v - F_aero(v_ref) / m. At the
  // reference velocity, not the measured one: deviations keep the physical damping the drag gives them
  // (cancelling it with the measured velocity made 15 of 40 turbulent flights diverge).
  if (has_aero_) virtual_input_ -= aero_force(params_.aero, ref.velocity, reference_.wind) * (1.0 / params_.vehicle.mass);
  if (s.disturbance_observer_time > 0.0) {
    if (observer_primed_) {
      const double dt = s.Ts * s.outer_every, w = dt / (s.disturbance_observer_time + dt);
      const Vec3 measured = (m.velocity - last_velocity_) / dt;
      disturbance_ += w * (measured - last_model_accel_ - disturbance_);
    }
    virtual_input_ -= disturbance_;
  }
  return e;
}

void Controller::limit_demand(const Vec3& e, bool recovering, bool past_end) {
  const ControllerSettings& s = settings_;
  const VehicleParams& v = params_.vehicle;
  const double g = v.gravity;
  virtual_input_(2) = std::max(virtual_input_(2), -0.9 * g);  // never ask for less than 10% of g
  if (s.thrust_headroom > 0.0 && !recovering) {
    // The thrust vector within the capped collective, and the error integral not wound up while the
    // horizontal demand is cut.
    if (cascade::fit_thrust_cap(virtual_input_, thrust_cap(s, v) / v.mass, g) && s.position_integral_gain > 0.0)
      error_integral_ -= e * (s.Ts * s.outer_every);
  }
  // A hover's tilt: the horizontal demand scaled down to a bound on the tilt reference. While recovering,
  // the recovery's bound, tight while it levels the vehicle, looser once it holds the hover (room to lean
  // into a gust); past the plan's end, the hover at the goal's (0: none).
  double tilt_limit = 0.0;
  if (recovering) {
    const RecoverySettings& r = s.recovery;
    tilt_limit = recovery_time_ < r.level_time - 1e-12 ? r.tilt_limit : std::max(r.tilt_limit, r.hold_tilt_limit);
  } else if (past_end) {
    tilt_limit = s.hover_tilt_limit;
  }
  if (recovering || tilt_limit > 0.0) cascade::limit_tilt(virtual_input_, tilt_limit, g);
}

void Controller::set_attitude_reference(double clk, double plan_end, bool on_plan_pace) {
  const ControllerSettings& s = settings_;
  const ReferencePoint& ref = tracked_;
  attitude_ref_ = cascade::attitude_for_demand(virtual_input_, ref.euler(2), params_.vehicle.gravity);
  Vec3 offset = attitude_ref_ - ref.euler;
  offset(2) = 0.0;
  if (s.offset_rate_max > 0.0 && on_plan_pace && offset_slewed_) {
    // The correction to the plan's roll and pitch moves at a bounded rate, the bound growing past the
    // plan's end up to offset_rate_hover_max (the hover at the goal is held on a faster loop, but a large
    // demand there still comes at a pace the rotors can stop).
    const double since_end = std::max(0.0, clk * s.Ts - plan_end);
    double rate = s.offset_rate_max + s.offset_rate_growth * since_end;
    if (s.offset_rate_hover_max > 0.0) rate = std::min(rate, std::max(s.offset_rate_max, s.offset_rate_hover_max));
    offset = cascade::slew_toward(outer_offset_, offset, rate * s.Ts * s.outer_every);
    attitude_ref_.head<2>() = ref.euler.head<2>() + offset.head<2>();
  }
  outer_offset_ = offset;
  offset_slewed_ = on_plan_pace;  // after a recovery, a rejoin or a new reference the bound starts afresh
}

void Controller::attitude_loop(const Measurement& m, long k, double clk, double U1, bool preview, bool feedforward,
                               ControlOutput& out) {
  const ControllerSettings& s = settings_;
  const ReferencePoint& ref = tracked_;
  LpvMpc& mpc = *mpc_;
  const Vec3 rate = euler_rate_of(m.euler, m.body_rate);
  const double Or = m.rotor_speed(0) - m.rotor_speed(1) + m.rotor_speed(2) - m.rotor_speed(3);
  mpc.x0 << m.euler(0), rate(0), m.euler(1), rate(1), m.euler(2), rate(2);
  mpc.discretise(rate(0), rate(1), Or, m.euler(0), m.euler(1));
  mpc.thrust = U1;
  for (int j = 0; j < s.horizon; ++j) {
    const ReferencePoint rj = sample(clk + j + 1);
    Vec3 r = preview ? Vec3(rj.euler + outer_offset_) : attitude_ref_;
    r(2) = wrap_near(r(2), m.euler(2));
    mpc.ref.col(j) = r;
    if (feedforward) {
      const ReferencePoint pj = sample(clk + j);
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
  mpc.rotor_offset = feedforward ? Vec4(s.Ts * ref.rotor_accel) : Vec4::Zero();
  if (s.realized_moments && s.lag_compensation && k > 0) {
    // With the lag inverted the rotors reach each step's target, so their moments are the last correction
    // plus this step's feed-forward; where they fell short (acceleration or speed limit) this is the truth.
    mpc.w_prev = mix(params_.vehicle, m.rotor_speed.cwiseAbs2()).tail<3>() - mpc.u_ff.col(0);
  }
  out.qp = mpc.solve();
  out.qp_seconds = mpc.last_qp_seconds();
  out.status = out.qp.status == QpStatus::Optimal ? ControlStatus::Ok : ControlStatus::QpFallback;
  const Vec3 moments = mpc.moments();
  out.wrench << U1, moments;
}

void Controller::observe_model(const Measurement& m, const Eigen::Matrix3d& R, double thrust) {
  // What this step's thrust and the measured attitude give, with the model's drag: the observer's model.
  const VehicleParams& v = params_.vehicle;
  last_model_accel_ = R.col(2) * (thrust / v.mass) - Vec3(0.0, 0.0, v.gravity);
  if (has_aero_) last_model_accel_ += aero_force(params_.aero, m.velocity, reference_.wind) * (1.0 / v.mass);
  last_velocity_ = m.velocity;
  observer_primed_ = true;
}

namespace cascade {

RotorCommand rotor_commands(const VehicleParams& v, const Vec4& wrench, bool lag_compensation, double lag_decay,
                            const Vec4& lead, const Vec4& rotor_speed) {
  const Vec4 sq = unmix(v, wrench);
  const double lo2 = v.rotor_speed_min * v.rotor_speed_min, hi2 = v.rotor_speed_max * v.rotor_speed_max;
  RotorCommand out;
  out.saturated = (sq.array() < lo2 - 1e-6).any() || (sq.array() > hi2 + 1e-6).any();
  Vec4 speed = sq.cwiseMax(lo2).cwiseMin(hi2).cwiseSqrt();
  if (lag_compensation) {
    const Vec4 target = speed + lead;
    speed = (target - lag_decay * rotor_speed) / (1.0 - lag_decay);
  }
  out.speed = speed.cwiseMax(v.rotor_speed_min).cwiseMin(v.rotor_speed_max);
  return out;
}

}  // namespace cascade

double Controller::thrust_cap(const ControllerSettings& s, const VehicleParams& v) {
  return (1.0 - s.thrust_headroom) * 4.0 * v.cT * v.rotor_speed_max * v.rotor_speed_max;
}

double Controller::attitude_error(const Measurement& m) const {
  return std::max(std::abs(m.euler(0) - attitude_ref_(0)), std::abs(m.euler(1) - attitude_ref_(1)));
}

bool Controller::outside_envelope(const Measurement& m, const Eigen::Matrix3d& R) const {
  const RecoverySettings& r = settings_.recovery;
  // The tilt now and where the body rates take it in tilt_lookahead: the angle of the body z axis from
  // the vertical, its rate d(R e3)/dt = R (w x e3).
  const Vec3 b3 = R.col(2), ahead = b3 + r.tilt_lookahead * (R * m.body_rate.cross(Vec3::UnitZ()));
  const double tilt = std::max(std::acos(std::clamp(b3(2), -1.0, 1.0)), std::acos(std::clamp(ahead(2) / ahead.norm(), -1.0, 1.0)));
  const double roll_pitch_rate = m.body_rate.head<2>().cwiseAbs().maxCoeff();
  return attitude_error(m) > r.attitude_error_max || tilt > r.tilt_max || roll_pitch_rate > r.rate_max ||
         unhealthy_time_ >= r.unhealthy_time - 1e-12;
}

void Controller::enter_recovery(const Measurement& m) {
  recovering_ = true;
  ++entries_;
  calm_time_ = recovery_time_ = 0.0;
  blend_T_ = blend_t_ = 0.0;
  // Hover where the vehicle is, at the heading it has; level attitude, the hover wrench.
  const double g = params_.vehicle.gravity;
  ReferencePoint h;
  h.position = m.position;
  h.euler = Vec3(0.0, 0.0, m.euler(2));
  h.wrench = Vec4(params_.vehicle.mass * g, 0.0, 0.0, 0.0);
  h.rotor_speed = Vec4::Constant(params_.hover_speed());
  tracked_ = h;
}

void Controller::update_recovery(const Measurement& m) {
  if (holding_) return;
  const RecoverySettings& r = settings_.recovery;
  const bool calm = attitude_error(m) < r.exit_attitude_error && m.body_rate.cwiseAbs().maxCoeff() < r.exit_rate &&
                    m.velocity.norm() < r.exit_speed && m.navigation_healthy;
  calm_time_ = calm ? calm_time_ + settings_.Ts : 0.0;
  if (calm_time_ < r.exit_dwell - 1e-12) return;
  if (!r.resume || entries_ >= r.max_entries) {
    holding_ = true;
    return;
  }
  // Resume the plan from its held clock, and let the offset of the hovering vehicle from the plan's point
  // decay at the frequency whose initial acceleration fits the budget.
  recovering_ = false;
  const ReferencePoint p = sample(clock_);
  // Where the plan was nearly at rest (its start, its end) it resumes at once with its feed-forward;
  // elsewhere its clock restarts from standstill, without the feed-forward until it is back to speed.
  clock_rate_ = p.velocity.norm() < 1.0 ? 1.0 : 0.0;
  mpc_->w_prev = last_.wrench.tail<3>() - (clock_rate_ == 1.0 && settings_.plan_feedforward ? Vec3(p.wrench.tail<3>()) : Vec3::Zero());
  blend_p_ = m.position - p.position;
  blend_v_ = m.velocity;
  blend_T_ = rejoin_duration(blend_p_, blend_v_, r.rejoin_accel);
  blend_t_ = 0.0;
}

Vec4 Controller::recovery_wrench(const Measurement& m, const Eigen::Matrix3d& R) const {
  // A geometric attitude law on the rotation itself (Lee, Leok and McClamroch 2010), not the Euler-angle
  // model: it levels the vehicle from any tilt. The thrust axis is that of the position loop's virtual
  // input (its tilt already bounded), the heading the one held.
  const VehicleParams& v = params_.vehicle;
  const RecoverySettings& r = settings_.recovery;
  const double g = v.gravity;
  const Vec3 force_dir = Vec3(virtual_input_(0), virtual_input_(1), virtual_input_(2) + g).normalized();
  const Vec3 heading(std::cos(tracked_.euler(2)), std::sin(tracked_.euler(2)), 0.0);
  const Vec3 b2 = force_dir.cross(heading).normalized();
  Eigen::Matrix3d Rd;
  Rd << b2.cross(force_dir), b2, force_dir;
  const Eigen::Matrix3d E = 0.5 * (Rd.transpose() * R - R.transpose() * Rd);
  const Vec3 eR(E(2, 1), E(0, 2), E(1, 0));
  const Vec3 J(v.Ix, v.Iy, v.Iz);
  const Vec3 w = m.body_rate;
  const Vec3 wn(r.attitude_frequency, r.attitude_frequency, r.yaw_frequency);
  const Vec3 kR = J.cwiseProduct(wn.cwiseAbs2()), kW = 2.0 * r.damping * J.cwiseProduct(wn);
  const Vec3 moments = -kR.cwiseProduct(eR) - kW.cwiseProduct(w) + w.cross(J.cwiseProduct(w));
  // Thrust along the body axis: the virtual input's component on it, at most the middle of the squared
  // rotor range so the moments keep their room.
  const double mid2 = 0.5 * (v.rotor_speed_min * v.rotor_speed_min + v.rotor_speed_max * v.rotor_speed_max);
  const double thrust = std::clamp(v.mass * Vec3(virtual_input_(0), virtual_input_(1), virtual_input_(2) + g).dot(R.col(2)),
                                   0.1 * v.mass * g, 4.0 * v.cT * mid2);
  // Priorities within the rotor range: roll and pitch, then the collective, then yaw.
  Vec4 U(thrust, moments(0), moments(1), moments(2));
  const double lo2 = v.rotor_speed_min * v.rotor_speed_min, hi2 = v.rotor_speed_max * v.rotor_speed_max;
  const auto fits = [&](const Vec4& u) {
    const Vec4 sq = unmix(v, u);
    return sq.minCoeff() >= lo2 && sq.maxCoeff() <= hi2;
  };
  if (!fits(U)) U(3) = 0.0;
  Vec4 sq = unmix(v, U);
  const double spread = sq.maxCoeff() - sq.minCoeff();
  if (spread > hi2 - lo2) {  // even the roll and pitch moments do not fit: scale them down
    U.segment<2>(1) *= (hi2 - lo2) / spread;
    sq = unmix(v, U);
  }
  // Shift the collective into the range that the moments leave.
  const double shift = std::max(lo2 - sq.minCoeff(), 0.0) - std::max(sq.maxCoeff() - hi2, 0.0);
  U(0) += 4.0 * v.cT * shift;
  return U;
}

void Controller::adopt_reference(ReferenceTable reference) {
  if (has_aero_ && observer_primed_) {
    // The drag the observer saw as a disturbance is, in the new reference's wind, part of the model.
    const double m = params_.vehicle.mass;
    disturbance_ -= (aero_force(params_.aero, last_velocity_, reference.wind) - aero_force(params_.aero, last_velocity_, reference_.wind)) * (1.0 / m);
  }
  reference_ = std::move(reference);
  clock_ = 0.0;
  offset_slewed_ = false;  // the new plan's attitude differs from the old one's: no slew across the switch
}

bool Controller::resume_with(ReferenceTable reference) {
  if (!holding_ || reference.points.empty() || std::abs(reference.Ts - settings_.Ts) > 1e-9 * settings_.Ts) return false;
  adopt_reference(std::move(reference));
  clock_rate_ = 1.0;
  recovering_ = holding_ = false;
  calm_time_ = 0.0;
  blend_p_.setZero();
  blend_v_.setZero();
  blend_T_ = blend_t_ = 0.0;
  const ReferencePoint& p = reference_.at(0);
  tracked_ = p;
  mpc_->w_prev = last_.wrench.tail<3>() - (settings_.plan_feedforward ? Vec3(p.wrench.tail<3>()) : Vec3::Zero());
  return true;
}

bool Controller::replace_reference(ReferenceTable reference) {
  if (!on_plan() || reference.points.empty() ||
      std::abs(reference.Ts - settings_.Ts) > 1e-9 * settings_.Ts)
    return false;
  adopt_reference(std::move(reference));
  return true;
}

ReferencePoint Controller::sample(double index) const {
  const double i0 = std::floor(index), w = index - i0;
  const long k = static_cast<long>(i0);
  if (w == 0.0) return reference_.at(k);
  const ReferencePoint& a = reference_.at(k);
  const ReferencePoint& b = reference_.at(k + 1);
  ReferencePoint p;
  p.position = a.position + w * (b.position - a.position);
  p.velocity = a.velocity + w * (b.velocity - a.velocity);
  p.acceleration = a.acceleration + w * (b.acceleration - a.acceleration);
  p.euler = a.euler + w * (b.euler - a.euler);
  p.euler_rate = a.euler_rate + w * (b.euler_rate - a.euler_rate);
  p.wrench = a.wrench + w * (b.wrench - a.wrench);
  p.rotor_speed = a.rotor_speed + w * (b.rotor_speed - a.rotor_speed);
  p.rotor_accel = a.rotor_accel + w * (b.rotor_accel - a.rotor_accel);
  return p;
}

}  // namespace quadjoule
