#pragma once
// Private: one Newton step of a mesh's collocation NLP through quadjoule's own structured solver
// (docs/solver.md): each interval condensed to a stage of the staged QP (include/quadjoule/ocp/riccati.hpp)
// and the stages solved by the Riccati recursion. Any number of phases (waypoints); path rows come in
// eliminated through their slacks (NewtonPoint::extra_hessian), the total-time row of a multi-phase
// problem either so (total_time_sigma) or held (total_time_held).
//
// The step solves  [W + diag(sigma)  J'] [dz      ]     [grad]
//                  [J                0 ] [lambda+ ] = - [c   ]
// where W is the Lagrangian's Hessian at (z, lambda) (CollocationNlp's, obj_factor 1), J the defects'
// Jacobian, c the defects, grad the objective's gradient (plus whatever the caller adds, a barrier's),
// with the fixed variables held (dz = 0 there: the start, the goal and a fixed final time). The new defect multipliers come from the interior rows'
// stationarity, solved after the step, mapped from the integral form back to the differential one.
//
// Condensing interval k (N points, tau = h / 2, phase duration T): the defects D X = tau T F, multiplied
// by A = inv(D without its first column), become X_j = X_0 + tau T sum_l A_jl f_l (integral form; A's
// last row is the Radau weights). Linearised, rows j = 1..N-1 give the interior states through
// M = I - tau T (A (x) I) blockdiag(df/dx) as affine functions of xi = (dX_0, dT, dU_0..dU_{N-1}); row N
// gives the end state, the stage's dynamics. The stage's state is (dX, dT), its input the interval's
// rotor accelerations; its Hessian is the nodes' blocks pulled back through that map. M is solved group
// by group of states (rotor speeds, body rates, attitude, velocity, position for this model): in that
// order df/dx is block lower triangular, so only the groups' own blocks are factored.
//
// Phases: the stage state is (dX, dT_p) in one phase and (dX, dT_p, dS_p) in more, S_p = T_0 + .. +
// T_{p-1} the time elapsed before phase p (so the total time is S + T at the end). The last interval
// of a phase takes the next phase's duration as one more input and passes S + T on; the variables held
// (lower = upper: the start, the goal, a waypoint's position, a fixed duration) are equality rows of
// the stage whose state they are, and S_0 = 0 one of the first stage's.

#include <Eigen/LU>

#include <array>
#include <memory>
#include <vector>

#include "collocation_nlp.hpp"
#include "quadjoule/ocp/riccati.hpp"

