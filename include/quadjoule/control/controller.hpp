#pragma once
// The tracking controller of docs/controller.md: a feedback-linearized position loop giving thrust and roll /
// pitch references, and an LPV-MPC attitude loop solving a small constrained QP every step. It runs on
// measurements alone (no simulator inside), so the same object flies a real vehicle (see the C API).
//
// Position loop (every `outer_every` inner steps), per axis with poles (p1, p2) < 0:
//   v = a_ff + Kd (v_ref - v) + Kp (p_ref - p),  Kp = p1 p2,  Kd = -(p1 + p2)
//   theta_ref = atan(a c + b d),  phi_ref = atan((a d - b c) / sqrt(1 + (a c + b d)^2)),
//   a = v_x/(v_z + g), b = v_y/(v_z + g), c = cos psi_ref, d = sin psi_ref
//   U1 = m (v_z + g) / (cos phi cos theta)          (recomputed every inner step with the measured angles)
// Attitude loop: src/control/lpv_mpc.cpp states the model and the condensed QP.

#include <Eigen/Core>
#include <algorithm>
#include <memory>
#include <string>
#include <vector>

#include "quadjoule/control/qp.hpp"
#include "quadjoule/model/params.hpp"
#include "quadjoule/model/plant.hpp"

namespace quadjoule {

using Vec6 = Eigen::Matrix<double, 6, 1>;

/// Recovery mode (docs/tracker.md, "Recovery"), as flight stacks have it: when the flight leaves the
/// envelope below, the controller stops tracking the plan and brings the vehicle level to hover where it
/// is, the plan's clock held. Once calm it resumes the plan from where its clock stopped, the reference
/// blended from the hover into the plan within an acceleration budget, or it holds the hover.
struct RecoverySettings {
  bool enabled = false;
  double attitude_error_max = 0.6;  ///< enter when |phi - phi_ref| or |theta - theta_ref| exceeds this [rad]
  double tilt_max = 1.40;           ///< ... or the tilt (body z from the vertical), now or where the body
                                    ///< rates take it in tilt_lookahead, exceeds this [rad] (80 deg) ...
  double tilt_lookahead = 0.1;      ///< [s]
  double rate_max = 10.0;           ///< ... or the roll or pitch body rate exceeds this [rad/s] (the default plan peaks at 7.5) ...
  double unhealthy_time = 0.5;      ///< ... or navigation has reported unhealthy for this long [s]
  double tilt_limit = 0.6;          ///< bound on the tilt reference while the recovery levels the vehicle [rad] ...
  double level_time = 1.0;          ///< ... for this long after the entry [s]; then ...
  double hold_tilt_limit = 0.9;     ///< ... this bound (never below tilt_limit), while it holds the hover [rad]
  Vec3 pole = Vec3(-2.0, -2.0, -2.5);  ///< position-loop double pole per axis while recovering [1/s]
  /// The attitude law while recovering (geometric, on the rotation; not the MPC): natural frequencies
  /// of roll / pitch and of yaw [rad/s], and the damping ratio.
  double attitude_frequency = 12.0, yaw_frequency = 3.0, damping = 0.8;
  double exit_attitude_error = 0.1;   ///< leave when the attitude error [rad], ...
  double exit_rate = 0.5;           ///< ... the body rates [rad/s] ...
  double exit_speed = 0.5;          ///< ... and the speed [m/s] have stayed below these, navigation healthy, ...
  double exit_dwell = 0.5;          ///< ... for this long [s]
  double rejoin_accel = 2.0;        ///< acceleration budget of the blend back into the plan [m/s^2] (rejoin_duration)
  int max_entries = 3;              ///< after this many entries the hover is held, not left
  bool resume = true;               ///< false: hold the hover after the first recovery
};

/// Every setting of the cascade, with its unit and what changing it does. The searched defaults (Ts,
/// outer_every, horizon, Q, S, R, poles, switches) are the outcome of
///   quadjoule tune --from seed --seed 1 --evaluations 320 --time-limit 0
/// (docs/tuner.md). Why each default is what it is: docs/tracker.md, "Why these defaults".
struct ControllerSettings {
  std::string name = "default";
  double Ts = 0.015;        ///< inner (attitude) sample time [s], a multiple of the 1 ms plant step
  int outer_every = 1;      ///< position loop every k inner steps; larger: a slower position loop
  int horizon = 17;         ///< N, MPC horizon in inner steps; a horizon much shorter than 0.1 s needs a large S
  Vec3 Q = Vec3(146.6832781, 146.6832781, 4.450217355);  ///< weights on roll, pitch, yaw errors [1/rad^2]
  Vec3 S = Vec3(95.81901152, 95.81901152, 558752.1669);  ///< terminal weights on roll, pitch, yaw errors [1/rad^2]
  Vec3 R = Vec3::Constant(143.2614693);  ///< weights on moment increments [1/(N m)^2]; larger: a gentler attitude loop
  Vec3 pole1 = Vec3(-6.379461762, -6.379461762, -6.980712813);  ///< position-loop poles per axis x, y, z [1/s]
  Vec3 pole2 = Vec3(-4.9094544, -4.9094544, -3.840852488);
  double position_integral_gain = 10.0; ///< Ki [1/s^3]: v += Ki integral(p_ref - p) dt, the outer loop's
                                       ///< disturbance estimate (steady wind, mass error); 0 = off
  /// Disturbance observer [s]: the outer loop subtracts a low-pass (this time constant) of the measured
  /// acceleration minus the one the last thrust and attitude give; 0 = off (the integral action alone)
  double disturbance_observer_time = 0.2;
  bool accel_feedforward = true;   ///< add the plan's acceleration to the virtual input
  bool preview = true;             ///< attitude reference over the horizon from the plan (else held)
  bool plan_feedforward = true;    ///< plan's moments as the nominal input, MPC on deviations + model offset
  bool schedule_on_attitude = true;///< input matrix T(phi, theta) diag(1/I) (false: the original T = I)
  bool lag_compensation = true;    ///< invert the rotor lag over one step (needs actuator_time_constant)
  double actuator_time_constant = 0.0125;  ///< tau_m the controller assumes [s]
  bool realized_moments = true;    ///< start each solve from the moments the measured rotor speeds give
                                   ///< (anti-windup: when a rotor hits its acceleration or speed limit
                                   ///< the MPC sees what it got, not what it asked for); needs lag_compensation
  bool rotor_accel_limit = false;  ///< constrain each step's moments to what the rotors can reach under
                                   ///< their acceleration limit (needs lag_compensation)
  double du_max = 0.0;             ///< bound on each moment increment per step [N m]; 0 = none
  /// Roll and pitch before thrust: U1 is capped at (1 - thrust_headroom) of the collective range
  /// 4 cT O_max^2, and the position loop's thrust vector is cut to the cap (vertical first, the error
  /// integral held while it is cut). A thrust demand the rotors cannot meet then no longer leaves every
  /// rotor at O_max and the attitude without authority. Larger: more room for roll and pitch, less
  /// thrust for a heavy vehicle. 0: U1 up to the full range (the seed preset). [0, 0.5]
  double thrust_headroom = 0.07;
  /// Slew bound on the position loop's correction to the plan: while the plan is flown, the roll and
  /// pitch references differ from the plan's own by an offset that changes at most this fast [rad/s]
  /// (the plan's attitude itself passes at its own rate, final flip included). A gust then turns into a
  /// roll or pitch demand no faster than this. Past the plan's end the bound grows by offset_rate_growth
  /// [rad/s^2] up to offset_rate_hover_max, so the hover at the goal is held on a faster loop without a
  /// step in the reference. Smaller: a stiffer limit on gust-driven demands, a slower correction.
  /// 0: no bound (the seed preset)
  double offset_rate_max = 2.0;
  double offset_rate_growth = 100.0;
  /// ... up to this bound [rad/s] (never below offset_rate_max; 0: it grows without limit). Larger: the
  /// hover's correction comes faster, and a large demand at the plan's end may come faster than the
  /// rotors can stop it.
  double offset_rate_hover_max = 4.0;
  /// Past the plan's end (the hover at the goal) the position loop's horizontal demand is scaled down so
  /// that the tilt reference stays within this [rad], as the recovery's hold_tilt_limit does while it
  /// holds a hover (0: no bound, the seed preset). It must leave room for the tilt a hover in the wind
  /// needs (10 m/s of air on the drag model takes 0.53 rad). [0, 1.2]
  double hover_tilt_limit = 0.9;
  /// Past the plan's end the horizontal feedback of the position loop grows with the square root of the
  /// velocity error beyond a linear region, so that its demand falls as the error closes no faster than
  /// this [m/s^3] allows (about g x the 4 rad/s slew bound), so the demand reverses in time for the
  /// rate-limited tilt. Smaller: a softer hover that settles more slowly in turbulence. 0: linear (the seed
  /// preset).
  double hover_jerk_max = 40.0;
  /// The same square-root shaping while the plan is flown [m/s^3] (0: linear, the seed preset). A demand
  /// the slew bound cannot follow then no longer swings the roll and pitch correction from one side to
  /// the other at offset_rate_max: in a steady 10 m/s wind on the drag model, 88 of 200 flights strayed
  /// more than 1 m from their plan with the linear law, none with 30 (docs/robustness.md). Smaller: a
  /// softer correction of large errors (10 let three flights of the 5 m/s unknown-wind case diverge).
  double plan_jerk_max = 30.0;
  int qp_max_iterations = 0;       ///< 0: solver default
  bool warm_start = true;          ///< warm-start the QP from the last active set
  RecoverySettings recovery{.enabled = true};  ///< on in the default preset, off in the seed preset
};

/// The original study's settings (docs/controller.md, seed baseline).
ControllerSettings seed_preset();
/// Our tuned settings.
ControllerSettings default_preset();
/// "seed" or "default"; throws InputError for another name.
ControllerSettings preset(const std::string& name);

/// Reference at one control instant, in the planner's terms.
struct ReferencePoint {
  Vec3 position = Vec3::Zero(), velocity = Vec3::Zero(), acceleration = Vec3::Zero();  ///< inertial, SI
  Vec3 euler = Vec3::Zero();        ///< phi, theta, psi [rad]
  Vec3 euler_rate = Vec3::Zero();   ///< [rad/s]
  Vec4 wrench = Vec4::Zero();       ///< U1 [N], U2..U4 [N m]
  Vec4 rotor_speed = Vec4::Zero();  ///< [rad/s]
  Vec4 rotor_accel = Vec4::Zero();  ///< [rad/s^2]
};

/// The reference sampled at t_k = k Ts, k = 0..size-1; beyond the end it holds the last point (hover).
struct ReferenceTable {
  double Ts = 0.005;
  std::vector<ReferencePoint> points;
  Vec3 wind = Vec3::Zero();  ///< steady wind the plan was made in [m/s]: the position loop's drag model uses it
  /// The plan's own duration [s]; the points after it hold its end (the MPC's horizon past the end).
  /// Negative: the table's span
  double duration = -1.0;
  [[nodiscard]] const ReferencePoint& at(long k) const {
    return points[static_cast<std::size_t>(std::clamp<long>(k, 0, static_cast<long>(points.size()) - 1))];
  }
};

/// What the controller measures each step.
struct Measurement {
  Vec3 position = Vec3::Zero();     ///< inertial [m]
  Vec3 velocity = Vec3::Zero();     ///< inertial [m/s]
  Vec3 euler = Vec3::Zero();        ///< phi, theta, psi [rad]
  Vec3 body_rate = Vec3::Zero();    ///< p, q, r [rad/s]
  Vec4 rotor_speed = Vec4::Zero();  ///< [rad/s]
  /// False while the navigation source reports itself unhealthy (the Kalman filter reset, or no position
  /// fix fused for a while); the recovery mode counts how long.
  bool navigation_healthy = true;
};
Measurement measure(const PlantState& x);

enum class ControlStatus : int {
  Ok = 0,
  QpFallback = 1,        ///< QP infeasible or at its limit: the previous moments, saturated, were used
  BadMeasurement = -1,   ///< non-finite measurement refused: the last safe command is held
  NonFiniteCommand = -2, ///< the measurement was finite but the command came out non-finite (a numerical
                         ///< failure inside the controller): the last safe command is held
};

struct ControlOutput {
  Vec4 rotor_speed_cmd = Vec4::Zero();  ///< to the ESCs [rad/s], always finite and within [O_min, O_max]
  Vec4 wrench = Vec4::Zero();           ///< U1..U4 the controller asked for
  Vec3 attitude_ref = Vec3::Zero();     ///< phi_ref, theta_ref, psi_ref [rad]
  bool saturated = false;               ///< a rotor speed had to be clipped to its bound
  ControlStatus status = ControlStatus::Ok;
  QpInfo qp;
  double qp_seconds = 0.0;              ///< wall time of the QP solve
  bool recovering = false;              ///< the recovery mode flew this step (the plan's clock held)
};

class LpvMpc;  // src/control/lpv_mpc.hpp

class Controller {
 public:
  /// Allocates everything; `step` allocates nothing afterwards.
  Controller(const Params& params, const ControllerSettings& settings, ReferenceTable reference);
  ~Controller();
  Controller(Controller&&) noexcept;
  Controller& operator=(Controller&&) noexcept;

