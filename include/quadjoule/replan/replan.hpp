#pragma once
// Re-planning in flight (docs/replan.md): the least-energy problem solved again from where the vehicle
// will be, to the waypoints and goal still ahead, on a thread of its own beside the control loop, when
// the wind, the goal or the tracking changes.
//
//   make_replan_request   what to solve: the remaining mission from the state at the switch time, warm
//                         from the current plan's remainder (its guess and its mesh)
//   InFlightPlanner       solves one request at a time on its worker thread; poll or wait for it
//   ReplanningController  the MPC cascade plus the triggers and the switch: a FlightController
//   track_replan          one flight with it (track_plan's loop, the same measures)

#include <atomic>
#include <chrono>
#include <future>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "quadjoule/plan/mission.hpp"
#include "quadjoule/plan/planner.hpp"
#include "quadjoule/sim/closed_loop.hpp"
#include "quadjoule/sim/flight_loop.hpp"
#include "quadjoule/sim/monte_carlo.hpp"

namespace quadjoule {

/// What made a re-plan.
enum class ReplanTrigger { Event, Wind, TrackingError, Period, Recovery };
const char* to_string(ReplanTrigger t);

/// When to re-plan and how hard to try.
struct ReplanSettings {
  /// s: a re-plan requested at t starts at t + lead (the switch); the solve must be done by then. The
  /// new plan starts from the state predicted for the switch.
  double lead = 0.3;
  /// false (default, deterministic): the flight waits at the switch for the solve, however long it took
  /// on this machine, so seeded flights give the same result everywhere; the measured latency is reported.
  /// true: a solve not finished `lead` seconds of wall time after its request is dropped as late.
  bool wall_clock = false;
  double period = 0.0;           ///< s between periodic re-plans; 0: none
  /// m/s: re-plan when the wind estimated from the observer departs this far (horizontally) from the wind
  /// the plan assumed; 0: never. The plan is then made in the estimated wind.
  double wind_threshold = 1.5;
  double wind_time = 0.3;        ///< s: time constant of the wind estimate's low-pass (the value planned for)
  double wind_settle_time = 0.6; ///< s: time constant of a slower low-pass beside it ...
  double wind_settled = 0.6;     ///< m/s: ... which the fast one must agree with (the estimate has settled)
  double wind_dwell = 0.3;       ///< s the departure, settled, must last
  double error_threshold = 0.0;  ///< m: re-plan when the position error exceeds this; 0: never
  double min_interval = 1.0;     ///< s from take-off or the last request to a wind or tracking-error request
  /// s: no wind, tracking-error or periodic request whose switch leaves the plan less than this (a mission
  /// event's always goes, as does the re-plan from the hover after a recovery), so the final flip is not
  /// re-made. Larger: fewer late re-plans, and less of the flight that a re-plan can improve. Why 1.3:
  /// docs/replan.md, "Why these defaults".
  double min_remaining = 1.3;
  /// After a recovery the vehicle holds the hover where it settled and a re-plan from there to the
  /// remaining waypoints and the goal (in the estimated wind) takes over: the "resume" of a flight stack.
  /// false (the default): the controller blends back into the old plan at its held clock
  /// (RecoverySettings::resume). A solve from the hover is far from the old plan's, so each takes seconds
  /// (docs/replan.md, "Why these defaults").
  bool after_recovery = false;
  /// deg: after a recovery the rest of the flight is planned with roll and pitch within this (or the
  /// mission's bound, if tighter): the plan that led out of the envelope was too hard to fly here.
  double recovery_angle_max_deg = 30.0;
  /// deg: a re-plan made in a wind estimate that departed from the plan's plans roll and pitch within this
  /// (at least the tilt at the switch + 5 deg, so that the start is inside; or the mission's bound, if
  /// tighter), leaving the controller margin against the wind's gusts; 0: the mission's bound. Smaller:
  /// gentler re-plans that arrive later (docs/replan.md, "Why these defaults").
  double wind_angle_max_deg = 40.0;
  /// rad/s: a re-plan for a mission event (and one after a recovery) plans its body rates (roll, pitch, yaw)
  /// within this (at least the rate at the switch + 0.5, so that the start is inside; or the mission's
  /// bound, if tighter); 0: the mission's. Periodic, wind and tracking-error re-plans keep the mission's
  /// (at 2 rad/s a periodic re-plan of the nominal flight cost 2.6 % more energy for nothing).
  /// The least-energy re-plan of a goal moved in flight flips at 4-5 rad/s in roll and pitch at once, which
  /// the cascade does not follow: `{t: 1.2, goal: [12, 20, 14]}` on the default mission strayed 16 m into
  /// the recovery, and flies within 1 cm at 2 rad/s (docs/replan.md, "Why these defaults").
  double rate_max = 2.0;
  /// The same re-plans keep their rotor speeds at or above this share of the hover speed (at most the
  /// slowest rotor at the switch; or the mission's floor, if higher); 0: the mission's. The least-energy
  /// re-plan of a goal moved 5 m down while climbing coasts with the rotors at their lower bound, where
  /// no moment is left for the attitude: 10 m astray into the recovery, within 1 cm with a floor of 0.5.
  double rotor_floor = 0.5;
  /// deg: the same re-plans plan roll and pitch within this (at least the tilt at the switch + 5; or the
  /// mission's bound, if tighter); 0: the mission's. Each Euler angle at 60 deg is a 75 deg tilt when both
  /// are: the re-plan of a goal moved 8 m back flew there and the recovery took it 8 m astray; within
  /// 1 cm at 50 deg.
  double event_angle_max_deg = 50.0;
  /// How a re-plan's start is predicted over the lead (predicted_state): true, the plan there off by the
  /// tracking error the position loop leaves of today's; false, the measured state moved on by the plan's
  /// own change (the loop's correction over the lead ignored: periodic re-plans at 0.3 s swung the starts
  /// by 0.5 m/s and lost the nominal flight; kept for the regression flights measured with it).
  bool predict_loop = true;
  /// m/s: at the switch, a wind, tracking-error or periodic re-plan whose start velocity (the one
  /// predicted at the request) differs from the measured velocity by more than this is dropped, outcome
  /// "dropped: off its start", and the old plan kept. Switched in, the position loop would see the miss as
  /// a velocity error at once (the offset's slew bound starts afresh at a new reference). Applied
  /// by ReplanningController; FlightReplanner::switch_to has no measurement, so a flight stack that uses
  /// it makes the comparison itself. 0: never dropped.
  double start_speed_error_max = 1.0;
  /// The re-plan's planner: a looser mesh tolerance and a few meshes (the old plan's mesh is already
  /// refined where it matters), warm from the old plan. Its `time_limit` applies only with `wall_clock`:
  /// a deterministic flight lifts it, so the outcome cannot depend on the machine's speed.
  PlannerSettings planner = default_planner();
  static PlannerSettings default_planner() {
    PlannerSettings p;
    p.mesh_tolerance = 1e-4;
    p.max_mesh_iterations = 5;
    p.nlp_tolerance = 1e-6;
    p.time_limit = 5.0;
    p.max_nlp_iterations = 300;  // the bound of a deterministic flight's solve, which has no time limit
    // No weighted matching in MUMPS's analysis: a warm re-plan takes a few iterations, and the matching's
    // one-off cost weighs as much as several of them (docs/replan.md, "Why these defaults").
    p.kkt_matching = false;
    // One thread: a re-plan runs beside the flight it re-plans (and mc flies several at once).
    p.threads = 1;
    return p;
  }
};

/// One re-plan problem: the mission still ahead and where it starts.
struct ReplanRequest {
  Mission mission;                          ///< start at the predicted state, the remaining waypoints, the goal
  PlanStart start;                          ///< state, guess and mesh (start.previous points into `previous`)
  std::shared_ptr<const Trajectory> previous;
  ReplanTrigger trigger = ReplanTrigger::Period;
  double t_request = 0.0, t_switch = 0.0;   ///< flight time [s]
};

/// The times [s, the plan's own clock] at which `plan` passes each of `waypoints` (in order): the first
/// interval boundary after the last one found that lies on the waypoint (the planner pins them there),
/// else the closest sample.
std::vector<double> waypoint_times(const Trajectory& plan, const std::vector<Vec3>& waypoints);

/// The re-plan that starts at `tau` on `current`'s clock [s] (flight time `t_switch`): from `state` (the
/// predicted state there) to the waypoints `mission` still has after tau and its goal, in `wind`; the guess is `current`'s
/// remainder (shifted to `mission.goal` if that moved from where `current` ends), the mesh its intervals
/// cut at the remaining waypoints. `waypoints_changed`: the mission's waypoints are new (an event), so the
/// guess is the route's, not the old plan's. A fixed final time keeps its end.
ReplanRequest make_replan_request(const Mission& mission, std::shared_ptr<const Trajectory> current,
                                  double tau, double t_switch, const OcpState& state, const Vec3& wind,
                                  bool waypoints_changed = false);

/// Where the vehicle will be at `tau_switch` on `plan`'s clock, measured `m` at `tau`: the plan's position
/// and velocity there, off by the tracking error the position loop of `loop` (its poles, per axis) has
/// left of the measured one after the lead (error_after); the plan's yaw and body rates
/// there; and the roll, pitch and rotor speeds with which the model in `wind` flies the plan's
/// acceleration there (the plan's rotor speeds scaled to that thrust, kept within the planner's band
/// [(1 + m) O_min, (1 - m) O_max] of `bounds.rotor_margin` m). The new plan starts where the vehicle is and on the acceleration it flies, so the
/// reference the position loop feeds forward does not jump, and the controller's disturbance estimate
/// goes on compensating what no plan models (a mass error, unmodelled drag). In an unchanged wind the
/// attitude and rotor speeds are the plan's own.
OcpState predicted_state(const Measurement& m, const Trajectory& plan, double tau, double tau_switch, const Params& params,
                         const Vec3& wind, const PlanBounds& bounds, const ControllerSettings& loop, bool predict_loop = true);

/// The transition over `dt` [s] of one axis's tracking error (e, e') = (p_ref - p, v_ref - v) under the
/// position loop e'' = -kd e' - kp e with poles p1, p2 < 0 (kp = p1 p2, kd = -(p1 + p2)): exp(A dt).
/// Re-planning every 0.3 s with the plan's change alone added to the measured state started each plan
/// from an error the loop was already closing: the starts swung by 0.5 m/s around the vehicle, and the
/// switch that was 0.5 m/s slower than the vehicle put the roll reference 0.8 rad off (docs/replan.md).
Eigen::Matrix2d error_after(double p1, double p2, double dt);

/// The shape of a re-plan for a mission event (ReplanSettings::rate_max, rotor_floor, event_angle_max_deg):
/// roll and pitch within `event_angle_max_deg` (or the mission's bound if tighter, but at least the start's
/// tilt + 5 deg), the body rates within `rate_max` (or the mission's bound if tighter, but at least the start's rate + 0.5 rad/s),
/// its rotor speeds at or above `rotor_floor` x `hover_speed` (or the mission's floor if higher, but at
/// most the start's slowest rotor). A setting of 0 leaves the mission's. ReplanningController applies it;
/// a flight stack that re-plans through FlightReplanner for a moved goal applies it to the mission it
/// constructs the FlightReplanner with.
void shape_event_replan(Mission& mission, const OcpState& start, const ReplanSettings& replan, double hover_speed);

/// The state of a vehicle hovering (or drifting slowly) as `m` measures it, in `wind`: its position,
/// velocity and heading, no body rates, and the roll, pitch and equal rotor speeds (within the planner's
/// band, as predicted_state) that hold it there at zero acceleration. Where a re-plan after a recovery starts.
OcpState hover_state(const Measurement& m, const Params& params, const Vec3& wind, const PlanBounds& bounds);

/// The steady wind that explains the observer's disturbance `disturbance` [m/s^2] at velocity `velocity`
/// [m/s], given the drag model and the wind `assumed` [m/s]: the horizontal wind w with
/// F(v, w) / m = F(v, assumed) / m + d (Newton; the vertical component stays `assumed`'s, which a mass
/// error would otherwise swamp). Without drag there is no such wind: returns `assumed`.
Vec3 estimate_wind(const Params& params, const Vec3& velocity, const Vec3& disturbance, const Vec3& assumed);

/// A finished solve.
struct ReplanOutcome {
  PlanResult plan;
  double latency = 0.0;                  ///< s of wall time from the request to the result
  std::optional<ReferenceTable> table;   ///< the plan sampled for the controller, when asked for
};

/// Solves one request at a time on a worker thread of its own; never blocks the caller except in wait().
class InFlightPlanner {
 public:
  explicit InFlightPlanner(Params params);
  ~InFlightPlanner();  ///< stops a solve in progress and joins
  InFlightPlanner(const InFlightPlanner&) = delete;
  InFlightPlanner& operator=(const InFlightPlanner&) = delete;

