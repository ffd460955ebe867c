#pragma once
// The structured linear algebra of quadjoule's own OCP solver (docs/solver.md): the Newton system of a
// multi-stage problem solved by a Riccati recursion over its stages, with equality constraints at every
// stage and at the end handled by the generalized recursion of FATROP's kind (constraints that a stage's
// inputs cannot meet are passed back to the stage before). No IPOPT, Eigen only.
//
// The stage QP, k = 0..K-1 (x_k: nx_k, u_k: nu_k, sizes free per stage):
//   min  sum_k [ 1/2 x_k' Q_k x_k + u_k' S_k x_k + 1/2 u_k' R_k u_k + q_k' x_k + r_k' u_k ]
//        + 1/2 x_K' Q_K x_K + q_K' x_K
//   s.t. x_{k+1} = A_k x_k + B_k u_k + b_k      (multiplier lambda_{k+1})
//        C_k x_k + D_k u_k = e_k                (multiplier mu_k; 0 rows: none)
//        C_K x_K = e_K                          (multiplier mu_K)
// with the Lagrangian f + sum lambda_{k+1}' (A x + B u + b - x_{k+1}) + sum mu_k' (C x + D u - e).
//
// The recursion, backward: with the cost-to-go V_{k+1}(x) = 1/2 x' P x + p' x on the constraint-to-go
// G_{k+1} x = g_{k+1}, substitute the dynamics; the rows [D_k; G_{k+1} B_k] u = ... are split by a
// column-pivoted QR of their transpose into those u can meet (they fix u's component in the rows' range)
// and those it cannot (passed back as G_k x_k = g_k); u's component in the rows' null space (an
// orthonormal basis Z) minimises the stage's reduced Hessian Z' H_uu Z, factored by LDL'. At
// x_0 the constraint-to-go is met on its null space. Forward: x, u, then the multipliers from the same
// factors. The reduced Hessian of the whole QP is congruent to the blocks factored, so their inertia is
// its inertia; with constraints of full row rank m the KKT matrix has inertia (pos + m, neg + m, 0).
// Parameters constant over stages (a phase duration) are states with identity dynamics.

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <vector>

