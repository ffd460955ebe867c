// Re-planning in flight (docs/replan.md): the request, the worker thread, the triggers and the switch.
#include "quadjoule/replan/replan.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include "quadjoule/io/error.hpp"
#include "quadjoule/model/aero.hpp"

namespace quadjoule {

const char* to_string(ReplanTrigger t) {
  switch (t) {
    case ReplanTrigger::Event: return "event";
    case ReplanTrigger::Wind: return "wind";
    case ReplanTrigger::TrackingError: return "tracking_error";
    case ReplanTrigger::Period: return "period";
    case ReplanTrigger::Recovery: return "recovery";
  }
  return "?";
}

std::vector<double> waypoint_times(const Trajectory& plan, const std::vector<Vec3>& waypoints) {
  std::vector<double> times;
  const auto& ivs = plan.intervals();
  std::size_t j = 0;
  double after = 0.0;
  for (const Vec3& w : waypoints) {
    const double tol = 1e-6 * std::max(1.0, w.norm());
    bool found = false;
    for (; j < ivs.size(); ++j) {
      const Vec3 end = ivs[j].states.row(ivs[j].states.rows() - 1).segment<3>(os::x).transpose();
      if ((end - w).norm() <= tol) {
        times.push_back(ivs[j].t1);
        after = ivs[j].t1;
        ++j;
        found = true;
        break;
      }
    }
    if (found) continue;
    // Not pinned on a boundary (not the LGR planner's waypoint): the closest sample after the last one.
    double best_t = after, best_d = 1e300;
    for (double t = after; t <= plan.duration(); t += 0.01) {
      const double d = (plan.state(t).segment<3>(os::x) - w).norm();
      if (d < best_d) {
        best_d = d;
        best_t = t;
      }
    }
    times.push_back(best_t);
    after = best_t;
    j = 0;
    while (j < ivs.size() && ivs[j].t1 <= best_t) ++j;
  }
  return times;
}

ReplanRequest make_replan_request(const Mission& mission, std::shared_ptr<const Trajectory> current, double tau,
                                  double t_switch, const OcpState& state, const Vec3& wind, bool waypoints_changed) {
  if (!current || current->empty()) throw InputError("replan: no current plan");
  ReplanRequest req;
  req.t_switch = t_switch;
  const double tf_old = current->duration();
  Mission& m = req.mission;
  m = mission;
  m.events.clear();
  m.start = state.segment<3>(os::x);
  m.start_yaw = state(os::psi);
  m.wind = wind;
  m.tf_min = 0.1;
  if (mission.final_time) m.final_time = std::max(0.2, *mission.final_time - t_switch);
  if (mission.tf_max > 0.0) m.tf_max = std::max(1.0, mission.tf_max - t_switch);
  PlanStart& s = req.start;
  s.state = state;

  // The waypoints still ahead and when the current plan passes them.
  std::vector<Vec3> ahead;
  std::vector<double> ahead_t;  // on the current plan's clock
  if (waypoints_changed) {
    ahead = mission.waypoints;
  } else {
    const std::vector<double> wt = waypoint_times(*current, mission.waypoints);
    for (std::size_t i = 0; i < mission.waypoints.size(); ++i)
      if (wt[i] > tau + 1e-3 && (mission.waypoints[i] - m.start).norm() > 0.05) {
        ahead.push_back(mission.waypoints[i]);
        ahead_t.push_back(wt[i]);
      }
  }
  // A point the vehicle is already on is no leg.
  while (!ahead.empty() && (ahead.front() - m.start).norm() <= 0.05) {
    ahead.erase(ahead.begin());
    if (!ahead_t.empty()) ahead_t.erase(ahead_t.begin());
  }
  m.waypoints = ahead;
  // The route's guess when the old plan does not fly this route: new waypoints, or a goal moved after
  // (or just before) the old plan ended, where its remainder is a hover.
  const double left = tf_old - tau, moved = (mission.goal - current->state(tf_old).segment<3>(os::x)).norm();
  if (waypoints_changed || (moved > 0.5 && left < 0.5)) return req;

  // Guess: the current plan's remainder, phase by phase; the last phase stretched with its leg's length
  // when the goal moved, and shifted onto the new goal.
  const Vec3 old_end = current->state(tf_old).segment<3>(os::x);
  std::vector<double> bounds = {tau};
  bounds.insert(bounds.end(), ahead_t.begin(), ahead_t.end());
  bounds.push_back(std::max(tf_old, tau + 0.2));
  for (std::size_t p = 0; p + 1 < bounds.size(); ++p) s.phase_durations.push_back(std::max(0.05, bounds[p + 1] - bounds[p]));
  const Vec3 last_from = ahead.empty() ? m.start : ahead.back();
  const double old_len = (old_end - last_from).norm(), new_len = (m.goal - last_from).norm();
  if (old_len > 0.5 || new_len > 0.5) s.phase_durations.back() *= std::clamp(std::sqrt(std::max(new_len, 0.5) / std::max(old_len, 0.5)), 0.5, 2.0);
  s.previous = current.get();
  s.previous_t0 = tau;
  s.goal_shift = m.goal - old_end;
  s.near = s.goal_shift.norm() < 0.5 && (wind - current->wind()).norm() < 0.5;
  // Mesh: the current plan's interval boundaries inside each remaining phase (already refined where the
  // plan needs it); the interval cut by the switch merges into the next when less than 30 % of it is left.
  for (std::size_t p = 0; p + 1 < bounds.size(); ++p) {
    const double a = bounds[p], b = bounds[p + 1];
    std::vector<double> e = {0.0};
    for (const TrajectoryInterval& iv : current->intervals()) {
      if (!(iv.t1 > a + 1e-9 && iv.t1 < b - 1e-9)) continue;
      const bool cut = iv.t0 < a - 1e-9;
      if (cut && iv.t1 - a < 0.3 * (iv.t1 - iv.t0)) continue;
      e.push_back((iv.t1 - a) / (b - a));
    }
    e.push_back(1.0);
    if (e.size() < 3) e = {0.0, 0.5, 1.0};
    // Each new interval gets 5 points, not the old interval's degree: the plan was refined to its own
    // tolerance (1e-6), a re-plan solves to 1e-4, and since the planner refines for a tenth of its
    // tolerance the old degrees only made the re-plan dearer (bench_replan p95 194-201 ms with them,
    // 186-188 ms without; docs/replan.md, "Why these defaults").
    const std::vector<int> pts(e.size() - 1, 5);
    s.interval_edges.push_back(std::move(e));
    s.interval_points.push_back(std::move(pts));
  }
  req.previous = std::move(current);
  return req;
}

Vec3 estimate_wind(const Params& params, const Vec3& velocity, const Vec3& disturbance, const Vec3& assumed) {
  if (params.aero.none() || !velocity.allFinite() || !disturbance.allFinite()) return assumed;
  const double m = params.vehicle.mass;
  const Eigen::Vector2d target = aero_force(params.aero, velocity, assumed).head<2>() + m * disturbance.head<2>();
  Vec3 w = assumed;
  for (int it = 0; it < 12; ++it) {
    const Eigen::Vector2d r = aero_force(params.aero, velocity, w).head<2>() - target;
    if (r.norm() < 1e-9 * m) break;
    Eigen::Matrix2d J;
    for (int c = 0; c < 2; ++c) {
      Vec3 wp = w;
      wp(c) += 1e-4;
      J.col(c) = (aero_force(params.aero, velocity, wp).head<2>() - aero_force(params.aero, velocity, w).head<2>()) / 1e-4;
    }
    if (std::abs(J.determinant()) < 1e-12) break;
    w.head<2>() -= J.inverse() * r;
  }
  if (!w.allFinite() || (w - assumed).norm() > 30.0) return assumed;
  return w;
}

// --- InFlightPlanner ---------------------------------------------------------------------------------------

InFlightPlanner::InFlightPlanner(Params params) : params_(std::move(params)) {}

InFlightPlanner::~InFlightPlanner() { cancel(); }

bool InFlightPlanner::start(ReplanRequest request, const PlannerSettings& settings, double reference_Ts, int reference_extra) {
  if (future_.valid()) return false;
  request_ = std::move(request);
  request_.start.previous = request_.previous.get();
  stop_.store(false);
  PlannerSettings s = settings;
  s.stop = &stop_;
  const auto t0 = started_ = std::chrono::steady_clock::now();
  future_ = std::async(std::launch::async, [this, s, t0, reference_Ts, reference_extra] {
    ReplanOutcome out;
    try {
      out.plan = plan_mission(params_, request_.mission, s, request_.start);
    } catch (const std::exception& e) {
      out.plan.info.status = PlanStatus::SolverFailed;
      out.plan.info.message = e.what();
    }
    if (succeeded(out.plan.info.status) && reference_Ts > 0.0)
      out.table = make_reference(out.plan.trajectory, reference_Ts, reference_extra);
    out.latency = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
  });
  return true;
}

std::optional<ReplanOutcome> InFlightPlanner::poll() { return wait(0.0); }

std::optional<ReplanOutcome> InFlightPlanner::wait(double seconds) {
  if (!future_.valid()) return std::nullopt;
  if (seconds >= 0.0 && future_.wait_for(std::chrono::duration<double>(seconds)) != std::future_status::ready) return std::nullopt;
  return future_.get();
}

void InFlightPlanner::cancel() {
  if (!future_.valid()) return;
  stop_.store(true);
  future_.wait();
  future_ = {};
}

// --- FlightReplanner ---------------------------------------------------------------------------------------

FlightReplanner::FlightReplanner(const Params& params, std::shared_ptr<const Trajectory> plan, Mission mission,
                                 const ControllerSettings& controller, const ReplanSettings& replan)
    : params_(params), mission_(std::move(mission)), controller_(controller), replan_(replan), current_(std::move(plan)), planner_(params) {
  if (!current_ || current_->empty()) throw InputError("replan: no plan to re-plan");
}

Mission FlightReplanner::mission_of(const Trajectory& plan) {
  Mission m;
  m.start = plan.state(0.0).segment<3>(os::x);
  m.goal = plan.state(plan.duration()).segment<3>(os::x);
  return m;
}

bool FlightReplanner::request(const Measurement& m, double tau, double tau_switch, const std::optional<Vec3>& wind) {
  if (!(tau_switch > tau)) throw InputError(fmt::format("replan: tau_switch {} s must come after tau {} s", tau_switch, tau));
  if (planner_.busy() || ready_) return false;
  const Vec3 w = wind.value_or(current_->wind());
  const OcpState x = predicted_state(m, *current_, tau, tau_switch, params_, w, mission_.bounds, controller_, replan_.predict_loop);
  return planner_.start(make_replan_request(mission_, current_, tau_switch, tau_switch, x, w), replan_.planner, controller_.Ts,
                        controller_.horizon + 2);
}

FlightReplanner::Poll FlightReplanner::poll(double* solve_seconds, std::string* message) {
  if (ready_) return Poll::Ready;
  if (!planner_.busy()) return Poll::Idle;
  std::optional<ReplanOutcome> out = planner_.poll();
  if (!out) return Poll::Solving;
  if (solve_seconds) *solve_seconds = out->latency;
  if (!succeeded(out->plan.info.status) || !out->table) {
    if (message) *message = fmt::format("{}: {}", to_string(out->plan.info.status), out->plan.info.message);
    return Poll::Failed;
  }
  ready_ = std::move(out);
  return Poll::Ready;
}

bool FlightReplanner::switch_to(Controller& controller) {
  if (!ready_ || !controller.replace_reference(std::move(*ready_->table))) return false;
  current_ = std::make_shared<const Trajectory>(std::move(ready_->plan.trajectory));
  mission_.waypoints = planner_.request().mission.waypoints;
  ready_.reset();
  return true;
}

// --- ReplanMetrics -----------------------------------------------------------------------------------------

nlohmann::json ReplanMetrics::to_json() const {
  nlohmann::json j = {{"requested", requested},
                      {"switched", switched},
                      {"failed", failed},
                      {"late", late},
                      {"dropped", dropped},
                      {"latency_p50_s", latency_p50},
                      {"latency_p95_s", latency_p95},
                      {"latency_max_s", latency_max},
                      {"planned_energy_J", planned_energy},
                      {"plan_end_s", plan_end}};
  nlohmann::json rs = nlohmann::json::array();
  for (const ReplanRecord& r : records)
    rs.push_back({{"trigger", to_string(r.trigger)},
                  {"t_request_s", r.t_request},
                  {"t_switch_s", r.t_switch},
                  {"outcome", r.outcome},
                  {"latency_s", r.latency},
                  {"tf_s", r.tf},
                  {"energy_J", r.energy},
                  {"wind_mps", {r.wind(0), r.wind(1), r.wind(2)}},
                  {"nodes", r.nodes},
                  {"nlp_iterations", r.nlp_iterations}});
  j["records"] = std::move(rs);
  return j;
}

// --- ReplanningController ----------------------------------------------------------------------------------

namespace {

/// A plan's energy over [a, b] of its own clock [J] (trapezoid, 2 ms).
double energy_between(const Trajectory& plan, double a, double b) {
  b = std::min(b, plan.duration());
  if (!(b > a)) return 0.0;
  const int n = std::max(1, static_cast<int>(std::ceil((b - a) / 2e-3)));
  const double h = (b - a) / n;
  double e = 0.0, last = plan.sample(a).power;
  for (int i = 1; i <= n; ++i) {
    const double p = plan.sample(a + i * h).power;
    e += 0.5 * h * (p + last);
    last = p;
  }
  return e;
}

}  // namespace

namespace {
/// Sets the roll and pitch of `x` (at its yaw) that point the thrust along `T` [N], and its rotor speeds to
/// `rotors` scaled to |T|, within the planner's band [(1 + m) O_min, (1 - m) O_max]. Does nothing for a
/// vanishing thrust.
void fly_thrust(OcpState& x, const Vec3& T, const Vec4& rotors, const Params& params, const PlanBounds& bounds) {
  const double thrust = T.norm();
  if (!(thrust > 1e-6)) return;
  const double rotor_min = (1.0 + bounds.rotor_margin) * params.vehicle.rotor_speed_min;
  const double rotor_max = (1.0 - bounds.rotor_margin) * params.vehicle.rotor_speed_max;
  const Eigen::Vector2d tilt = tilt_along(T / thrust, x(os::psi));
  x(os::phi) = tilt(0);
  x(os::theta) = tilt(1);
  const double given = params.vehicle.cT * rotors.squaredNorm();
  const double scale = given > 0.0 ? std::sqrt(thrust / given) : 1.0;
  for (int i = 0; i < 4; ++i) x(os::O1 + i) = std::clamp(scale * rotors(i), rotor_min, rotor_max);
}
}  // namespace

Eigen::Matrix2d error_after(double p1, double p2, double dt) {
  const double kp = p1 * p2, kd = -(p1 + p2);
  Eigen::Matrix2d A;
  A << 0.0, 1.0, -kp, -kd;
  const Eigen::Matrix2d I = Eigen::Matrix2d::Identity();
  // exp(A dt) by Sylvester's formula for distinct poles, and its limit for a double pole.
  if (std::abs(p1 - p2) < 1e-6 * std::max(1.0, std::abs(p1))) {
    const double l = 0.5 * (p1 + p2);
    return std::exp(l * dt) * ((1.0 - l * dt) * I + dt * A);
  }
  const double e1 = std::exp(p1 * dt), e2 = std::exp(p2 * dt);
  return ((p1 * e2 - p2 * e1) / (p1 - p2)) * I + ((e1 - e2) / (p1 - p2)) * A;
}

OcpState predicted_state(const Measurement& m, const Trajectory& plan, double tau, double tau_switch, const Params& params,
                         const Vec3& wind, const PlanBounds& bounds, const ControllerSettings& loop, bool predict_loop) {
  const OcpState now = plan.state(tau);
  const TrajectorySample then = plan.sample(tau_switch);
  OcpState x = then.state;
  // The plan there, off by what the position loop leaves over the lead of the error it tracks now (or,
  // without predict_loop, all of that error).
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector2d e0(now(os::x + i) - m.position(i), now(os::vx + i) - m.velocity(i));
    const Eigen::Vector2d e = predict_loop ? Eigen::Vector2d(error_after(loop.pole1(i), loop.pole2(i), tau_switch - tau) * e0) : e0;
    x(os::x + i) = then.state(os::x + i) - e(0);
    x(os::vx + i) = then.state(os::vx + i) - e(1);
  }
  // The thrust with which the model, in the new plan's wind, flies the old plan's acceleration there: the
  // new plan starts on the same acceleration (no jump in the reference the position loop feeds forward),
  // and the controller's disturbance estimate goes on compensating what no plan models.
  const VehicleParams& v = params.vehicle;
  const Vec3 T = v.mass * (then.acceleration + Vec3(0.0, 0.0, v.gravity)) - aero_force(params.aero, Vec3(x.segment<3>(os::vx)), wind);
  if (then.acceleration.allFinite()) fly_thrust(x, T, then.state.segment<4>(os::O1), params, bounds);
  return x;
}