  /// Starts solving `request` with `settings`; false when a solve is still in progress. With
  /// reference_Ts > 0 the worker also samples the new plan for the controller (make_reference).
  bool start(ReplanRequest request, const PlannerSettings& settings, double reference_Ts = 0.0, int reference_extra = 0);
  [[nodiscard]] bool busy() const { return future_.valid(); }
  /// s of wall time since the solve in progress started.
  [[nodiscard]] double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  }
  /// The result once the solve is done (then the planner is free again); nullopt while it runs.
  std::optional<ReplanOutcome> poll();
  /// Waits up to `seconds` (negative: for ever) for the result.
  std::optional<ReplanOutcome> wait(double seconds);
  /// Stops the solve in progress (within an IPOPT iteration) and discards it.
  void cancel();
  [[nodiscard]] const ReplanRequest& request() const { return request_; }

 private:
  Params params_;
  ReplanRequest request_;
  std::atomic<bool> stop_{false};
  std::future<ReplanOutcome> future_;
  std::chrono::steady_clock::time_point started_;
};

/// Re-planning for a flight loop run by hand (a flight stack, the C API, Python): request from a
/// measurement, poll without blocking, switch the controller. The current plan's clock is the caller's:
/// 0 at the start of the current plan, and again at each switch. When to request is the caller's too:
/// ReplanSettings' triggers, the settle test and `min_remaining` (no re-plan in a plan's last 1.3 s) are
/// ReplanningController's, and a flight stack applies its own.
class FlightReplanner {
 public:
  enum class Poll { Idle, Solving, Ready, Failed };
  /// For `plan` and its `mission` (its start, goal, waypoints and bounds); the new plans are sampled for a
  /// controller of `controller` settings.
  FlightReplanner(const Params& params, std::shared_ptr<const Trajectory> plan, Mission mission,
                  const ControllerSettings& controller = default_preset(), const ReplanSettings& replan = {});
  /// `plan`'s own start and goal, no waypoints.
  static Mission mission_of(const Trajectory& plan);
  /// Starts a re-plan from `m`, measured at `tau` on the current plan's clock, for a plan that starts at
  /// `tau_switch` > tau, in `wind` (nullopt: the current plan's). False when a solve runs or a plan waits.
  /// Throws InputError for tau_switch <= tau.
  bool request(const Measurement& m, double tau, double tau_switch, const std::optional<Vec3>& wind = std::nullopt);
  /// Never blocks. Failed once, with the reason in `message`; Ready until switch().
  Poll poll(double* solve_seconds = nullptr, std::string* message = nullptr);
  /// Hands the ready plan to `controller` (its next step tracks the plan's start). False when none is
  /// ready or the controller refuses it (recovering, another Ts).
  bool switch_to(Controller& controller);
  [[nodiscard]] const Trajectory& current() const { return *current_; }