namespace quadjoule::ocp {

struct Stage {
  Eigen::MatrixXd A, B;  ///< nx_{k+1} x nx_k, nx_{k+1} x nu_k
  Eigen::VectorXd b;     ///< nx_{k+1}
  Eigen::MatrixXd Q, S, R;  ///< nx x nx, nu x nx, nu x nu (Q, R symmetric)
  Eigen::VectorXd q, r;
  Eigen::MatrixXd C, D;  ///< stage equality constraints, m_k x nx and m_k x nu (m_k may be 0)
  Eigen::VectorXd e;
};

struct Terminal {
  Eigen::MatrixXd Q;  ///< nx_K x nx_K, symmetric
  Eigen::VectorXd q;
  Eigen::MatrixXd C;  ///< terminal equality constraints, m_K x nx_K
  Eigen::VectorXd e;
};

struct StagedQp {
  std::vector<Stage> stages;
  Terminal terminal;
  [[nodiscard]] int horizon() const { return static_cast<int>(stages.size()); }
  [[nodiscard]] int primal_size() const;      ///< sum nx_k (k = 0..K) + sum nu_k
  [[nodiscard]] int constraint_count() const; ///< sum nx_{k+1} + sum m_k + m_K
};

struct StagedSolution {
  std::vector<Eigen::VectorXd> x;       ///< x_0 .. x_K
  std::vector<Eigen::VectorXd> u;       ///< u_0 .. u_{K-1}
  std::vector<Eigen::VectorXd> lambda;  ///< lambda_1 .. lambda_K (index k holds lambda_{k+1})
  std::vector<Eigen::VectorXd> mu;      ///< mu_0 .. mu_K
};

struct Inertia {
  int positive = 0, negative = 0, zero = 0;
  friend bool operator==(const Inertia&, const Inertia&) = default;
};

enum class RiccatiStatus : int {
  Ok = 0,
  Singular = -1,          ///< a reduced Hessian block is singular, or the constraints are rank deficient
  InvalidInput = -2,      ///< sizes do not fit together
};
const char* to_string(RiccatiStatus s);

struct RiccatiInfo {
  RiccatiStatus status = RiccatiStatus::InvalidInput;
  Inertia reduced_hessian;  ///< inertia of the Hessian on the null space of all constraints
  int constraints = 0;      ///< m: rows of all equality constraints (dynamics included)
  int refinement_steps = 0; ///< steps of iterative refinement taken
  double residual = 0.0;    ///< the KKT residual's largest entry before the last step taken (0: no refinement)
  /// The KKT matrix's inertia, (pos + m, neg + m, 0), when the constraints have full row rank.
  [[nodiscard]] Inertia kkt() const { return {reduced_hessian.positive + constraints, reduced_hessian.negative + constraints, 0}; }
  /// True when the reduced Hessian is positive definite: the step is a descent direction (IPOPT's test).
  [[nodiscard]] bool convex() const { return status == RiccatiStatus::Ok && reduced_hessian.negative == 0 && reduced_hessian.zero == 0; }
};

namespace detail {
/// Stacked rows Gu u + Gx x = gamma split by a column-pivoted QR of Gu' (riccati.cpp's split).
struct RowSplit {
  Eigen::MatrixXd Qu1;        ///< range of Gu' (nu x r, orthonormal)
  Eigen::MatrixXd R11;        ///< its r x r triangular factor
  Eigen::MatrixXd T;          ///< rows passed back: T (gamma - Gx x) = 0, T Gu = 0
  Eigen::MatrixXd Z;          ///< orthonormal basis of Gu's null space (nu x (nu - r))
  Eigen::VectorXi perm;       ///< the rows' pivot order
  int rank = 0;               ///< r: rows u can meet
  /// No rows at all (most stages): Z is the identity and Qu1, R11, T are empty; none of them is stored,
  /// and the products with Z are skipped (they are exact with the identity, so the answer is the same).
  bool none = false;
};

/// What the backward pass keeps of stage k for the forward pass.
struct StageFactors {
  Eigen::MatrixXd L;          ///< u_k = L x_k + l
  Eigen::VectorXd l;
  Eigen::MatrixXd Huu, Hux;   ///< the stage's Hessian with the cost-to-go substituted
  Eigen::VectorXd hu;
  RowSplit split;             ///< the stacked rows [D_k; G_{k+1} B_k]
  Eigen::LDLT<Eigen::MatrixXd> Hww;  ///< LDL' of the reduced Hessian Z' Huu Z
  int stage_rows = 0;         ///< m_k, the stage's own rows first in the stack
  Eigen::MatrixXd P, G;       ///< cost-to-go and constraint-to-go at x_{k+1}
  Eigen::VectorXd p, g;
};
}  // namespace detail

/// Solves the QP's KKT system (docs/solver.md). A row of the stacked constraints counts as met by a
/// stage's inputs when its QR pivot is above `rank_tolerance` times the largest (smaller ones are passed
/// back: a nearly dependent row met by tiny pivots would amplify round-off, measured on random QPs); a
/// pivot of a reduced Hessian block below `pivot_tolerance` times the block's size counts as zero.
class RiccatiSolver {
 public:
  explicit RiccatiSolver(double rank_tolerance = 1e-7, double pivot_tolerance = 1e-13)
      : rank_tolerance_(rank_tolerance), pivot_tolerance_(pivot_tolerance) {}
  /// Factors and solves, then improves the answer by at most `refinement_steps` steps of iterative
  /// refinement, each a backward and forward pass of the residual's vectors on the same factors: the
  /// recursion's own error grows with the conditioning of the constraint splits (measured up to 1e-8
  /// backward error on random QPs, 1e-14 after one step; on the collocation NLP's QPs, where the rows
  /// passed back are nearly dependent, each step gains about two digits). Refinement stops early when a
  /// step no longer halves the residual (the worse of the last two answers is then dropped), or, after
  /// at least one step, when the residual's largest entry is at most `residual_ratio` times the sum of
  /// the right-hand side's and the answer's largest entries (IPOPT's residual_ratio_max test; 0: off).
  RiccatiInfo solve(const StagedQp& qp, StagedSolution& out, int refinement_steps = 1, double residual_ratio = 0.0);
  /// Solves a QP whose matrices are those of the last solve() and whose vectors (q, r, b, e) may differ,
  /// on the factors that solve kept: a backward and a forward pass of vectors, the refinement as in
  /// solve(). The result's inertia and status are the last factorization's; with no factorization
  /// before (or another horizon), the status is InvalidInput and nothing is solved.
  RiccatiInfo resolve(const StagedQp& qp, StagedSolution& out, int refinement_steps = 1, double residual_ratio = 0.0);
  /// Factors the QP's matrices and keeps the factors for resolve(), solving nothing: the status and the
  /// inertia, for an inertia test before a solve (an interior point's matrix that needs a larger
  /// regularization is never solved).
  RiccatiInfo factorize(const StagedQp& qp);

