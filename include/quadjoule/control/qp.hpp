#pragma once
// Dense convex QP for the LPV-MPC attitude controller:
//
//     minimize 1/2 x'Hx + f'x   subject to   A x <= b,
//
// H symmetric positive definite (n x n), A (m x n). Two-sided bounds lo <= C x <= hi are passed by stacking
// [C; -C] x <= [hi; -lo]. The solver is the Goldfarb-Idnani dual active-set method; see src/control/qp.cpp
// for the math. All work space is allocated by the constructor for sizes up to (n_max, m_max); solve()
// allocates nothing, so it may run inside the control loop.

#include <Eigen/Core>

namespace quadjoule {

/// Outcome of one solve. Negative values are failures.
enum class QpStatus : int {
  Optimal = 0,          ///< KKT point found (the unique minimizer, H being positive definite)
  Infeasible = -1,      ///< the constraints A x <= b admit no point (primal infeasible)
  IterationLimit = -2,  ///< QpSettings::max_iterations active-set changes without reaching optimality
  InvalidInput = -3,    ///< non-finite data, H not symmetric positive definite, or sizes wrong/beyond capacity
};

/// Short lower-case name of a status ("optimal", "infeasible", ...), for logs and messages.
const char* to_string(QpStatus status);

struct QpInfo {
  QpStatus status = QpStatus::InvalidInput;
  int iterations = 0;  ///< active-set changes (constraint additions plus drops) of the main loop
  double objective = 0.0;  ///< 1/2 x'Hx + f'x at the returned x (NaN on InvalidInput)
  /// Largest of: |Hx + f + A'lambda|_inf, max_i (Ax - b)_i^+, max_i |lambda_i (Ax - b)_i|, max_i (-lambda_i)^+.
  /// Absolute (not scaled); NaN on InvalidInput.
  double kkt_residual = 0.0;
  int active_constraints = 0;  ///< rows of A held with equality at x (size of the final active set)
  bool warm_started = false;   ///< the solve began from (part of) the previous active set
};

struct QpSettings {
  /// Start from the previous solve's active set (same n, and indices still < m). The set is rebuilt,
  /// linearly dependent rows are skipped, and rows whose equality-constrained multiplier comes out negative
  /// are dropped, most negative first, until the start is dual feasible; a set that empties that way is a
  /// cold start. Pays off when successive problems are close (receding horizon). Default off so that a
  /// solve does not depend on the history of the object.
  bool warm_start = false;
  /// Limit on active-set changes per solve; 0 means 10 (n + m). Each change costs O(n^2 + m n).
  int max_iterations = 0;
  /// A row counts as violated when b_i - a_i x < -primal_tol (1 + |b_i| + |a_i|_1 |x|_inf), i.e. relative
  /// to the rounding error of the row. Default 1e-12; raising it ends sooner with a slightly violated x.
  double primal_tol = 1e-12;
  /// A row whose normal has H^-1-weighted component outside the span of the active normals below
  /// dependency_tol times its norm is treated as linearly dependent on them. Default 1e-10; raising it
  /// protects against ill-conditioned active sets, lowering it admits nearly parallel rows.
  double dependency_tol = 1e-10;
  /// A violated row whose normal depends on the active ones (its value is fixed by them, so only rounding
  /// separates it from them) is set aside, not taken as proof of infeasibility, when violated by less than
  /// dependent_row_tol (1 + |b_i| + |a_i|_1 |x|_inf). Default 1e-9; matters at degenerate vertices of
  /// ill-conditioned problems. Such a row's violation shows in kkt_residual.
  double dependent_row_tol = 1e-9;
  /// Newton refinement passes of the final KKT system with the factorization at hand (O(n^2) each).
  /// Default 1; removes the rounding error the incremental updates accumulate.
  int refinement_steps = 1;
};

/// Goldfarb-Idnani dual active-set solver for dense QPs with up to n_max variables and m_max rows.
class DenseQpSolver {
 public:
  DenseQpSolver(int n_max, int m_max, const QpSettings& settings = {});

  /// Solves the QP and writes the minimizer into x (size n). H (n x n) must be symmetric to a relative
  /// 1e-10 and positive definite with every Cholesky pivot above 1e-12 n max_i H_ii (condition number up
  /// to about 1e12 / n); its lower triangle is factorized. A is m x n and b has m entries (m may
  /// be 0). On Infeasible or IterationLimit, x is the last iterate; on InvalidInput it is left untouched.
  /// Pass plain matrices or blocks of them: an expression that needs a temporary to bind to Ref would
  /// allocate in the caller's conversion, outside this function.
  QpInfo solve(const Eigen::Ref<const Eigen::MatrixXd>& H, const Eigen::Ref<const Eigen::VectorXd>& f,
               const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
               Eigen::Ref<Eigen::VectorXd> x);