 private:
  Params params_;
  Mission mission_;
  ControllerSettings controller_;
  ReplanSettings replan_;
  std::shared_ptr<const Trajectory> current_;
  InFlightPlanner planner_;
  std::optional<ReplanOutcome> ready_;
};

/// One re-plan as it happened.
struct ReplanRecord {
  ReplanTrigger trigger = ReplanTrigger::Period;
  double t_request = 0.0, t_switch = 0.0;  ///< flight time [s]
  std::string outcome;                     ///< "switched", "failed: <reason>", "late", "dropped: recovering", "dropped: off its start", "dropped: the flight ended"
  double latency = 0.0;                    ///< s of wall time
  double tf = 0.0, energy = 0.0;           ///< the new plan's duration [s] and energy [J] from the switch
  Vec3 wind = Vec3::Zero();                ///< the wind it was made in [m/s]
  int nodes = 0, nlp_iterations = 0;
};

struct ReplanMetrics {
  int requested = 0, switched = 0, failed = 0, late = 0, dropped = 0;
  double latency_p50 = 0.0, latency_p95 = 0.0, latency_max = 0.0;  ///< s, wall, over the finished solves
  double planned_energy = 0.0;  ///< J: each plan's energy over the part of it flown, summed (the first
                                ///< plan's to the first switch, ...): what the plans together promised
  double plan_end = 0.0;        ///< s: flight time at which the last plan ends
  std::vector<ReplanRecord> records;
  [[nodiscard]] nlohmann::json to_json() const;
};