 private:
  /// The vectors of a QP (q, r, b, e per stage; q and e at the end), the QP's own or a residual's.
  struct Vectors {
    std::vector<Eigen::VectorXd> q, r, b, e;
    Eigen::VectorXd qK, eK;
  };
  /// Scratch of a factorization and of the vectors' passes, kept so that a solve of the same sizes
  /// allocates little.
  struct Scratch {
    Eigen::MatrixXd P, G, PA, PB, Hxx, Gu, Gx, G_back, Hww, HL, Pn;
    Eigen::VectorXd Pb_p, hx, gamma, t, pi, nu;
    Vectors v;
    StagedSolution residual, delta;
  };
  RiccatiInfo factor(const StagedQp& qp);
  RiccatiInfo solve_factored(const StagedQp& qp, StagedSolution& out, int refinement_steps, double residual_ratio);
  RiccatiInfo factored_;  ///< the last factor()'s status and inertia
  void solve_vectors(const StagedQp& qp, const Vectors& v, StagedSolution& out);
  double rank_tolerance_, pivot_tolerance_;
  std::vector<detail::StageFactors> factors_;  ///< kept between solves (sizes reused)
  /// x_0's split of the constraint-to-go and its reduced cost-to-go, from the last factor().
  Eigen::MatrixXd P0_;
  detail::RowSplit split0_;
  Eigen::LDLT<Eigen::MatrixXd> H0_;
  Scratch ws_;
};

/// The KKT residual of `v` in the layout of a StagedSolution: x and u hold the stationarity in x_k and
/// u_k, lambda the dynamics rows, mu the equality rows (zero at the exact solution).
StagedSolution kkt_residual(const StagedQp& qp, const StagedSolution& v);
/// The same into `r` (its vectors reused where their sizes fit).
void kkt_residual(const StagedQp& qp, const StagedSolution& v, StagedSolution& r);

/// The same KKT system written out densely, for tests and as a reference: the unknowns in the order
/// [x_0 u_0 x_1 u_1 ... x_K | lambda_1 .. lambda_K mu_0 .. mu_K]; `rhs` receives the right-hand side.
Eigen::MatrixXd dense_kkt(const StagedQp& qp, Eigen::VectorXd& rhs);
/// The unknowns of a dense solve back into a StagedSolution, and a StagedSolution as those unknowns.
StagedSolution unpack(const StagedQp& qp, const Eigen::VectorXd& kkt_solution);
Eigen::VectorXd pack(const StagedQp& qp, const StagedSolution& solution);

}  // namespace quadjoule::ocp