  /// One inner step at t = k Ts (k counts calls since reset()). Never throws and never allocates.
  ControlOutput step(const Measurement& m) noexcept;
  void reset();

  [[nodiscard]] const ControllerSettings& settings() const { return settings_; }
  [[nodiscard]] const ReferenceTable& reference() const { return reference_; }
  [[nodiscard]] long steps() const { return k_; }
  /// The reference the last step tracked: the plan at its clock (blended back into after a recovery),
  /// or the hover point while recovering.
  [[nodiscard]] const ReferencePoint& tracked() const { return tracked_; }
  /// The plan's position at the clock of the last step, without a rejoin's blend, and held where the
  /// clock stands while recovering: what the flight's deviation from its plan is measured against.
  [[nodiscard]] const Vec3& planned_position() const { return planned_position_; }
  /// The plan's clock in reference-table steps (it stands still while recovering and runs slower while
  /// rejoining; a whole number unless a recovery happened).
  [[nodiscard]] double plan_clock() const { return clock_; }
  /// The reference table at a fractional index (linear between samples; exact at whole ones).
  [[nodiscard]] ReferencePoint sample(double index) const;
  [[nodiscard]] int recovery_entries() const { return entries_; }
  [[nodiscard]] bool recovering() const { return recovering_; }
  /// Tracking the plan at its own pace: not recovering, holding or rejoining after a recovery.
  [[nodiscard]] bool on_plan() const { return !recovering_ && !holding_ && clock_rate_ >= 1.0 && blend_T_ == 0.0; }
  /// The disturbance observer's estimate of the unmodelled acceleration [m/s^2] (measured minus what the
  /// thrust, attitude and the reference's drag model give).
  [[nodiscard]] const Vec3& disturbance() const { return disturbance_; }
  /// Switches to a new reference (a re-plan, docs/replan.md) between steps: its point 0 is tracked at the
  /// next step. The loop's integral, observer and MPC state carry over; the observer's estimate drops what
  /// the new reference's wind now models. Allocates (the table is moved in). Refused (false) while
  /// recovering or rejoining, or for a table sampled at another Ts.
  bool replace_reference(ReferenceTable reference);
  /// Leaves the hover that a recovery holds (RecoverySettings::resume false, or its entries used up) for
  /// `reference`, a plan that starts there: the plan's clock restarts at 0 and the recovery mode ends.
  /// Returns false (nothing changes) when not holding or the table is empty or at another Ts.
  bool resume_with(ReferenceTable reference);
  [[nodiscard]] bool holding() const { return holding_; }