namespace quadjoule::detail {

struct NewtonPoint {
  std::vector<double> z;       ///< the NLP's variables
  std::vector<double> lambda;  ///< defect multipliers (the Hessian's), rows as in RowMap
  std::vector<double> sigma;   ///< diagonal added to the Hessian, per variable (a barrier's)
  std::vector<double> grad;    ///< right-hand side gradient, per variable
  std::vector<double> c;       ///< defects, rows as in RowMap
  double obj_factor = 1.0;     ///< the objective's weight in the Hessian (its scaling)
  /// Added to collocation points' Hessian blocks (empty: nothing): where path rows have been eliminated
  /// through their slacks, J' Sigma_s J and the rows' own curvature. A row touches a few of its point's
  /// variables (the speed bound three, an obstacle three), so the terms are kept as entries, point by
  /// point: those of point p are extra_hessian[extra_begin[p], extra_begin[p + 1]).
  struct HessianEntry {
    int row = 0, col = 0;  ///< within the point's block [0, kOcpVars)
    double value = 0.0;
  };
  std::vector<HessianEntry> extra_hessian;
  std::vector<int> extra_begin;  ///< collocation_points + 1 offsets into extra_hessian (empty: none)
  /// The total-time row of more than one phase, eliminated through its slack: sigma (sum dT_p)^2 / 2 on
  /// the step's Hessian (its gradient the caller's, on the durations).
  double total_time_sigma = 0.0;
  /// ... or held: sum dT_p = -c[total-time row] (c then holds the row's residual against its value), its
  /// new multiplier in lambda+.
  bool total_time_held = false;
};

/// The staged QP of the step (one stage per interval) and, after solving it, the step dz in the NLP's
/// variables.
class StagedNewton {
 public:
  /// `threads`: the intervals' condensing and the step's recovery are spread over that many threads
  /// (OpenMP; each interval's arithmetic is the same on any thread, so the step is bit-identical to one
  /// thread's). The Riccati recursion between them is sequential.
  StagedNewton(const OcpModel& model, const ProblemBounds& bounds, const Layout& layout, int threads = 1);
  ~StagedNewton();
  /// Builds the staged QP at `point` (condensing every interval).
  void condense(const NewtonPoint& point);
  /// The same after only `point.sigma` changed since condense() (an inertia correction's delta): the
  /// intervals' maps and dynamics are kept, their Hessians and the vectors rebuilt.
  void recondense_sigma(const NewtonPoint& point);
  /// The same after only `point.grad` and `point.c` changed since the last solve (a second-order
  /// correction): the vectors rebuilt from those two alone (the point's other fields are not read), and
  /// the next solve() reuses that solve's factors.
  void recondense_vectors(const NewtonPoint& point);
  /// Factors it without solving: the step matrix's status and inertia (an inertia correction's test);
  /// the next solve() reuses the factors.
  ocp::RiccatiInfo factor();
  /// Solves it and writes dz (size layout.variables()) and, when not null, the new defect multipliers
  /// lambda+ (rows as in RowMap: the differential form's, recovered from the integral rows').
  ocp::RiccatiInfo solve(std::vector<double>& dz, std::vector<double>* lambda_plus = nullptr);
  [[nodiscard]] const ocp::StagedQp& qp() const { return qp_; }

 private:
  struct IntervalMap {  // node variables as affine functions of xi = (dX_0, dT, dU), and what the vectors and multipliers need
    Eigen::MatrixXd interior;  ///< Y_xi: 16 (N-1) x (17 + 4N)
    Eigen::VectorXd interior0; ///< Y0
    /// df/dx at the interior nodes 1..N-1 (index l - 1): M's blocks between groups of states are
    /// delta_jl I - tau T A_{j-1,l} Fx_l restricted to the groups, and the end state's dependence on the
    /// interior states is tau T A_{N-1,l} Fx_l; both are applied from these, never stored (survey_20:
    /// 4.7 MB of blocks).
    std::vector<Eigen::Matrix<double, kOcpStates, kOcpStates>> Fx;
    double tauT = 0.0;  ///< tau T: the interval's half width times its phase's duration [s]
    std::vector<Eigen::PartialPivLU<Eigen::MatrixXd>> lu;  ///< M's diagonal blocks' factors (where a group depends on itself)
    Eigen::MatrixXd A;         ///< the integral form's matrix, N x N (computed once, with the layout)
    /// Nodes 0..N-1: the node's Hessian over (z, dT), without sigma, symmetric: its lower triangle packed
    /// column by column (231 of 441 entries; the full blocks were 8.8 MB of survey_20's 105 MB peak).
    using PackedHessian = std::array<double, (kOcpVars + 1) * (kOcpVars + 2) / 2>;
    std::vector<PackedHessian> H0;
    /// ... and sigma on its diagonal (0 for dT): the Hessian with it is H0 + diag(sn), never formed.
    std::vector<Eigen::Matrix<double, kOcpVars + 1, 1>> sn;
    std::vector<Eigen::Matrix<double, kOcpVars + 1, 1>> gn;  ///< nodes 0..N-1: the gradient over (z, dT)
  };
  struct Workspace;  ///< a thread's scratch (staged_newton.cpp)
  /// Y_xi (resized) from M Y = rhs, group by group of states in dependency order (M is block lower
  /// triangular that way), on the blocks linearize_interval left in the workspace and the kept factors.
  void interior_solve(const IntervalMap& map, int n, const Eigen::MatrixXd& rhs, Eigen::MatrixXd& Y, Workspace& w) const;
  /// The same for one right-hand side, M's off-diagonal blocks applied from the kept Fx.
  void interior_solve(const IntervalMap& map, int n, const Eigen::VectorXd& rhs, Eigen::VectorXd& Y, Workspace& w) const;
  /// pi from M' pi = b, group by group of states (M block lower triangular in their order).
  void interior_multipliers(const IntervalMap& map, int n, const Eigen::VectorXd& b, Eigen::VectorXd& pi, Workspace& w) const;
  void interval_multipliers(int k, const Eigen::VectorXd& xi, const Eigen::VectorXd& Y, std::vector<double>& lambda_plus, Workspace& w);
  /// `body(k, workspace)` for every interval k, on the step's threads.
  template <typename Body>
  void for_each_interval(const Body& body);
  /// Interval k's map, dynamics and node Hessians at `point` (the matrices that do not depend on sigma).
  void linearize_interval(int k, const NewtonPoint& point, Workspace& w);
  /// Interval k's part of assemble_cost and assemble_vectors, and of the step's recovery in solve().
  void interval_cost(int k, const NewtonPoint& point, Workspace& w);
  void interval_vectors(int k, const NewtonPoint& point, Workspace& w);
  void interval_step(int k, std::vector<double>& dz, std::vector<double>* lambda_plus, Workspace& w);
  /// The stages' Hessians (Q, S, R) and the terminal's, from the node Hessians and `point.sigma`.
  void assemble_cost(const NewtonPoint& point);
  /// The stages' vectors (q, r, b, the terminal's e) from `point.grad` and `point.c`.
  void assemble_vectors(const NewtonPoint& point);
  /// Y's rows of each group of states for an interval of n points (computed with the layout).
  [[nodiscard]] const std::vector<std::vector<int>>& rows_of_groups(int n) const;