/// The MPC cascade flying a plan that it re-makes in flight: triggers (mission events, the wind estimate,
/// the tracking error, a period), requests to an InFlightPlanner, and the switch at the request's lead
/// time. Never re-plans while the controller recovers or rejoins the plan; after a recovery the plan's
/// clock lags the flight's, and a re-plan starts from the plan's state at its own clock.
class ReplanningController final : public FlightController {
 public:
  ReplanningController(const Params& params, const ControllerSettings& settings, std::shared_ptr<const Trajectory> plan,
                       const Mission& mission, const ReplanSettings& replan);
  ControlOutput step(const Measurement& m) noexcept override;
  [[nodiscard]] const ReferencePoint& reference() const override { return c_.tracked(); }
  [[nodiscard]] Vec3 plan_position() const override { return c_.planned_position(); }
  [[nodiscard]] std::optional<Vec3> goal() const override { return mission_.goal; }
  /// A mission event still to come, or a re-plan in flight: the flight goes on.
  [[nodiscard]] bool holds_flight() const override { return next_event_ < mission_.events.size() || switch_step_ >= 0; }
  [[nodiscard]] double plan_end() const override { return plans_.back().first + plans_.back().second->duration(); }
  /// Ends the flight: a solve in progress is cancelled, and the metrics are final.
  [[nodiscard]] ReplanMetrics finish();
  /// The plans flown, each with the flight time at which it started.
  [[nodiscard]] const std::vector<std::pair<double, std::shared_ptr<const Trajectory>>>& plans() const { return plans_; }
  [[nodiscard]] const Controller& controller() const { return c_; }

