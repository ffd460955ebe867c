// The interior-point method of interior_point.hpp.
#include "interior_point.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cmath>
#include <limits>

#include "staged_newton.hpp"

namespace quadjoule::detail {

namespace {

constexpr double kBig = 1e19;  // a bound beyond this is none

/// The NLP's functions at a point, through CollocationNlp (the evaluation IPOPT uses).
struct Evaluation {
  double f = 0.0;
  std::vector<double> grad, c;
};

Evaluation evaluate(CollocationNlp& nlp, const std::vector<double>& z, int m) {
  Evaluation e;
  const int n = static_cast<int>(z.size());
  e.grad.resize(n);
  e.c.resize(m);
  nlp.eval_f(n, z.data(), true, e.f);
  nlp.eval_grad_f(n, z.data(), false, e.grad.data());
  nlp.eval_g(n, z.data(), false, m, e.c.data());
  return e;
}

/// Transposed defect Jacobian times lambda (J' lambda), from CollocationNlp's values at the last point
/// given to at(). Only the values are kept: the rows and columns come from a structure pass each time
/// (on survey_20's 2476 points the two index arrays were 4 MB of the peak), and the last product is kept
/// with its lambda: the KKT error asks for it two or three times an iteration with the same values and
/// multipliers.
struct Jacobian {
  const CollocationNlp* nlp = nullptr;
  std::vector<double> values;
  void structure(CollocationNlp& of, int nnz) {
    nlp = &of;
    values.resize(nnz);
  }
  void at(CollocationNlp& of, const std::vector<double>& z, int m) {
    of.eval_jac_g(static_cast<int>(z.size()), z.data(), false, m, static_cast<int>(values.size()), nullptr, nullptr, values.data());
    valid_ = false;
  }
  [[nodiscard]] const std::vector<double>& transpose_times(const std::vector<double>& lambda, int n) const {
    if (valid_ && product_lambda_ == lambda && static_cast<int>(product_.size()) == n) return product_;
    product_.assign(n, 0.0);
    nlp->jacobian_transpose_times(values.data(), lambda.data(), product_.data());
    product_lambda_ = lambda;
    valid_ = true;
    return product_;
  }

 private:
  mutable std::vector<double> product_, product_lambda_;
  mutable bool valid_ = false;
};

double sum_abs(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += std::abs(x);
  return s;
}

double max_abs(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s = std::max(s, std::abs(x));
  return s;
}

/// The path rows (obstacles, the speed bound) and the total-time row of more than one phase (unless
/// it is held: a fixed final time) as d(z) - s = 0 with the slack s inside the row's bounds.
/// Eliminated from the Newton system: the row's multiplier is y+ = Sigma_s (J_d dz + d - s) + grad_s, which
/// leaves J_d' Sigma_s J_d (and the row's own curvature y d^2 d) on the node's Hessian block and
/// J_d' (Sigma_s (d - s) + grad_s) on its gradient. grad_s = -mu / (s - lo) + mu / (hi - s).
struct PathSlacks {
  struct Row {
    int row, point, family;  ///< family -1: the total-time row (point -1)
    double lo, hi;
    bool has_lo, has_hi;
  };
  std::vector<Row> rows;
  std::vector<double> s, y, vl, vu, ds, dy, dvl, dvu;

  void init(const ProblemBounds& bounds, const Layout& layout, const RowMap& map, const std::vector<double>& g) {
    for (std::size_t k = 0; k < bounds.path.size(); ++k)
      for (int i = 1; i < layout.collocation_points; ++i) {
        const PathConstraint& pc = bounds.path[k];
        rows.push_back({map.path(static_cast<int>(k), i), i, static_cast<int>(k), pc.lower, pc.upper, pc.lower > -kBig, pc.upper < kBig});
      }
    if (map.total_time && bounds.total_lower < bounds.total_upper)
      rows.push_back({map.total_time_row(), -1, -1, bounds.total_lower, bounds.total_upper, true, bounds.total_upper < kBig});
    const auto P = rows.size();
    s.resize(P);
    y.assign(P, 0.0);
    vl.assign(P, 0.0);
    vu.assign(P, 0.0);
    for (std::size_t r = 0; r < P; ++r) {
      const Row& w = rows[r];
      const double push = 1e-2 * std::max(1.0, std::abs(g[w.row]));
      double v = g[w.row];
      if (w.has_lo) v = std::max(v, w.lo + push);
      if (w.has_hi) v = std::min(v, w.hi - push);
      s[r] = v;
      if (w.has_lo) vl[r] = 1.0;
      if (w.has_hi) vu[r] = 1.0;
    }
  }
  [[nodiscard]] double sigma(std::size_t r) const {
    double v = 0.0;
    if (rows[r].has_lo) v += vl[r] / (s[r] - rows[r].lo);
    if (rows[r].has_hi) v += vu[r] / (rows[r].hi - s[r]);
    return v;
  }
  [[nodiscard]] double grad(std::size_t r, double mu) const {
    double v = 0.0;
    if (rows[r].has_lo) v -= mu / (s[r] - rows[r].lo);
    if (rows[r].has_hi) v += mu / (rows[r].hi - s[r]);
    return v;
  }
  /// The row's gradient in the point's states of its terms (term t: column pc.terms[t].col).
  static std::array<double, PathConstraint::kMaxTerms> row_gradient(const PathConstraint& pc, const double* x) {
    std::array<double, PathConstraint::kMaxTerms> g{};
    for (int t = 0; t < pc.n_terms; ++t) {
      const PathConstraint::Term& w = pc.terms[static_cast<std::size_t>(t)];
      g[static_cast<std::size_t>(t)] = 2.0 * w.weight * (x[w.col] - w.center);
    }
    return g;
  }
  double log_barrier(const std::vector<double>& slack, double mu) const {
    double phi = 0.0;
    for (std::size_t r = 0; r < rows.size(); ++r) {
      if (rows[r].has_lo) phi -= mu * std::log(slack[r] - rows[r].lo);
      if (rows[r].has_hi) phi -= mu * std::log(rows[r].hi - slack[r]);
    }
    return phi;
  }
  double violation(const std::vector<double>& g, const std::vector<double>& slack) const {
    double t = 0.0;
    for (std::size_t r = 0; r < rows.size(); ++r) t += std::abs(g[rows[r].row] - slack[r]);
    return t;
  }
};

/// The method's state from one iteration to the next.
class InteriorPoint {
 public:
  InteriorPoint(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout, std::vector<double> z0,
                const InteriorPointSettings& settings)
      : settings_(settings), bounds_(bounds), layout_(layout), rows_(layout, bounds.path.size()),
        total_held_(rows_.total_time && bounds.total_lower == bounds.total_upper), nlp_(model, bounds, layout, z0, true),
        newton_(model, bounds, layout, settings.threads), sf_(bounds.objective_scale), z_(std::move(z0)) {
    Ipopt::Index nnz_j, nnz_h;
    Ipopt::TNLP::IndexStyleEnum style;
    nlp_.get_nlp_info(n_, m_, nnz_j, nnz_h, style);
    lo_.resize(n_);
    hi_.resize(n_);
    std::vector<double> glo(m_), ghi(m_);
    nlp_.get_bounds_info(n_, lo_.data(), hi_.data(), m_, glo.data(), ghi.data());
    relax_bounds();
    J_.structure(nlp_, nnz_j);
    {  // the variables' scaling (IPOPT's x_scaling): the regularization delta I is IPOPT's in the scaled NLP
      double obj_scaling = 1.0;
      bool use_x = false, use_g = false;
      std::vector<double> gs(m_);
      scaling_.assign(n_, 1.0);
      nlp_.get_scaling_parameters(obj_scaling, use_x, n_, scaling_.data(), use_g, m_, gs.data());
    }
    mu_ = settings.mu_init;
    free_mode_ = settings.adaptive_mu;
    start_inside_bounds();
    paths_.init(bounds, layout, rows_, evaluate(nlp_, z_, m_).c);
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) lambda_[paths_.rows[r].row] = paths_.y[r];
    if (settings.adaptive_mu) mu_based_path_multipliers();
    if (settings.start) warm_start(*settings.start);
  }