  // The accessors below describe the last solve that did not return InvalidInput.

  /// Multipliers lambda >= 0 of the last solve, one per row of A, in its first m entries (zero for rows
  /// not in the active set): Hx + f + A'lambda = 0 at the optimum.
  [[nodiscard]] const Eigen::VectorXd& multipliers() const { return lambda_; }
  /// Row indices of the final active set of the last solve, in its first info.active_constraints entries
  /// (in the order the factorization holds them, not sorted).
  [[nodiscard]] const Eigen::VectorXi& active_set() const { return active_; }
  [[nodiscard]] int active_count() const { return q_; }

  /// Forgets the active set so that the next solve starts cold even with warm_start on.
  void reset_warm_start() { warm_q_ = -1; }

  [[nodiscard]] const QpSettings& settings() const { return settings_; }
  void set_settings(const QpSettings& settings) { settings_ = settings; }
  [[nodiscard]] int n_max() const { return n_max_; }
  [[nodiscard]] int m_max() const { return m_max_; }

 private:
  /// Sizes within the capacity, finite data, H symmetric.
  [[nodiscard]] bool accepts(const Eigen::Ref<const Eigen::MatrixXd>& H, const Eigen::Ref<const Eigen::VectorXd>& f,
                             const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b,
                             const Eigen::Ref<const Eigen::VectorXd>& x) const;
  /// The inactive row most violated at x_ (scaled by its 1-norm), or -1 when none is; fills slack_.
  int most_violated(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b, int n, int m);
  /// Moves towards row p (its normal loaded), dropping active rows whose multiplier reaches zero, until p is
  /// active (Optimal), or the iteration limit or infeasibility ends the solve.
  QpStatus make_active(int p, const Eigen::Ref<const Eigen::VectorXd>& b, int n, int max_iterations, int& iterations);
  bool factorize(const Eigen::Ref<const Eigen::MatrixXd>& H);
  [[nodiscard]] bool normal_independent(int n) const;
  void add_constraint(int n);
  void drop_constraint(int k, int n);
  void load_normal(const Eigen::Ref<const Eigen::MatrixXd>& A, int row, int n);
  bool warm_start_point(const Eigen::Ref<const Eigen::VectorXd>& f, const Eigen::Ref<const Eigen::MatrixXd>& A,
                        const Eigen::Ref<const Eigen::VectorXd>& b, int n, int m);
  void refine(const Eigen::Ref<const Eigen::MatrixXd>& H, const Eigen::Ref<const Eigen::VectorXd>& f,
              const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b, int n);
  void finish(QpInfo& info, const Eigen::Ref<const Eigen::MatrixXd>& H, const Eigen::Ref<const Eigen::VectorXd>& f,
              const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::VectorXd>& b, int n, int m,
              Eigen::Ref<Eigen::VectorXd> x);

  int n_max_, m_max_;
  QpSettings settings_;

  Eigen::MatrixXd J_;       ///< n x n: J = L^-T Q, with H = L L' and J' N = [R; 0] for the active normals N
  Eigen::MatrixXd R_;       ///< q x q upper triangular part of J' N
  Eigen::VectorXd x_;       ///< current iterate
  Eigen::VectorXd u_;       ///< multipliers of the active set, in active-set order
  Eigen::VectorXd normal_;  ///< normal of the row being added, n_p = -a_p
  Eigen::VectorXd d_;       ///< J' n_p
  Eigen::VectorXd z_;       ///< primal step direction
  Eigen::VectorXd r_;       ///< dual step direction R^-1 d_1
  Eigen::VectorXd work_;    ///< n-vector scratch
  Eigen::VectorXd slack_;   ///< b - A x, m entries
  Eigen::VectorXd row_abs_; ///< |a_i|_1 per row
  Eigen::VectorXd lambda_;  ///< multipliers per row, m entries
  Eigen::VectorXi active_;  ///< row indices of the active set
  Eigen::VectorXi warm_;    ///< active set kept for the next warm start
  Eigen::Matrix<char, Eigen::Dynamic, 1> is_active_;  ///< per row: inactive, active, or set aside
  int q_ = 0;               ///< size of the active set
  int warm_q_ = -1;         ///< size of warm_, -1 when there is none
  int warm_n_ = 0;          ///< n of the solve that left warm_
};

}  // namespace quadjoule