void shape_event_replan(Mission& mission, const OcpState& start, const ReplanSettings& replan, double hover_speed) {
  PlanBounds& b = mission.bounds;
  if (replan.event_angle_max_deg > 0.0) {
    const double tilt = std::max(std::abs(start(os::phi)), std::abs(start(os::theta))) * 180.0 / std::numbers::pi;
    b.angle_max_deg = std::min(b.angle_max_deg, std::max(replan.event_angle_max_deg, tilt + 5.0));
  }
  if (replan.rate_max > 0.0) {
    const double bound = std::min(replan.rate_max, b.rate_max.value_or(replan.rate_max));
    b.rate_max = std::max(bound, start.segment<3>(os::p).cwiseAbs().maxCoeff() + 0.5);
  }
  if (replan.rotor_floor > 0.0) {
    const double floor = std::max(replan.rotor_floor * hover_speed, b.rotor_speed_min.value_or(0.0));
    b.rotor_speed_min = std::min(floor, start.segment<4>(os::O1).minCoeff() - 1.0);
  }
}

OcpState hover_state(const Measurement& m, const Params& params, const Vec3& wind, const PlanBounds& bounds) {
  OcpState x = OcpState::Zero();
  x.segment<3>(os::x) = m.position;
  x.segment<3>(os::vx) = m.velocity;
  x(os::psi) = m.euler(2);
  const VehicleParams& v = params.vehicle;
  x.segment<4>(os::O1).setConstant(params.hover_speed());  // equal rotors, scaled to the thrust below
  fly_thrust(x, v.mass * Vec3(0.0, 0.0, v.gravity) - aero_force(params.aero, m.velocity, wind), x.segment<4>(os::O1), params, bounds);
  return x;
}

