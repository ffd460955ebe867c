#pragma once
// Private: the LGR transcription as an IPOPT TNLP, with exact sparse first and second derivatives from
// forward-mode automatic differentiation (Eigen's AutoDiffScalar) node by node, and the Hessian of each
// node's Lagrangian term in closed form (model_hessian.hpp).

#include <IpTNLP.hpp>

#include <Eigen/Core>
#include <array>
#include <atomic>
#include <chrono>
#include <optional>
#include <vector>

#include "quadjoule/plan/mission.hpp"
#include <vector>
#include "transcription.hpp"

namespace quadjoule::detail {

/// One family of path constraints, imposed at every interior state point i = 1..N-1: a diagonal quadratic
/// in at most kMaxTerms of the point's states,
///   lower <= sum_t weight_t (X_i[col_t] - center_t)^2 <= upper.
/// Spheres (position, |p - c|^2 >= r^2), vertical cylinders (x, y only), the speed bound (velocity,
/// |v|^2 <= v_max^2) and the thrust reserve for an unknown wind (rotor speeds and airspeed,
/// docs/ocp.md) are all of this form; its Hessian is the constant diagonal 2 lambda weight.
struct PathConstraint {
  struct Term {
    int col = 0;          ///< the state's column (os::)
    double center = 0.0;
    double weight = 1.0;
  };
  static constexpr int kMaxTerms = 8;
  std::array<Term, kMaxTerms> terms{};
  int n_terms = 0;
  double lower = 0.0, upper = 2e19;
  double scale = 1.0;                ///< typical magnitude of the row (for IPOPT's scaling)