  /// The path rows' slack multipliers at mu over their slacks, as the bounds' are under the adaptive
  /// barrier (start_inside_bounds).
  void mu_based_path_multipliers() {
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      const auto& w = paths_.rows[r];
      if (w.has_lo) paths_.vl[r] = mu_ / (paths_.s[r] - w.lo);
      if (w.has_hi) paths_.vu[r] = mu_ / (w.hi - paths_.s[r]);
    }
  }

  /// IPOPT's bound_relax_factor: each bound of a free variable moved out by 1e-8 of its size (at least
  /// 1e-8), so that a variable on its bound at a small barrier keeps a slack that round-off cannot zero.
  void relax_bounds() {
    constexpr double f = 1e-8;
    for (int i = 0; i < n_; ++i) {
      if (lo_[i] == hi_[i]) continue;
      if (lo_[i] > -kBig) lo_[i] -= f * std::max(1.0, std::abs(lo_[i]));
      if (hi_[i] < kBig) hi_[i] += f * std::max(1.0, std::abs(hi_[i]));
    }
  }

  /// IPOPT's slack move: a slack that the fraction to the boundary (tau = 1 - mu) left below eps^0.75 of
  /// its bound's size, where round-off would zero it, has its bound moved out to that distance.
  void keep_slacks() {
    // The bounds of x (those it has) moved out to keep x at least eps^0.75 of their size away.
    const auto keep_off = [](double x, bool has_lo, double& lo, bool has_hi, double& hi) {
      const double move = std::pow(std::numeric_limits<double>::epsilon(), 0.75);
      if (has_lo && x - lo < move * std::max(1.0, std::abs(lo))) lo = x - move * std::max(1.0, std::abs(lo));
      if (has_hi && hi - x < move * std::max(1.0, std::abs(hi))) hi = x + move * std::max(1.0, std::abs(hi));
    };
    for (int i = 0; i < n_; ++i) keep_off(z_[i], has_lo_[i], lo_[i], has_hi_[i], hi_[i]);
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      auto& w = paths_.rows[r];
      keep_off(paths_.s[r], w.has_lo, w.lo, w.has_hi, w.hi);
    }
  }

  /// Multipliers of the unscaled NLP taken over (times the objective scale), bound multipliers kept
  /// positive, the path rows' slack multipliers from the sign of the row's multiplier.
  void warm_start(const Multipliers& w) {
    if (static_cast<int>(w.lambda.size()) != m_ || static_cast<int>(w.z_lower.size()) != n_) return;
    const double floor = 1e-3 * mu_;
    for (int r = 0; r < m_; ++r) lambda_[r] = sf_ * w.lambda[r];
    for (int i = 0; i < n_; ++i) {
      if (has_lo_[i]) zl_[i] = std::max(sf_ * w.z_lower[i], floor);
      if (has_hi_[i]) zu_[i] = std::max(sf_ * w.z_upper[i], floor);
    }
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      const double y = lambda_[paths_.rows[r].row];
      paths_.y[r] = y;
      if (paths_.rows[r].has_lo) paths_.vl[r] = std::max(-y, floor);
      if (paths_.rows[r].has_hi) paths_.vu[r] = std::max(y, floor);
    }
  }

  InteriorPointResult run() {
    InteriorPointResult out;
    const auto t0 = std::chrono::steady_clock::now();
    for (int it = 0; it < settings_.max_iterations; ++it) {
      out.iterations = it;
      if ((settings_.stop && settings_.stop->load()) ||
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > settings_.time_limit) {
        out.timed_out = true;
        out.message = fmt::format("stopped (the stop flag or the time limit) at iteration {}", it);
        break;
      }
      e_ = evaluate(nlp_, z_, m_);
      J_.at(nlp_, z_, m_);
      out.kkt_error = errors(0.0);
      if (out.kkt_error <= settings_.tolerance) {
        out.converged = true;
        break;
      }
      // IPOPT's acceptable level: 10 iterations in a row within max(1e-6, 100 tol) (a round-off floor).
      const bool acceptable = out.kkt_error <= std::max(1e-6, 100.0 * settings_.tolerance);
      acceptable_ = acceptable ? acceptable_ + 1 : 0;
      // At the final barrier a point that no longer moves (two steps in a row below 1e-9 of each variable)
      // has reached the round-off floor of the step's accuracy: further iterations only repeat it.
      tiny_steps_ = acceptable && mu_ <= mu_min() && tiny_step_ ? tiny_steps_ + 1 : 0;
      if (acceptable_ >= 10 || tiny_steps_ >= 2) {
        out.converged = true;
        out.acceptable = true;
        break;
      }
      if (free_mode_) free_mode_ = free_progress(out.kkt_error);
      if (!free_mode_) monotone_update(out.kkt_error);
      // A cold mesh on the monotone barrier that has spent kFloorIterations at its final barrier without
      // converging is crawling (survey_20's first mesh: 57 iterations there, steps cut to 0.5-3 %, the KKT
      // error between 5e-6 and 9e-3, then a line search with no step): it ends, and IPOPT takes the mesh.
      at_floor_ = !settings_.start && !settings_.adaptive_mu && mu_ <= mu_min() ? at_floor_ + 1 : 0;
      if (at_floor_ > kFloorIterations) {
        out.message = fmt::format("{} iterations at the final barrier without converging (iteration {})", kFloorIterations, it);
        break;
      }
      if (!newton_step()) {
        out.message = fmt::format("no step with a positive definite reduced Hessian at iteration {} (the last solve: {}, {} negative, {} zero)", it,
                                  ocp::to_string(info_.status), info_.reduced_hessian.negative, info_.reduced_hessian.zero);
        break;
      }
      fraction_to_boundary();
      if (short_steps_ >= kWatchdogTrigger) {
        short_steps_ = 0;
        if (watchdog_step()) {  // the full step taken: its KKT error fell
          if (std::getenv("QUADJOULE_IPM_TRACE")) trace(it, out.kkt_error);
          failed_watchdogs_ = 0;
          continue;
        }
        // Steps that stay short after three tries of the full one: the solve crawls (measured: 100
        // iterations at 1 % steps on survey_20's second mesh); IPOPT is handed the mesh instead.
        if (++failed_watchdogs_ >= 3) {
          out.message = fmt::format("the steps stay short (three watchdog tries failed) at iteration {}", it);
          break;
        }
      }
      const double alpha_max = alpha_;
      const bool found = line_search();
      short_steps_ = found && alpha_ < alpha_max ? short_steps_ + 1 : 0;
      // An acceptable point whose step the line search must cut below 1 % (or refuse) has reached what the
      // step can do: a nearly flat direction (a yaw drift over many points, measured on long legs) whose
      // defects bend too fast for the step's size. Further iterations crawl; IPOPT stops there too.
      if (acceptable_ > 0 && (!found || alpha_ < 1e-2)) {
        out.converged = out.acceptable = true;
        break;
      }
      if (!found && free_mode_) {  // the free barrier went too low for the step: the monotone one from here
        leave_free_mode(out.kkt_error);
        continue;
      }

      if (!found) {
        out.message = fmt::format("the line search found no acceptable step at iteration {}", it);
        break;
      }
      if (std::getenv("QUADJOULE_IPM_TRACE")) trace(it, out.kkt_error);
      tiny_step_ = relative_step() <= 1e-9;
      accept();
    }
    out.objective = evaluate(nlp_, z_, m_).f;
    out.z = z_;
    out.lambda = lambda_;
    out.multipliers.lambda.resize(m_);
    out.multipliers.z_lower.assign(n_, 0.0);
    out.multipliers.z_upper.assign(n_, 0.0);
    for (int r = 0; r < m_; ++r) out.multipliers.lambda[r] = lambda_[r] / sf_;
    for (int i = 0; i < n_; ++i) {
      out.multipliers.z_lower[i] = zl_[i] / sf_;
      out.multipliers.z_upper[i] = zu_[i] / sf_;
    }
    if (out.converged) out.message = fmt::format("converged{} in {} iterations", out.acceptable ? " to the acceptable level" : "", out.iterations);
    if (std::getenv("QUADJOULE_IPM_TRACE")) fmt::print("interior point: {}\n", out.message);
    return out;
  }

 private:
  /// Fixed variables on their value, the others strictly inside their bounds; bound multipliers 1, or
  /// under the adaptive barrier mu over their slacks (IPOPT's bound_mult_init_method mu-based): the
  /// barrier's probing starts from the mean complementarity, which multipliers of 1 made about 1000
  /// (the rotor accelerations' slacks of 4000 rad/s^2) where mu_init is 0.1. Measured on a wind re-plan's
  /// first mesh (docs/solver.md): in flight p50 / p95 120 / 176 -> 68 / 109 ms.
  void start_inside_bounds() {
    fixed_.assign(n_, false);
    has_lo_.assign(n_, false);
    has_hi_.assign(n_, false);
    for (int i = 0; i < n_; ++i) {
      fixed_[i] = lo_[i] == hi_[i];
      has_lo_[i] = !fixed_[i] && lo_[i] > -kBig;
      has_hi_[i] = !fixed_[i] && hi_[i] < kBig;
      if (fixed_[i]) {
        z_[i] = lo_[i];
        continue;
      }
      const double push = (settings_.start ? settings_.warm_push : 1e-2) * std::max(1.0, std::abs(z_[i]));
      if (has_lo_[i] && has_hi_[i]) {
        const double gap = std::min(push, 0.49 * (hi_[i] - lo_[i]));
        z_[i] = std::clamp(z_[i], lo_[i] + gap, hi_[i] - gap);
      } else if (has_lo_[i]) {
        z_[i] = std::max(z_[i], lo_[i] + push);
      } else if (has_hi_[i]) {
        z_[i] = std::min(z_[i], hi_[i] - push);
      }
    }
    lambda_.assign(m_, 0.0);
    zl_.assign(n_, 0.0);
    zu_.assign(n_, 0.0);
    for (int i = 0; i < n_; ++i) {
      if (has_lo_[i]) zl_[i] = settings_.adaptive_mu ? mu_ / (z_[i] - lo_[i]) : 1.0;
      if (has_hi_[i]) zu_[i] = settings_.adaptive_mu ? mu_ / (hi_[i] - z_[i]) : 1.0;
    }
  }

  /// One line of QUADJOULE_IPM_TRACE: the iteration, the barrier, the objective, the KKT error and its
  /// parts (primal, dual, complementarity), the regularization, the step lengths and the step's size.
  void trace(int it, double kkt) const {
    const ErrorParts p = error_parts(0.0);
    fmt::print("it {:3d} mu {:.1e} f {:.6e} KKT {:.2e} (pr {:.1e} du {:.1e} co {:.1e}) delta {:.1e} alpha {:.2e} alpha_z {:.2e} |dz| {:.2e} ref {} res {:.1e}\n", it, mu_,
               e_.f, kkt, p.primal, p.dual, p.complementarity, delta_last_, alpha_, alpha_z_, max_abs(dz_), info_.refinement_steps, info_.residual);
  }

  /// The primal step's largest part relative to its variable, max |dz_i| / (1 + |z_i|).
  [[nodiscard]] double relative_step() const {
    double r = 0.0;
    for (int i = 0; i < n_; ++i) r = std::max(r, std::abs(dz_[i]) / (1.0 + std::abs(z_[i])));
    return r;
  }

  /// The held total-time row's residual (0 where there is none).
  [[nodiscard]] double held_total_residual(const std::vector<double>& c) const {
    return total_held_ ? c[rows_.total_time_row()] - bounds_.total_lower : 0.0;
  }

  /// A slack row's typical size: its path family's, or the durations' for the total time.
  [[nodiscard]] double row_scale(const PathSlacks::Row& w) const { return w.family < 0 ? bounds_.duration_scale : bounds_.path[w.family].scale; }

  /// The defect rows come first in RowMap's order, one block of 16 per collocation point.
  [[nodiscard]] int defect_rows() const { return kOcpStates * rows_.points; }

  /// The infeasibility |c|_1 of the defects and of the path rows against their slacks.
  double theta(const std::vector<double>& c, const std::vector<double>& slack) const {
    double t = 0.0;
    for (int r = 0; r < defect_rows(); ++r) t += std::abs(c[r]);
    return t + paths_.violation(c, slack) + std::abs(held_total_residual(c));
  }

  /// The KKT error of the barrier problem at mu (0: of the NLP): dual infeasibility, the defects over
  /// their state's scale (as IPOPT measures them with the planner's scaling), complementarity; the duals'
  /// parts scaled down where the multipliers are large (IPOPT's s_d).
  double errors(double mu) const {
    const ErrorParts e = error_parts(mu);
    return std::max({e.primal, e.dual, e.complementarity});
  }

  /// The final barrier: settings_.mu_min, or tol / 10.
  [[nodiscard]] double mu_min() const { return settings_.mu_min > 0.0 ? settings_.mu_min : settings_.tolerance / 10.0; }

  struct ErrorParts {
    double primal = 0.0, dual = 0.0, complementarity = 0.0;
  };

  ErrorParts error_parts(double mu) const {
    const std::vector<double>& dual = J_.transpose_times(lambda_, n_);
    double dual_max = 0.0;
    for (int i = 0; i < n_; ++i)
      if (!fixed_[i]) dual_max = std::max(dual_max, std::abs(dual[i] + sf_ * e_.grad[i] - zl_[i] + zu_[i]));
    double compl_err = 0.0;
    for (int i = 0; i < n_; ++i) {
      if (has_lo_[i]) compl_err = std::max(compl_err, std::abs(zl_[i] * (z_[i] - lo_[i]) - mu));
      if (has_hi_[i]) compl_err = std::max(compl_err, std::abs(zu_[i] * (hi_[i] - z_[i]) - mu));
    }
    double primal = 0.0;
    for (int r = 0; r < defect_rows(); ++r) primal = std::max(primal, std::abs(e_.c[r]) / bounds_.scale[r % kOcpStates]);
    primal = std::max(primal, std::abs(held_total_residual(e_.c)) / bounds_.duration_scale);
    double dual_s = 0.0;
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      const auto& w = paths_.rows[r];
      const double scale = row_scale(w);
      primal = std::max(primal, std::abs(e_.c[w.row] - paths_.s[r]) / scale);
      dual_s = std::max(dual_s, std::abs(-lambda_[w.row] - paths_.vl[r] + paths_.vu[r]));
      if (w.has_lo) compl_err = std::max(compl_err, std::abs(paths_.vl[r] * (paths_.s[r] - w.lo) - mu));
      if (w.has_hi) compl_err = std::max(compl_err, std::abs(paths_.vu[r] * (w.hi - paths_.s[r]) - mu));
    }
    const double scale_d = std::max(1.0, (sum_abs(lambda_) + sum_abs(zl_) + sum_abs(zu_)) / (100.0 * (m_ + n_)));
    return {primal, std::max(dual_max, dual_s) / scale_d, compl_err / scale_d};
  }

  /// The barrier problem's Newton step, with delta I added while the reduced Hessian is not positive
  /// definite (first 1e-4, or a third of the last delta, then 8 times more each try). In the free mode
  /// the matrix is factored once for two steps: the affine one (mu = 0) that chooses the barrier, and
  /// the step at that barrier.
  bool newton_step() {
    pt_.z = z_;
    pt_.lambda = lambda_;
    pt_.c = e_.c;
    if (total_held_) pt_.c[rows_.total_time_row()] = held_total_residual(e_.c);
    pt_.total_time_held = total_held_;
    pt_.obj_factor = sf_;
    std::vector<double> sigma(n_, 0.0);
    for (int i = 0; i < n_; ++i) {
      if (has_lo_[i]) sigma[i] += zl_[i] / (z_[i] - lo_[i]);
      if (has_hi_[i]) sigma[i] += zu_[i] / (hi_[i] - z_[i]);
    }
    const double mu_kept = mu_;
    if (free_mode_) mu_ = 0.0;  // the affine step first
    barrier_gradient();
    add_path_terms();
    // After a step the line search cut below 10 % (on a cold mesh, after three in a row), the next
    // steps start damped: delta 1e-4, ten times more for each further cut step in a row. A nearly flat
    // direction (the heading around ring_12's loop: full steps of 0.1 rad in yaw at a primal error of
    // 5e-5, whose defects bend to 17 times the infeasibility) otherwise has every step cut to a few
    // percent until the solve ends at the acceptable level or crawls and goes to IPOPT. A cold mesh
    // waits longer: damped from its first short step, survey_20's first mesh took 82 iterations.
    const int cut_steps = settings_.start ? 1 : 3;
    double delta = short_steps_ >= cut_steps && alpha_ < 0.1 ? 1e-4 * std::pow(10.0, short_steps_ - cut_steps) : 0.0;
    bool found = false;
    for (int tries = 0; tries < 30 && !found; ++tries) {
      pt_.sigma = sigma;
      for (int i = 0; i < n_; ++i) pt_.sigma[i] += delta * scaling_[i] * scaling_[i];
      if (tries == 0) {
        newton_.condense(pt_);
      } else {
        newton_.recondense_sigma(pt_);  // only delta changed: the intervals' maps are kept
      }
      // The inertia first: a matrix that needs a larger delta is factored only, never solved.
      info_ = newton_.factor();
      if (info_.convex()) {
        info_ = newton_.solve(dz_, &lambda_plus_);  // on those factors
        delta_last_ = delta;
        found = true;
      } else {
        delta = delta == 0.0 ? (delta_last_ > 0.0 ? std::max(1e-20, delta_last_ / 3.0) : 1e-4) : 8.0 * delta;
      }
    }
    if (!found) {
      mu_ = mu_kept;
      return false;
    }
    path_steps(dz_, lambda_plus_);
    if (free_mode_) {  // the barrier from the affine step, then the step at it on the same factors
      mu_ = probed_mu();
      barrier_gradient();
      add_path_terms();
      newton_.recondense_vectors(pt_);
      info_ = newton_.solve(dz_, &lambda_plus_);
      if (info_.status != ocp::RiccatiStatus::Ok) return false;
      path_steps(dz_, lambda_plus_);
    }
    return true;
  }

  /// The barrier objective's directional derivative along the step (dz, ds): its gradient in z (the
  /// scaled objective's and the bounds' barrier terms) and in the row slacks (their barrier terms). Not
  /// pt_.grad's: that holds the eliminated rows' Sigma_s (d - s) too, which with a violated obstacle row
  /// made the slope -4.6e6 against changes of 1e-4 in phi, and Armijo's rule refused every step.
  [[nodiscard]] double barrier_slope() const {
    double slope = 0.0;
    for (int i = 0; i < n_; ++i) slope += phi_gradient(i) * dz_[i];
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) slope += paths_.grad(r, mu_) * paths_.ds[r];
    return slope;
  }

  /// The barrier objective's gradient in variable i at mu_: the scaled objective's and the bounds' terms.
  [[nodiscard]] double phi_gradient(int i) const {
    double g = sf_ * e_.grad[i];
    if (has_lo_[i]) g -= mu_ / (z_[i] - lo_[i]);
    if (has_hi_[i]) g += mu_ / (hi_[i] - z_[i]);
    return g;
  }

  /// pt_.grad: phi's gradient in z at mu_ (the slack rows' terms are added by add_path_terms).
  void barrier_gradient() {
    pt_.grad.resize(n_);
    for (int i = 0; i < n_; ++i) pt_.grad[i] = phi_gradient(i);
  }

  /// The average complementarity of the bounds and the row slacks at the step (alpha_p, alpha_d) along
  /// (dz, ds) and the multipliers' affine steps (0, 0: at the current point).
  [[nodiscard]] double average_complementarity(double alpha_p, double alpha_d) const {
    double sum = 0.0;
    int count = 0;
    for (int i = 0; i < n_; ++i) {
      if (has_lo_[i]) {
        const double sl = z_[i] - lo_[i], d = -zl_[i] - zl_[i] / sl * dz_[i];
        sum += (sl + alpha_p * dz_[i]) * (zl_[i] + alpha_d * d);
        ++count;
      }
      if (has_hi_[i]) {
        const double sl = hi_[i] - z_[i], d = -zu_[i] + zu_[i] / sl * dz_[i];
        sum += (sl - alpha_p * dz_[i]) * (zu_[i] + alpha_d * d);
        ++count;
      }
    }
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      const auto& w = paths_.rows[r];
      const double ds = paths_.ds[r];
      if (w.has_lo) {
        const double sl = paths_.s[r] - w.lo, d = -paths_.vl[r] - paths_.vl[r] / sl * ds;
        sum += (sl + alpha_p * ds) * (paths_.vl[r] + alpha_d * d);
        ++count;
      }
      if (w.has_hi) {
        const double sl = w.hi - paths_.s[r], d = -paths_.vu[r] + paths_.vu[r] / sl * ds;
        sum += (sl - alpha_p * ds) * (paths_.vu[r] + alpha_d * d);
        ++count;
      }
    }
    return count > 0 ? sum / count : 0.0;
  }

  /// Mehrotra's probing (IPOPT's mu_oracle probing): from the affine step in dz_ (mu = 0), the largest
  /// steps to the bounds (primal and dual, tau = 1) and the complementarity they would reach, mu_aff;
  /// the barrier is sigma mu_avg with sigma = (mu_aff / mu_avg)^3, within [mu_min, mu_max].
  [[nodiscard]] double probed_mu() {
    const double keep_tau = tau_;
    tau_ = 1.0;
    const double ap = primal_step_bound(dz_, paths_.ds);
    tau_ = keep_tau;
    double ad = 1.0;
    const auto dual_bound = [&](double v, double d) {
      if (d < 0.0) ad = std::min(ad, -v / d);
    };
    for (int i = 0; i < n_; ++i) {
      if (has_lo_[i]) dual_bound(zl_[i], -zl_[i] - zl_[i] / (z_[i] - lo_[i]) * dz_[i]);
      if (has_hi_[i]) dual_bound(zu_[i], -zu_[i] + zu_[i] / (hi_[i] - z_[i]) * dz_[i]);
    }
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      const auto& w = paths_.rows[r];
      if (w.has_lo) dual_bound(paths_.vl[r], -paths_.vl[r] - paths_.vl[r] / (paths_.s[r] - w.lo) * paths_.ds[r]);
      if (w.has_hi) dual_bound(paths_.vu[r], -paths_.vu[r] + paths_.vu[r] / (w.hi - paths_.s[r]) * paths_.ds[r]);
    }
    const double avg = average_complementarity(0.0, 0.0);
    if (!(avg > 0.0)) return mu_min();
    const double ratio = std::clamp(average_complementarity(ap, ad) / avg, 0.0, 1.0);
    return std::clamp(ratio * ratio * ratio * avg, mu_min(), mu_max());
  }

  /// The free mode goes on while the NLP's KKT error falls: below 0.9999 of the largest of the last 4
  /// iterations' (IPOPT's kkt-error globalization of its adaptive barrier). Otherwise the monotone mode
  /// takes over (leave_free_mode).
  bool free_progress(double kkt) {
    const bool progress = free_refs_.size() < 4 || kkt <= 0.9999 * *std::max_element(free_refs_.begin(), free_refs_.end());
    if (!progress) {
      leave_free_mode(kkt);
      return false;
    }
    free_refs_.push_back(kkt);
    if (free_refs_.size() > 4) free_refs_.erase(free_refs_.begin());
    return true;
  }

  /// The free mode's largest barrier: the starting one. (IPOPT's, 1000 times the first average
  /// complementarity, took the default mission's first mesh to mu 34-310, steps regularized by delta
  /// up to 7e4, and a line search that failed at the 21st iteration.)
  [[nodiscard]] double mu_max() const { return settings_.mu_init; }

  /// To the monotone mode, from 10 times the average complementarity (IPOPT's 0.8 left forest's first
  /// mesh at a barrier too small for its steps: the line search failed there and IPOPT took the mesh).
  void leave_free_mode(double kkt) {
    mu_ = std::clamp(10.0 * average_complementarity(0.0, 0.0), mu_min(), mu_max());
    monotone_ref_ = kkt;
    free_refs_.clear();
    free_mode_ = false;
  }

  /// The monotone barrier: mu <- max(mu_min, min(0.2 mu, mu^1.5)) while the barrier problem is solved
  /// to 10 mu. A solve that began adaptive goes back to the free mode once a barrier problem is solved
  /// with the NLP's KKT error below 0.9999 of its value at the switch.
  void monotone_update(double kkt) {
    while (mu_ > mu_min() && errors(mu_) <= 10.0 * mu_) {
      if (settings_.adaptive_mu && kkt <= 0.9999 * monotone_ref_) {
        free_mode_ = true;
        free_refs_.assign(1, kkt);
        return;
      }
      mu_ = std::max(mu_min(), std::min(0.2 * mu_, std::pow(mu_, 1.5)));
    }
  }

  /// The slack rows eliminated: J_d' Sigma_s J_d and the rows' curvature on each point's Hessian block
  /// (the total time's Sigma_s on the step's own term), J_d' (Sigma_s (d - s) + grad_s) on the gradient.
  void add_path_terms() {
    pt_.extra_hessian.clear();
    pt_.extra_begin.clear();
    pt_.total_time_sigma = 0.0;
    if (paths_.rows.empty()) return;
    // Counted per point first, then filled in place: the entries of point p at [extra_begin[p], ...).
    pt_.extra_begin.assign(static_cast<std::size_t>(layout_.collocation_points) + 1, 0);
    for (const auto& w : paths_.rows)
      if (w.family >= 0) {
        const int n = bounds_.path[w.family].n_terms;
        pt_.extra_begin[static_cast<std::size_t>(w.point) + 1] += n * n + n;
      }
    for (std::size_t p = 1; p < pt_.extra_begin.size(); ++p) pt_.extra_begin[p] += pt_.extra_begin[p - 1];
    pt_.extra_hessian.resize(static_cast<std::size_t>(pt_.extra_begin.back()));
    std::vector<int> next(pt_.extra_begin.begin(), pt_.extra_begin.end() - 1);
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      const auto& w = paths_.rows[r];
      const double sig = paths_.sigma(r);
      const double weight = sig * (e_.c[w.row] - paths_.s[r]) + paths_.grad(r, mu_);
      add_row_gradient(r, weight, pt_.grad);
      if (w.family < 0) {  // the total time, sum_p T_p: linear
        pt_.total_time_sigma = sig;
        continue;
      }
      const PathConstraint& pc = bounds_.path[w.family];
      const auto g = PathSlacks::row_gradient(pc, z_.data() + layout_.state_col(w.point));
      int& at = next[static_cast<std::size_t>(w.point)];
      for (int a = 0; a < pc.n_terms; ++a) {
        const auto ua = static_cast<std::size_t>(a);
        const int ca = pc.terms[ua].col;
        for (int b = 0; b < pc.n_terms; ++b)
          pt_.extra_hessian[static_cast<std::size_t>(at++)] = {ca, pc.terms[static_cast<std::size_t>(b)].col, sig * g[ua] * g[static_cast<std::size_t>(b)]};
        pt_.extra_hessian[static_cast<std::size_t>(at++)] = {ca, ca, 2.0 * pc.terms[ua].weight * lambda_[w.row]};
      }
    }
  }

  /// grad += weight times slack row r's gradient in z: the same on every duration for the total time
  /// (sum_p T_p), on its point's terms for a path row.
  void add_row_gradient(std::size_t r, double weight, std::vector<double>& grad) const {
    const auto& w = paths_.rows[r];
    if (w.family < 0) {
      for (int p = 0; p < layout_.phases; ++p) grad[layout_.duration_col(p)] += weight;
      return;
    }
    const PathConstraint& pc = bounds_.path[w.family];
    const int base = layout_.state_col(w.point);
    const auto g = PathSlacks::row_gradient(pc, z_.data() + base);
    for (int a = 0; a < pc.n_terms; ++a) grad[base + pc.terms[static_cast<std::size_t>(a)].col] += g[static_cast<std::size_t>(a)] * weight;
  }

  /// The slacks' steps and the slack rows' new multipliers from a step dz.
  void path_steps(const std::vector<double>& dz, std::vector<double>& lambda_plus, const std::vector<double>* residual = nullptr) {
    paths_.ds.assign(paths_.rows.size(), 0.0);
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      const auto& w = paths_.rows[r];
      double jdz = 0.0;
      if (w.family < 0) {
        for (int p = 0; p < layout_.phases; ++p) jdz += dz[layout_.duration_col(p)];
      } else {
        const PathConstraint& pc = bounds_.path[w.family];
        const int base = layout_.state_col(w.point);
        const auto g = PathSlacks::row_gradient(pc, z_.data() + base);
        for (int t = 0; t < pc.n_terms; ++t) jdz += g[static_cast<std::size_t>(t)] * dz[base + pc.terms[static_cast<std::size_t>(t)].col];
      }
      paths_.ds[r] = jdz + (residual ? (*residual)[r] : e_.c[w.row] - paths_.s[r]);
      lambda_plus[w.row] = paths_.sigma(r) * paths_.ds[r] + paths_.grad(r, mu_);
    }
  }

  /// After kWatchdogTrigger steps in a row that the line search cut, the full step (to the fraction to
  /// the boundary) tried without it, as IPOPT's watchdog does: kept where the KKT error of the barrier
  /// problem falls below 0.9 of the current point's, the filter then reset; otherwise everything is put
  /// back and the line search runs. Measured on long legs' warm meshes: a dual error of 10-40 held for
  /// 50 iterations of steps cut to 1e-3 while the infeasibility was 1e-6, ended by the first full step.
  bool watchdog_step() {
    const double before = errors(mu_);
    const std::vector<double> z = z_, lambda = lambda_, zl = zl_, zu = zu_;
    const PathSlacks paths = paths_;
    trial_.resize(n_);
    for (int i = 0; i < n_; ++i) trial_[i] = z_[i] + alpha_ * dz_[i];
    trial_s_.resize(paths_.s.size());
    for (std::size_t r = 0; r < trial_s_.size(); ++r) trial_s_[r] = paths_.s[r] + alpha_ * paths_.ds[r];
    accept();
    e_ = evaluate(nlp_, z_, m_);
    if (std::isfinite(e_.f)) {
      J_.at(nlp_, z_, m_);
      if (errors(mu_) < 0.9 * before) {
        filter_.clear();
        return true;
      }
    }
    z_ = z;
    lambda_ = lambda;
    zl_ = zl;
    zu_ = zu;
    paths_ = paths;
    e_ = evaluate(nlp_, z_, m_);
    J_.at(nlp_, z_, m_);
    return false;
  }

  /// The largest primal step along (dz, ds), at most 1, that keeps a fraction tau of every bound's and
  /// every row slack's distance to its bound.
  [[nodiscard]] double primal_step_bound(const std::vector<double>& dz, const std::vector<double>& ds) const {
    double a = 1.0;
    for (int i = 0; i < n_; ++i) {
      if (has_lo_[i] && dz[i] < 0.0) a = std::min(a, -tau_ * (z_[i] - lo_[i]) / dz[i]);
      if (has_hi_[i] && dz[i] > 0.0) a = std::min(a, tau_ * (hi_[i] - z_[i]) / dz[i]);
    }
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      const auto& w = paths_.rows[r];
      if (w.has_lo && ds[r] < 0.0) a = std::min(a, -tau_ * (paths_.s[r] - w.lo) / ds[r]);
      if (w.has_hi && ds[r] > 0.0) a = std::min(a, tau_ * (w.hi - paths_.s[r]) / ds[r]);
    }
    return a;
  }

  /// The bound multipliers' steps, and the largest steps that keep a fraction tau of every slack.
  void fraction_to_boundary() {
    tau_ = std::max(0.99, 1.0 - mu_);
    alpha_ = primal_step_bound(dz_, paths_.ds);
    alpha_z_ = 1.0;
    dzl_.assign(n_, 0.0);
    dzu_.assign(n_, 0.0);
    for (int i = 0; i < n_; ++i) {
      if (has_lo_[i]) {
        const double s = z_[i] - lo_[i];
        dzl_[i] = mu_ / s - zl_[i] - zl_[i] / s * dz_[i];
        if (dzl_[i] < 0.0) alpha_z_ = std::min(alpha_z_, -tau_ * zl_[i] / dzl_[i]);
      }
      if (has_hi_[i]) {
        const double s = hi_[i] - z_[i];
        dzu_[i] = mu_ / s - zu_[i] + zu_[i] / s * dz_[i];
        if (dzu_[i] < 0.0) alpha_z_ = std::min(alpha_z_, -tau_ * zu_[i] / dzu_[i]);
      }
    }
    const auto P = paths_.rows.size();
    paths_.dvl.assign(P, 0.0);
    paths_.dvu.assign(P, 0.0);
    for (std::size_t r = 0; r < P; ++r) {
      const auto& w = paths_.rows[r];
      const double ds = paths_.ds[r];
      if (w.has_lo) {
        const double sl = paths_.s[r] - w.lo;
        paths_.dvl[r] = mu_ / sl - paths_.vl[r] - paths_.vl[r] / sl * ds;
        if (paths_.dvl[r] < 0.0) alpha_z_ = std::min(alpha_z_, -tau_ * paths_.vl[r] / paths_.dvl[r]);
      }
      if (w.has_hi) {
        const double sl = w.hi - paths_.s[r];
        paths_.dvu[r] = mu_ / sl - paths_.vu[r] + paths_.vu[r] / sl * ds;
        if (paths_.dvu[r] < 0.0) alpha_z_ = std::min(alpha_z_, -tau_ * paths_.vu[r] / paths_.dvu[r]);
      }
    }
  }

  double barrier_phi(const std::vector<double>& x, const Evaluation& ex, const std::vector<double>& slack) const {
    double phi = sf_ * ex.f + paths_.log_barrier(slack, mu_);
    for (int i = 0; i < n_; ++i) {
      if (has_lo_[i]) phi -= mu_ * std::log(x[i] - lo_[i]);
      if (has_hi_[i]) phi -= mu_ * std::log(hi_[i] - x[i]);
    }
    return phi;
  }

  /// A trial of the line search: the point, its slacks, its functions, theta and phi there.
  struct Trial {
    std::vector<double> z, s;
    Evaluation e;
    double theta = 0.0, phi = 0.0;
  };

  /// IPOPT's second-order correction of a rejected first trial: the step's system (its factors kept)
  /// with the defects `c` and the slack rows' residuals `residual` on its right-hand side (the first
  /// correction: alpha c(z) + c(z + alpha dz), alike for the rows; each further one: the last right-hand
  /// side times its step length plus the defects at its point), the corrected point z + a dz_soc cut to
  /// the fraction to the boundary (a into `a`). Fills `t` and the step (`dz`, `lambda`, paths_.ds);
  /// false where there is none.
  bool second_order_correction(const std::vector<double>& c, const std::vector<double>& residual, Trial& t, std::vector<double>& dz,
                               std::vector<double>& lambda, double& a) {
    NewtonPoint soc;  // what recondense_vectors reads: the defects and the gradient
    soc.c = c;
    soc.grad = pt_.grad;
    // The slack rows' residuals corrected through the gradient terms that eliminated them (their
    // Sigma_s times the residual's change).
    for (std::size_t r = 0; r < paths_.rows.size(); ++r)
      add_row_gradient(r, paths_.sigma(r) * (residual[r] - (e_.c[paths_.rows[r].row] - paths_.s[r])), soc.grad);
    newton_.recondense_vectors(soc);  // the step's matrices, its factors reused
    if (newton_.solve(dz, &lambda).status != ocp::RiccatiStatus::Ok) return false;
    path_steps(dz, lambda, &residual);
    a = primal_step_bound(dz, paths_.ds);
    for (double& v : dz) v *= a;
    for (double& v : paths_.ds) v *= a;
    for (int r = 0; r < m_; ++r) lambda[r] = lambda_[r] + a * (lambda[r] - lambda_[r]);
    t.z.resize(n_);
    for (int i = 0; i < n_; ++i) t.z[i] = z_[i] + dz[i];
    t.s.resize(paths_.s.size());
    for (std::size_t r = 0; r < t.s.size(); ++r) t.s[r] = paths_.s[r] + paths_.ds[r];
    t.e = evaluate(nlp_, t.z, m_);
    t.theta = theta(t.e.c, t.s);
    t.phi = barrier_phi(t.z, t.e, t.s);
    return std::isfinite(t.phi);
  }

  /// Second-order corrections of the first trial `et` (at z + alpha dz, slacks trial_s_), as IPOPT's:
  /// each from the last one's point while the infeasibility falls by 1 % a correction. True with the
  /// accepted point in trial_ and the step in dz_ where one passes `accepts`.
  template <typename Accepts>
  bool corrected_trial(const Evaluation& et, const Accepts& accepts) {
    const auto P = paths_.rows.size();
    std::vector<double> c(m_), residual(P);
    for (int r = 0; r < m_; ++r) c[r] = alpha_ * e_.c[r] + et.c[r];
    if (total_held_) c[rows_.total_time_row()] = alpha_ * held_total_residual(e_.c) + held_total_residual(et.c);
    for (std::size_t r = 0; r < P; ++r) {
      const int row = paths_.rows[r].row;
      residual[r] = alpha_ * (e_.c[row] - paths_.s[r]) + et.c[row] - trial_s_[r];
    }
    const std::vector<double> ds_keep = paths_.ds;
    double theta_last = theta(et.c, trial_s_);
    // A warm mesh gets IPOPT's four; a cold one keeps one. Four on the cold first meshes saved
    // iterations on most missions but solved survey_20's in-house at a point 0.4-5 J above IPOPT's, down
    // a flat valley, and the warm meshes after it crawled (3.4 -> 16 s; docs/solver.md).
    const int max_soc = settings_.start ? 4 : 1;
    for (int k = 0; k < max_soc; ++k) {
      Trial t;
      std::vector<double> dz_soc, lambda_soc;
      double a = 0.0;
      if (!second_order_correction(c, residual, t, dz_soc, lambda_soc, a)) break;
      if (accepts(t.theta, t.phi)) {
        trial_ = std::move(t.z);
        trial_s_ = std::move(t.s);
        dz_ = std::move(dz_soc);
        lambda_plus_ = std::move(lambda_soc);
        return true;
      }
      if (k + 1 == max_soc || t.theta > 0.99 * theta_last) break;
      theta_last = t.theta;
      const double held = total_held_ ? a * c[rows_.total_time_row()] + held_total_residual(t.e.c) : 0.0;
      for (int r = 0; r < m_; ++r) c[r] = a * c[r] + t.e.c[r];
      if (total_held_) c[rows_.total_time_row()] = held;
      for (std::size_t r = 0; r < P; ++r) residual[r] = a * residual[r] + t.e.c[paths_.rows[r].row] - t.s[r];
    }
    paths_.ds = ds_keep;
    return false;
  }

  /// IPOPT's filter line search, without restoration: a trial point must not be dominated by the
  /// filter's (theta, phi) pairs, theta = |c|_1, phi the barrier objective. Where the step descends phi
  /// and the infeasibility is small against it (the switching condition), phi must fall by Armijo's
  /// rule; otherwise theta or phi must fall by a margin, and the filter grows. A rejected first trial
  /// gets second-order corrections (corrected_trial), one taken only where it passes the same test; the
  /// backtracking otherwise goes on along the uncorrected step.
  bool line_search() {
    if (mu_ != filter_mu_) {
      filter_.clear();
      filter_mu_ = mu_;
    }
    const double theta0 = theta(e_.c, paths_.s), phi0 = barrier_phi(z_, e_, paths_.s), theta_max = 1e4 * std::max(1.0, theta0);
    const double slope = barrier_slope();
    // IPOPT's comparisons with a round-off margin: a is below b where a - b <= 10 eps |basis|.
    const auto le = [](double a, double b, double basis) { return a - b <= 10.0 * std::numeric_limits<double>::epsilon() * std::abs(basis); };
    const auto in_filter = [&](double th, double ph) {
      for (const auto& [ft, fp] : filter_)
        if (th >= ft && ph >= fp) return true;
      return false;
    };
    const auto accepts = [&](double th, double ph) {
      if (!std::isfinite(ph) || th > theta_max || in_filter(th, ph)) return false;
      const bool switching = slope < 0.0 && alpha_ * std::pow(-slope, 2.3) > std::pow(theta0, 1.1);
      if (switching && theta0 <= 1e-4 * theta_max) return le(ph - phi0, 1e-4 * alpha_ * slope, phi0);
      if (le(th, (1.0 - 1e-5) * theta0, theta0) || le(ph - phi0, -1e-5 * theta0, phi0)) {
        filter_.emplace_back((1.0 - 1e-5) * theta0, phi0 - 1e-5 * theta0);
        return true;
      }
      return false;
    };
    trial_.assign(n_, 0.0);
    for (int cut = 0; cut < 40; ++cut, alpha_ *= 0.5) {
      for (int i = 0; i < n_; ++i) trial_[i] = z_[i] + alpha_ * dz_[i];
      trial_s_.resize(paths_.s.size());
      for (std::size_t r = 0; r < trial_s_.size(); ++r) trial_s_[r] = paths_.s[r] + alpha_ * paths_.ds[r];
      const Evaluation et = evaluate(nlp_, trial_, m_);
      const double th = theta(et.c, trial_s_), ph = barrier_phi(trial_, et, trial_s_);
      if (accepts(th, ph)) return true;
      if (cut == 0 && th >= theta0 && std::isfinite(ph) && corrected_trial(et, accepts)) return true;
    }
    return false;
  }

  /// The step taken: primal to the trial point, lambda by alpha, bound multipliers by alpha_z, kept
  /// within a factor 1e10 of mu / slack (IPOPT's kappa_Sigma safeguard).
  void accept() {
    z_ = trial_;
    paths_.s = trial_s_;
    keep_slacks();
    for (std::size_t r = 0; r < paths_.rows.size(); ++r) {
      const auto& w = paths_.rows[r];
      paths_.vl[r] += alpha_z_ * paths_.dvl[r];
      paths_.vu[r] += alpha_z_ * paths_.dvu[r];
      if (w.has_lo) paths_.vl[r] = std::clamp(paths_.vl[r], mu_ / (1e10 * (paths_.s[r] - w.lo)), 1e10 * mu_ / (paths_.s[r] - w.lo));
      if (w.has_hi) paths_.vu[r] = std::clamp(paths_.vu[r], mu_ / (1e10 * (w.hi - paths_.s[r])), 1e10 * mu_ / (w.hi - paths_.s[r]));
    }
    for (int r = 0; r < m_; ++r) lambda_[r] += alpha_ * (lambda_plus_[r] - lambda_[r]);
    for (int i = 0; i < n_; ++i) {
      zl_[i] += alpha_z_ * dzl_[i];
      zu_[i] += alpha_z_ * dzu_[i];
      if (has_lo_[i]) zl_[i] = std::clamp(zl_[i], mu_ / (1e10 * (z_[i] - lo_[i])), 1e10 * mu_ / (z_[i] - lo_[i]));
      if (has_hi_[i]) zu_[i] = std::clamp(zu_[i], mu_ / (1e10 * (hi_[i] - z_[i])), 1e10 * mu_ / (hi_[i] - z_[i]));
    }
  }

  const InteriorPointSettings& settings_;
  const ProblemBounds& bounds_;
  const Layout& layout_;
  RowMap rows_;
  bool total_held_ = false;  ///< more than one phase and a fixed final time: the total-time row is an equality
  PathSlacks paths_;
  std::vector<double> trial_s_;
  CollocationNlp nlp_;
  StagedNewton newton_;
  Jacobian J_;
  double sf_ = 1.0;
  Ipopt::Index n_ = 0, m_ = 0;
  std::vector<double> lo_, hi_;
  std::vector<double> scaling_;  ///< per variable: IPOPT's x_scaling (the scaled variable is scaling_ z)
  std::vector<bool> fixed_, has_lo_, has_hi_;
  std::vector<double> z_, lambda_, zl_, zu_;
  Evaluation e_;
  NewtonPoint pt_;
  ocp::RiccatiInfo info_;  ///< the last step's solve
  std::vector<double> dz_, lambda_plus_, dzl_, dzu_, trial_;
  static constexpr int kWatchdogTrigger = 5;
  /// Iterations a cold monotone solve may spend at its final barrier (docs/solver.md: 25 cut only
  /// survey_20's crawl on bench/missions, missions_more and 50 random missions).
  static constexpr int kFloorIterations = 25;
  int acceptable_ = 0, tiny_steps_ = 0, short_steps_ = 0, failed_watchdogs_ = 0, at_floor_ = 0;
  bool tiny_step_ = false;
  double mu_ = 0.1, delta_last_ = 0.0, tau_ = 0.99, alpha_ = 1.0, alpha_z_ = 1.0, filter_mu_ = -1.0;
  bool free_mode_ = false;          ///< the adaptive barrier's free mode: mu from probing each iteration
  std::vector<double> free_refs_;   ///< the free mode's last KKT errors
  double monotone_ref_ = 0.0;       ///< the KKT error when the monotone mode took over
  std::vector<std::pair<double, double>> filter_;
};

}  // namespace

InteriorPointResult solve_interior_point(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout,
                                         std::vector<double> z0, const InteriorPointSettings& settings) {
  return InteriorPoint(model, bounds, layout, std::move(z0), settings).run();
}

}  // namespace quadjoule::detail