namespace {
/// The cascade's settings under a re-planner: with `after_recovery` a recovery ends in the hover, for the
/// re-plan from there.
ControllerSettings inner_settings(ControllerSettings s, const ReplanSettings& r) {
  if (r.after_recovery) s.recovery.resume = false;
  return s;
}
}  // namespace

ReplanningController::ReplanningController(const Params& params, const ControllerSettings& settings,
                                           std::shared_ptr<const Trajectory> plan, const Mission& mission,
                                           const ReplanSettings& replan)
    : params_(params),
      settings_(settings),
      replan_(replan),
      mission_(mission),
      c_(params, inner_settings(settings, replan), make_reference(*plan, settings.Ts, settings.horizon + 2)),
      planner_(params) {
  if (!(replan_.lead >= settings.Ts)) throw InputError(fmt::format("replan: lead {} s is shorter than a control step", replan_.lead));
  mission_.goal = plan->state(plan->duration()).segment<3>(os::x);
  wind_estimate_ = wind_slow_ = plan->wind();
  plans_.emplace_back(0.0, std::move(plan));
}

ControlOutput ReplanningController::step(const Measurement& m) noexcept {
  const double Ts = settings_.Ts, t = static_cast<double>(k_) * Ts;
  try {
    if (switch_step_ >= 0 && k_ >= switch_step_) resolve(t, m);
    maybe_request(m, t);
  } catch (const std::exception&) {
    // A request that could not be made (allocation, a malformed remainder) is no re-plan; the flight goes on.
    ++metrics_.failed;
  }
  const ControlOutput out = c_.step(m);
  // The wind the observer's disturbance points at, low-passed; how long it has departed from the plan's.
  if (!out.recovering && m.velocity.allFinite()) {
    const Vec3 assumed = plans_.back().second->wind();
    const Vec3 w = estimate_wind(params_, m.velocity, c_.disturbance(), assumed);
    wind_estimate_ += (Ts / (replan_.wind_time + Ts)) * (w - wind_estimate_);
    wind_slow_ += (Ts / (replan_.wind_settle_time + Ts)) * (w - wind_slow_);
    // Departed, and settled: the fast and the slow estimate agree (the observer has converged).
    const bool departed = replan_.wind_threshold > 0.0 && estimate_departs_from(assumed) &&
                          (wind_estimate_ - wind_slow_).head<2>().norm() < replan_.wind_settled;
    wind_departed_for_ = departed ? wind_departed_for_ + Ts : 0.0;
  }
  ++k_;
  return out;
}