 private:
  Params params_;
  ControllerSettings settings_;
  ReferenceTable reference_;
  bool has_aero_ = false;  ///< the model has drag: the position loop compensates it
  std::unique_ptr<LpvMpc> mpc_;
  long k_ = 0;
  Vec3 virtual_input_ = Vec3::Zero();
  Vec3 attitude_ref_ = Vec3::Zero();
  Vec3 outer_offset_ = Vec3::Zero();  ///< attitude_ref - plan attitude at the last outer step
  Vec3 error_integral_ = Vec3::Zero(); ///< integral of the position error [m s]
  Vec3 disturbance_ = Vec3::Zero();    ///< observer's estimate of the unmodelled acceleration [m/s^2]
  Vec3 last_velocity_ = Vec3::Zero(), last_model_accel_ = Vec3::Zero();
  bool observer_primed_ = false;
  ControlOutput last_;
  double lag_decay_ = 0.0;  ///< exp(-Ts / tau)

  // Recovery mode.
  double clock_ = 0.0;        ///< plan index this step tracks (fractional after a rejoin)
  double clock_rate_ = 1.0;   ///< plan steps per control step: ramps from 0 to 1 on a rejoin
  ReferencePoint tracked_;
  Vec3 planned_position_ = Vec3::Zero();
  bool recovering_ = false, holding_ = false;
  int entries_ = 0;
  double calm_time_ = 0.0, unhealthy_time_ = 0.0, recovery_time_ = 0.0;
  Vec3 blend_p_ = Vec3::Zero(), blend_v_ = Vec3::Zero();  ///< position offset of the rejoin from the plan, its rate, at its start
  double blend_T_ = 0.0;      ///< duration of the offset's blend to zero [s]; 0: no offset
  double blend_t_ = 0.0;      ///< time into that blend [s]
  bool offset_slewed_ = false; ///< the last step's outer offset is one the slew bound may start from
  [[nodiscard]] double attitude_error(const Measurement& m) const;  ///< roll / pitch against attitude_ref_ [rad]
  /// (1 - thrust_headroom) of the collective range 4 cT O_max^2 [N]
  [[nodiscard]] static double thrust_cap(const ControllerSettings& s, const VehicleParams& v);
  [[nodiscard]] bool outside_envelope(const Measurement& m, const Eigen::Matrix3d& R) const;
  /// Takes `reference` in place of the current one from its clock 0, correcting the observer's estimate
  /// for its wind (what replace_reference and resume_with share).
  void adopt_reference(ReferenceTable reference);
  // The stages of step(), in order (controller.cpp).
  void supervise_recovery(const Measurement& m, const Eigen::Matrix3d& R);
  void advance_reference(bool rejoining);
  void position_loop(const Measurement& m, double clk, bool recovering, bool rejoining);
  Vec3 position_demand(const Measurement& m, bool recovering, bool past_end);  ///< returns the position error
  void limit_demand(const Vec3& e, bool recovering, bool past_end);
  void set_attitude_reference(double clk, double plan_end, bool on_plan_pace);
  void attitude_loop(const Measurement& m, long k, double clk, double U1, bool preview, bool feedforward, ControlOutput& out);
  void observe_model(const Measurement& m, const Eigen::Matrix3d& R, double thrust);
  void enter_recovery(const Measurement& m);
  void update_recovery(const Measurement& m);
  [[nodiscard]] Vec4 recovery_wrench(const Measurement& m, const Eigen::Matrix3d& R) const;
};

/// The rejoin after a recovery: the vehicle's offset from the plan's point (p0, and its rate v0) goes to
/// zero along the quintic with zero acceleration at both ends, over a duration T; `rejoin_duration` is the
/// shortest T of at least 1 s whose acceleration stays within `accel` [m/s^2] (docs/tracker.md).
struct RejoinBlend {
  Vec3 position, velocity, acceleration;
};
[[nodiscard]] RejoinBlend rejoin_blend(const Vec3& p0, const Vec3& v0, double T, double t);
[[nodiscard]] double rejoin_duration(const Vec3& p0, const Vec3& v0, double accel);

}  // namespace quadjoule