  /// sum_c mask_c (X[col + c] - center_c)^2 over the components with mask_c != 0.
  static PathConstraint of_vector(int col, const Vec3& center, const Vec3& mask, double lower, double upper, double scale);
  void add(int col, double center, double weight) { terms[static_cast<std::size_t>(n_terms++)] = {col, center, weight}; }
  /// The row at the point whose states start at x.
  [[nodiscard]] double value(const double* x) const {
    double v = 0.0;
    for (int t = 0; t < n_terms; ++t) {
      const Term& w = terms[static_cast<std::size_t>(t)];
      v += w.weight * (x[w.col] - w.center) * (x[w.col] - w.center);
    }
    return v;
  }
};

/// The mission's obstacles (inflated by its clearance for an unknown wind), the speed bound (speed_max <= 0
/// or infinite: none) and the thrust reserve for an unknown wind (when the mission asks for a margin on a
/// model with drag) as path constraints. `cruise` [m/s] is the airspeed where the reserve's bound on the
/// drag is exact (docs/ocp.md, margins for an unknown wind).
std::vector<PathConstraint> path_constraints(const Mission& mission, const Params& params, double speed_max, double position_scale,
                                             double cruise);
/// The margin for an unknown wind of `mission.uncertainty` on this model (docs/ocp.md): zero when the
/// mission asks for none or the model has no drag.
struct WindMargin {
  double wind = 0.0;            ///< W [m/s]
  double drag_at_rest = 0.0;    ///< |F| of W on the vehicle at rest, D W + c W^2 [N]
  double tilt = 0.0;            ///< the tilt that force takes at hover, atan(F / (m g)) [rad]
  double clearance = 0.0;       ///< obstacles grow and the geofence shrinks by this [m]
  [[nodiscard]] bool active() const { return wind > 0.0; }
};
WindMargin wind_margin(const Mission& mission, const Params& params);
/// The margin's thrust-reserve row (path_constraints; scale: the thrust at the rotor bound, 4 cT O_hi^2
/// [N]), none without a margin or drag. `cruise` [m/s]: the airspeed where its bound on the drag is exact.
std::optional<PathConstraint> thrust_reserve_row(const Mission& mission, const Params& params, const WindMargin& margin, double cruise);

/// Multipliers of a solved NLP, or the starting multipliers of the next (IPOPT's warm start).
struct Multipliers {
  std::vector<double> z_lower, z_upper, lambda;
  [[nodiscard]] bool empty() const { return lambda.empty(); }
};

/// Bounds on states and controls, the boundary conditions and scales for one problem.
struct ProblemBounds {
  std::array<double, kOcpVars> lower{}, upper{}, scale{};
  std::array<double, kOcpStates> start{}, goal{};
  std::vector<Vec3> waypoints;
  std::vector<PathConstraint> path;
  double duration_lower = 0.0, duration_upper = 60.0;   ///< per phase
  double total_lower = 0.5, total_upper = 60.0;         ///< sum of durations
  double duration_scale = 5.0, objective_scale = 1e-3;
};

/// The variables' bounds (x_l, x_u: layout.variables() each): the states' and controls' own, the start
/// and the goal held (lower = upper), the waypoints' positions held, the phase durations'.
void variable_bounds(const ProblemBounds& bounds, const Layout& layout, double* x_l, double* x_u);

/// Where each constraint row lives: defects (16 per collocation point), then one block of N - 1 rows per
/// path-constraint family (interior state points 1..N-1), then (P > 1) the total time. The only place row
/// offsets are computed; the NLP's blocks and the planner's multiplier warm start both use it.
struct RowMap {
  int points = 0;             ///< collocation points N
  int families = 0;           ///< path-constraint families
  bool total_time = false;    ///< a row for the sum of the phase durations (more than one phase)
  RowMap(const Layout& layout, std::size_t path_families)
      : points(layout.collocation_points), families(static_cast<int>(path_families)), total_time(layout.phases > 1) {}
  [[nodiscard]] int defect(int point, int r) const { return kOcpStates * point + r; }
  [[nodiscard]] int path(int family, int point) const { return kOcpStates * points + family * (points - 1) + (point - 1); }
  [[nodiscard]] int total_time_row() const { return path(families, 1); }
  [[nodiscard]] int count() const { return total_time_row() + (total_time ? 1 : 0); }
};

/// Writes sparse entries in one fixed order: the structure (rows, cols), the values, or just the count.
struct Triplets {
  Ipopt::Index* rows;
  Ipopt::Index* cols;
  Ipopt::Number* values;
  int count = 0;
  /// Set: each entry is not written but multiplied, product[col] += stored[k] lambda[row] for the k-th
  /// entry (a structure pass over values kept from an earlier one: J' lambda without the row and column
  /// arrays).
  const double* stored = nullptr;
  const double* lambda = nullptr;
  double* product = nullptr;
  void operator()(int row, int col, double value) {
    if (product) {
      product[col] += stored[count++] * lambda[row];
      return;
    }
    if (rows) {
      rows[count] = row;
      cols[count] = col;
    }
    if (values) values[count] = value;
    ++count;
  }
};

/// Per collocation point, at the NLP's current point: f, df/dz (16 x 20), L, dL/dz.
struct NodeCache {
  std::vector<Eigen::Matrix<double, kOcpStates, 1>> f;
  std::vector<Eigen::Matrix<double, kOcpStates, kOcpVars>> df;
  std::vector<double> cost;
  std::vector<Eigen::Matrix<double, kOcpVars, 1>> dcost;
};

/// Structural sparsity of the model, found once by AD at random points.
struct ModelPattern {
  std::array<std::array<bool, kOcpVars>, kOcpStates> jac{};  ///< df_r / dz_c may be nonzero
  std::array<bool, kOcpVars> cost{};                         ///< dL / dz_c may be nonzero
  std::array<std::array<bool, kOcpVars>, kOcpVars> hess{};   ///< lower triangle of the Lagrangian's Hessian
  std::vector<int> nonlinear;                                ///< variables with any Hessian entry
  explicit ModelPattern(const OcpModel& model);
};

class CollocationNlp : public Ipopt::TNLP {
 public:
  CollocationNlp(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout,
                 std::vector<double> start_point, bool exact_hessian);
  /// Multipliers sized for this layout, handed to IPOPT with the primal start (with warm_start_init_point
  /// set by the caller).
  void set_start_multipliers(Multipliers m) { start_multipliers_ = std::move(m); }