bool ReplanningController::estimate_departs_from(const Vec3& w) const {
  return (wind_estimate_ - w).head<2>().norm() > replan_.wind_threshold;
}

void ReplanningController::maybe_request(const Measurement& m, double t) {
  // Mission events happen at their time, whether or not a re-plan follows.
  while (next_event_ < mission_.events.size() && t >= mission_.events[next_event_].t - 1e-9) {
    const MissionEvent& e = mission_.events[next_event_++];
    if (e.goal) mission_.goal = *e.goal;
    if (e.waypoints) {
      mission_.waypoints = *e.waypoints;
      waypoints_changed_ = true;
    }
    event_pending_ = true;
  }
  if (planner_.busy() || switch_step_ >= 0) return;
  // A recovery has ended and the vehicle holds the hover: re-plan from there (at most once a
  // min_interval, so a failed solve is tried again).
  const bool held = replan_.after_recovery && settings_.recovery.enabled && c_.holding();
  if (!c_.on_plan() && !held) return;
  const double Ts = settings_.Ts;
  const std::shared_ptr<const Trajectory>& current = plans_.back().second;
  const double tau = c_.plan_clock() * Ts;  // the current plan's clock at this step (held while recovering)
  if (held) {
    if (t - last_request_ < replan_.min_interval - 1e-9 && last_trigger_ == ReplanTrigger::Recovery) return;
    mission_.bounds.angle_max_deg = std::min(mission_.bounds.angle_max_deg, replan_.recovery_angle_max_deg);
    const long lead_steps = std::max(1L, std::lround(replan_.lead / Ts));
    const Vec3 w = estimate_departs_from(current->wind()) ? wind_estimate_ : current->wind();
    const double t_switch = t + static_cast<double>(lead_steps) * Ts;
    const OcpState x = hover_state(m, params_, w, mission_.bounds);
    // From the hover the old plan's remainder is no guess (it flies on at speed, at the old bounds): the
    // route's guess to the waypoints still ahead.
    Mission ahead = mission_;
    shape_event_replan(ahead, x, replan_, params_.hover_speed());
    ahead.waypoints = make_replan_request(mission_, current, tau, t_switch, x, w, waypoints_changed_).mission.waypoints;
    start_request(make_replan_request(ahead, current, tau, t_switch, x, w, true), ReplanTrigger::Recovery, t, lead_steps, tau, w);
    return;
  }
  const double err = (m.position - c_.tracked().position).norm();
  const bool wind = wind_departed_for_ >= replan_.wind_dwell;
  std::optional<ReplanTrigger> trigger;
  if (event_pending_) trigger = ReplanTrigger::Event;
  else if (wind) trigger = ReplanTrigger::Wind;
  else if (replan_.error_threshold > 0.0 && err > replan_.error_threshold) trigger = ReplanTrigger::TrackingError;
  else if (replan_.period > 0.0 && t - last_request_ >= replan_.period - 1e-9) trigger = ReplanTrigger::Period;
  if (!trigger) return;
  const long lead_steps = std::max(1L, std::lround(replan_.lead / Ts));
  const double t_switch = t + static_cast<double>(lead_steps) * Ts, tau_switch = tau + static_cast<double>(lead_steps) * Ts;
  const double min_interval = *trigger == ReplanTrigger::Period ? replan_.period : replan_.min_interval;
  if (*trigger != ReplanTrigger::Event &&
      (t - last_request_ < min_interval - 1e-9 || current->duration() - tau_switch < replan_.min_remaining))
    return;
  const Vec3 plan_wind = current->wind();
  const bool new_wind = wind || estimate_departs_from(plan_wind);
  const Vec3 w = new_wind ? wind_estimate_ : plan_wind;
  const OcpState state = predicted_state(m, *current, tau, tau_switch, params_, w, mission_.bounds, settings_, replan_.predict_loop);
  Mission ahead = mission_;
  if (*trigger == ReplanTrigger::Event) shape_event_replan(ahead, state, replan_, params_.hover_speed());
  if (new_wind && replan_.wind_angle_max_deg > 0.0) {
    const double tilt = std::max(std::abs(state(os::phi)), std::abs(state(os::theta))) * 180.0 / std::numbers::pi;
    ahead.bounds.angle_max_deg = std::min(ahead.bounds.angle_max_deg, std::max(replan_.wind_angle_max_deg, tilt + 5.0));
  }
  start_request(make_replan_request(ahead, current, tau_switch, t_switch, state, w, waypoints_changed_), *trigger, t, lead_steps,
                tau_switch, w);
}