  /// Stage k's equality rows: the held components of its state (0..15: X, 16: the duration; at k = 0
  /// in more than one phase, 17: S).
  [[nodiscard]] std::vector<int> held_rows(int k) const;
  /// The held states (0..15) of state point `point`.
  [[nodiscard]] std::vector<int> held_states(int point) const;

  const OcpModel& model_;
  const Layout& layout_;
  RowMap rows_;
  int nxs_ = kOcpStates + 1;        ///< the stage state's size: 17 in one phase, 18 in more
  std::vector<bool> held_;          ///< per NLP variable: lower = upper (the step holds it)
  std::vector<bool> phase_start_;   ///< per interval: the first of its phase
  std::vector<bool> phase_end_;     ///< per interval: the last of its phase, another after it
  bool total_time_held_ = false;    ///< the last condense held the total-time row (its mu last at the end)
  /// The states in groups that depend only on themselves and on earlier groups (the strongly connected
  /// components of df/dx's pattern, in dependency order): M is block lower triangular in this order.
  std::vector<std::vector<int>> state_groups_;
  std::vector<std::vector<bool>> group_depends_;  ///< [g][h]: a state of g depends on one of h (h <= g)
  ocp::StagedQp qp_;
  std::vector<IntervalMap> maps_;
  /// A row counts as met by a stage's inputs above 1e-9 of the largest pivot: near the goal the position
  /// rows reach the inputs of short intervals only through pivots of 1e-8 and less, and passing those
  /// back (the library's 1e-7) left the position multipliers 1e-4 off (docs/solver.md).
  ocp::RiccatiSolver solver_{1e-9};
  ocp::StagedSolution solution_;
  bool factored_ = false;  ///< the solver holds the factors of qp_'s matrices (only vectors changed since)
  std::vector<std::vector<std::vector<int>>> group_rows_;  ///< rows_of_groups(n), by n
  std::vector<std::vector<int>> held_rows_;  ///< held_rows(k), by k (the layout and its bounds are fixed)
  /// Scratch reused across intervals and calls, so that a step allocates nothing once its sizes have
  /// settled (staged_newton.cpp).
  std::vector<std::unique_ptr<Workspace>> ws_;  ///< one scratch per thread
};

}  // namespace quadjoule::detail