 private:
  void maybe_request(const Measurement& m, double t);
  /// The wind estimate is more than wind_threshold (horizontally) from `w`.
  [[nodiscard]] bool estimate_departs_from(const Vec3& w) const;
  /// Starts the solve of `req` (made at flight time t, switching lead_steps later at the current plan's
  /// clock tau_switch, in wind w) and records it.
  void start_request(ReplanRequest req, ReplanTrigger trigger, double t, long lead_steps, double tau_switch, const Vec3& w);
  void resolve(double t, const Measurement& m);  // at the switch step, measured `m`
  Params params_;
  ControllerSettings settings_;
  ReplanSettings replan_;
  Mission mission_;          ///< as it stands now (events applied)
  Controller c_;
  InFlightPlanner planner_;
  std::vector<std::pair<double, std::shared_ptr<const Trajectory>>> plans_;
  ReplanMetrics metrics_;
  std::vector<double> latencies_;
  long k_ = 0;
  std::size_t next_event_ = 0;
  bool event_pending_ = false, waypoints_changed_ = false;
  std::optional<ReplanTrigger> pending_trigger_;
  long switch_step_ = -1;     ///< control step at which the pending solve's plan starts
  double clock_at_switch_ = 0.0;  ///< the current plan's clock there [s] (a recovery in between holds it)
  double last_request_ = 0.0;  ///< flight time of the last request (take-off counts as one)
  ReplanTrigger last_trigger_ = ReplanTrigger::Period;
  Vec3 wind_estimate_ = Vec3::Zero(), wind_slow_ = Vec3::Zero();
  double wind_departed_for_ = 0.0;
  bool ever_recovered_ = false;
};

struct ReplanFlight {
  TrackResult track;
  ReplanMetrics replan;
  std::vector<std::pair<double, std::shared_ptr<const Trajectory>>> plans;  ///< flight time each started, the plan
};

/// The Monte Carlo's flight with re-planning (mc --replan): each run flies `plan` with track_replan and,
/// on the same disturbances, the plan made once with track_plan, and fills the run's McReplanStats.
McFlight replanning_mc_flight(std::shared_ptr<const Trajectory> plan, const Mission& mission, double energy_plan,
                              const ReplanSettings& replan);

/// Flies `plan` on the plant like track_plan, re-planning in flight with `replan`. `mission` is the plan's
/// mission (its events happen in flight).
ReplanFlight track_replan(const Params& plant_params, const Params& controller_params, const ControllerSettings& settings,
                          std::shared_ptr<const Trajectory> plan, const Mission& mission, double energy_plan,
                          const TrackOptions& options, const ReplanSettings& replan);

}  // namespace quadjoule