void ReplanningController::start_request(ReplanRequest req, ReplanTrigger trigger, double t, long lead_steps, double tau_switch,
                                         const Vec3& w) {
  const double Ts = settings_.Ts, t_switch = req.t_switch;
  req.trigger = trigger;
  req.t_request = t;
  last_request_ = t;
  last_trigger_ = trigger;
  event_pending_ = false;
  waypoints_changed_ = false;
  wind_departed_for_ = 0.0;
  ++metrics_.requested;
  ReplanRecord rec;
  rec.trigger = trigger;
  rec.t_request = t;
  rec.t_switch = t_switch;
  rec.wind = w;
  metrics_.records.push_back(rec);
  // A deterministic flight waits for the solve, so nothing of the wall clock may decide its outcome: the
  // planner's wall-time limit is lifted (the iteration limits still bound the solve).
  PlannerSettings ps = replan_.planner;
  if (!replan_.wall_clock) ps.time_limit = 0.0;
  if (!planner_.start(std::move(req), ps, Ts, settings_.horizon + 2)) return;
  switch_step_ = k_ + lead_steps;
  clock_at_switch_ = tau_switch;
}

void ReplanningController::resolve(double t, const Measurement& m) {
  switch_step_ = -1;
  ReplanRecord& rec = metrics_.records.back();
  std::optional<ReplanOutcome> r;
  if (replan_.wall_clock) {
    // What is left of the lead in wall time (the simulation runs faster than real time).
    r = planner_.wait(std::max(0.0, replan_.lead - planner_.elapsed()));
  } else {
    r = planner_.wait(-1.0);
  }
  if (!r) {
    planner_.cancel();
    ++metrics_.late;
    rec.outcome = "late";
    return;
  }
  latencies_.push_back(r->latency);
  rec.latency = r->latency;
  rec.nodes = r->plan.info.nodes;
  rec.nlp_iterations = r->plan.info.nlp_iterations;
  if (replan_.wall_clock && r->latency > replan_.lead) {
    ++metrics_.late;
    rec.outcome = "late";
    return;
  }
  if (!succeeded(r->plan.info.status) || !r->table) {
    ++metrics_.failed;
    rec.outcome = fmt::format("failed: {}: {}", to_string(r->plan.info.status), r->plan.info.message);
    return;
  }
  rec.tf = r->plan.info.tf;
  rec.energy = r->plan.info.energy;
  // The lead's prediction missed (a gust over the lead): the position loop would see the miss as a
  // velocity error at once (the offset's slew bound starts afresh at a new reference), kd times it. The
  // old plan is kept; a wind or tracking-error trigger that still holds asks again. Not for a re-plan
  // from the hover, which starts from the measured state, nor for a mission event, whose new goal or
  // waypoints must be flown; and a recovery during the lead is reported as such (below).
  const bool clock_ran = std::abs(c_.plan_clock() * settings_.Ts - clock_at_switch_) <= 1e-6;
  if (replan_.start_speed_error_max > 0.0 && clock_ran && rec.trigger != ReplanTrigger::Recovery &&
      rec.trigger != ReplanTrigger::Event &&
      (m.velocity - r->table->points.front().velocity).norm() > replan_.start_speed_error_max) {
    ++metrics_.dropped;
    rec.outcome = "dropped: off its start";
    return;
  }
  // A recovery during the lead held the plan's clock: the new plan starts where the vehicle is not. A
  // re-plan after a recovery takes over the hover the vehicle holds.
  const bool switched = rec.trigger == ReplanTrigger::Recovery
                            ? c_.resume_with(std::move(*r->table))
                            : clock_ran && c_.replace_reference(std::move(*r->table));
  if (!switched) {
    ++metrics_.dropped;
    rec.outcome = "dropped: recovering";
    return;
  }
  rec.outcome = "switched";
  ++metrics_.switched;
  metrics_.planned_energy += energy_between(*plans_.back().second, 0.0, clock_at_switch_);
  mission_.waypoints = planner_.request().mission.waypoints;
  plans_.emplace_back(t, std::make_shared<const Trajectory>(std::move(r->plan.trajectory)));
}