  /// Where the constraint rows are (defects, path families, total time).
  [[nodiscard]] const RowMap& rows() const { return rows_; }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g, Ipopt::Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override;
  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m, Ipopt::Number* g_l,
                       Ipopt::Number* g_u) override;
  bool get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool init_z, Ipopt::Number* z_L,
                          Ipopt::Number* z_U, Ipopt::Index m, bool init_lambda, Ipopt::Number* lambda) override;
  bool get_scaling_parameters(Ipopt::Number& obj_scaling, bool& use_x_scaling, Ipopt::Index n,
                              Ipopt::Number* x_scaling, bool& use_g_scaling, Ipopt::Index m,
                              Ipopt::Number* g_scaling) override;
  bool eval_f(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Number& obj_value) override;
  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Number* grad_f) override;
  bool eval_g(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Index m, Ipopt::Number* g) override;
  bool eval_jac_g(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Index m, Ipopt::Index nele_jac,
                  Ipopt::Index* iRow, Ipopt::Index* jCol, Ipopt::Number* values) override;
  bool eval_h(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Number obj_factor, Ipopt::Index m,
              const Ipopt::Number* lambda, bool new_lambda, Ipopt::Index nele_hess, Ipopt::Index* iRow,
              Ipopt::Index* jCol, Ipopt::Number* values) override;
  void finalize_solution(Ipopt::SolverReturn status, Ipopt::Index n, const Ipopt::Number* x, const Ipopt::Number* z_L,
                         const Ipopt::Number* z_U, Ipopt::Index m, const Ipopt::Number* g,
                         const Ipopt::Number* lambda, Ipopt::Number obj_value, const Ipopt::IpoptData* ip_data,
                         Ipopt::IpoptCalculatedQuantities* ip_cq) override;

  [[nodiscard]] const std::vector<double>& solution() const { return solution_; }
  [[nodiscard]] int constraints() const { return rows_.count(); }
  /// IPOPT stops (User_Requested_Stop) at the first iteration past this wall-clock time.
  void set_deadline(std::chrono::steady_clock::time_point t) { deadline_ = t; }
  /// ... and at the first iteration after `*stop` is raised (may be null).
  void set_stop(const std::atomic<bool>* stop) { stop_ = stop; }
  bool intermediate_callback(Ipopt::AlgorithmMode, Ipopt::Index, Ipopt::Number, Ipopt::Number, Ipopt::Number,
                             Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Index,
                             const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    return std::chrono::steady_clock::now() < deadline_ && !(stop_ != nullptr && stop_->load());
  }
  /// The multipliers at the solution (finalize_solution), for the next mesh's warm start.
  [[nodiscard]] const Multipliers& multipliers() const { return multipliers_; }
  /// out = J' lambda for Jacobian values in eval_jac_g's order (`values`, nnz of them), out of size n
  /// zeroed first: the entries' rows and columns regenerated by a structure pass, not stored.
  void jacobian_transpose_times(const double* values, const double* lambda, double* out) const;

 private:
  /// Fills the Jacobian's structure (values == nullptr) or its values at the cached point.
  void jacobian(Ipopt::Index* iRow, Ipopt::Index* jCol, Ipopt::Number* values) const;
  void evaluate_nodes(const double* z);
  void hessian(const double* z, double obj_factor, const double* lambda, Ipopt::Index* iRow, Ipopt::Index* jCol,
               Ipopt::Number* values) const;
  [[nodiscard]] double phase_duration(const double* z, int phase) const { return z[layout_.duration_col(phase)]; }
  [[nodiscard]] double quadrature_weight(const IntervalLayout& iv, int l) const { return 0.5 * iv.h * iv.rule->weights(l); }

  const OcpModel& model_;
  ProblemBounds bounds_;
  const Layout& layout_;
  RowMap rows_;
  ModelPattern pattern_;
  std::vector<double> start_;
  bool exact_hessian_;
  int nnz_jac_ = 0, nnz_hess_ = 0;
  std::array<bool, kOcpVars> path_diag_{};  ///< Hessian diagonal entries the path constraints touch
  Multipliers start_multipliers_, multipliers_;
  std::chrono::steady_clock::time_point deadline_ = std::chrono::steady_clock::time_point::max();
  const std::atomic<bool>* stop_ = nullptr;

  NodeCache nodes_;        ///< at z_
  std::vector<double> z_;  ///< the point the caches belong to

  std::vector<double> solution_;
};

}  // namespace quadjoule::detail