ReplanMetrics ReplanningController::finish() {
  planner_.cancel();
  if (switch_step_ >= 0) {
    switch_step_ = -1;
    metrics_.records.back().outcome = "dropped: the flight ended";
    ++metrics_.dropped;
  }
  ReplanMetrics out = metrics_;
  const std::shared_ptr<const Trajectory>& current = plans_.back().second;
  out.planned_energy += energy_between(*current, 0.0, current->duration());
  out.plan_end = plan_end();
  if (!latencies_.empty()) {
    std::vector<double> sorted = latencies_;
    std::sort(sorted.begin(), sorted.end());
    out.latency_p50 = nearest_rank(sorted, 0.5);
    out.latency_p95 = nearest_rank(sorted, 0.95);
    out.latency_max = sorted.back();
  }
  return out;
}

ReplanFlight track_replan(const Params& plant_params, const Params& controller_params, const ControllerSettings& settings,
                          std::shared_ptr<const Trajectory> plan, const Mission& mission, double energy_plan,
                          const TrackOptions& opt, const ReplanSettings& replan) {
  if (!plan || plan->empty()) throw InputError("track: no plan to fly");
  const long ratio = std::lround(settings.Ts / opt.plant_dt);
  if (ratio < 1 || std::abs(ratio * opt.plant_dt - settings.Ts) > 1e-9)
    throw InputError(fmt::format("track: the inner sample time {} s must be a multiple of the plant step {} s", settings.Ts, opt.plant_dt));
  const double tf = plan->duration();
  // A goal moved in flight may lengthen the flight: room for a second plan after the last event.
  const double events_end = mission.events.empty() ? 0.0 : mission.events.back().t + tf;
  const long max_steps = static_cast<long>(std::ceil((std::max(tf, events_end) + opt.max_extra_time) / settings.Ts));
  FlightVehicle vehicle(plant_params, plan->wind(), opt.wind, opt.plant_dt, settings.Ts, tf);
  {
    const OcpState s0 = plan->state(0.0);
    vehicle.start_at_hover(s0.segment<3>(os::x), s0(os::psi));
  }
  Navigation navigation(opt.sensors, plant_params, controller_params, settings.Ts, opt.plant_dt, vehicle.state());
  FlightMeasures measures(opt, tf, energy_plan, plan->state(tf).segment<3>(os::x), plant_params.vehicle, max_steps);
  ReplanningController controller(controller_params, settings, plan, mission, replan);
  std::optional<FlightRecorder> recorder;
  if (opt.record) recorder.emplace();
  const long steps = fly(vehicle, navigation, controller, measures, recorder ? &*recorder : nullptr, settings.Ts, ratio, max_steps, opt.stop,
                         opt.max_extra_time);
  ReplanFlight out;
  out.track.metrics = measures.finish(steps, settings.Ts, vehicle, navigation.finish(steps));
  out.track.metrics.interrupted = opt.stop && opt.stop->load();
  if (recorder) out.track.series = recorder->take();
  out.replan = controller.finish();
  out.plans = controller.plans();
  return out;
}

McFlight replanning_mc_flight(std::shared_ptr<const Trajectory> plan, const Mission& mission, double energy_plan,
                              const ReplanSettings& replan) {
  return [plan = std::move(plan), mission, energy_plan, replan](const Params& plant, const Params& params, const ControllerSettings& controller,
                                                             const TrackOptions& options, McRun& run) {
    TrackOptions once_options = options;
    once_options.record = false;
    const TrackResult once = track_plan(plant, params, controller, *plan, energy_plan, once_options);
    ReplanFlight f = track_replan(plant, params, controller, plan, mission, energy_plan, options, replan);
    McReplanStats x;
    x.requested = f.replan.requested;
    x.switched = f.replan.switched;
    x.failed = f.replan.failed;
    x.late = f.replan.late;
    x.dropped = f.replan.dropped;
    for (const ReplanRecord& r : f.replan.records)
      if (r.latency > 0.0) x.latencies.push_back(r.latency);
    x.energy_once = once.metrics.energy_at_completion;
    x.completion_once = once.metrics.completion_time;
    x.energy_at_arrival_once = once.metrics.energy_at_arrival;
    x.diverged_once = once.metrics.diverged;
    run.replan = std::move(x);
    return std::move(f.track);
  };
}

}  // namespace quadjoule
