#pragma once
// Private: the LPV-MPC attitude loop.
//
// Model (docs/controller.md, LPV-MPC attitude model), states x = [phi, phi', theta, theta', psi, psi'],
// inputs u = [U2, U3, U4]:
//   continuous A(phi', theta', Or) as there, B = rows 1, 3, 5 of T(phi, theta) diag(1/Ix, 1/Iy, 1/Iz)
//   (or diag(1/I) with scheduling off), discretised exactly by zero-order hold (series of exp([A B; 0 0] Ts)).
// Input parametrisation: u_k = u_ff,k + w_k, w_k = w_{-1} + sum_{i<=k} dw_i (the plan's moments as
// feed-forward, the MPC choosing increments of the correction; u_ff = 0 without feed-forward), and an
// affine term c_k that makes the model exact along the plan: x_{k+1} = Ad x_k + Bd u_k + c_k.
// Cost: 1/2 sum_{k=1}^{N-1} e_k' Q e_k + 1/2 e_N' S e_N + 1/2 sum_{k=0}^{N-1} dw_k' R dw_k, e = angles - ref.
// Condensed: y = y_free + Theta dw, Theta block (k, i) = C (sum_{l=0}^{k-1-i} Ad^l) Bd for i < k (Toeplitz),
//   H = Theta' Qbar Theta + Rbar,  f = Theta' Qbar (y_free - r), both formed block by block in O(N^2)
//   from the Toeplitz blocks (Theta itself is never built).
// Constraints: O_min^2 <= (mixer inverse)_i (U1, u_k) <= O_max^2 for each rotor i and step k (U1 held),
// optional |dw| <= du_max, and the rotors' reach in one step (rotor_accel_limit): with the lag inverted and
// the acceleration limited to alpha_max, a rotor moves at most delta = alpha_max tau (1 - exp(-Ts/tau)) per
// step, so step 0 keeps (mixer inverse)_i (U1, u_0) within [(O_i - delta - o_i)^2, (O_i + delta - o_i)^2]
// (O_i measured, o_i the plan's own change over the step, which the lag inversion adds), relaxed so that
// holding the moments stays feasible, and each later step keeps m_i . (u_k - u_{k-1}) within
// [(O_i - delta)^2 - O_i^2, (O_i + delta)^2 - O_i^2]. All matrices are allocated once in the constructor.

#include <Eigen/Core>

#include "quadjoule/control/controller.hpp"
#include "quadjoule/control/qp.hpp"

namespace quadjoule {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat63 = Eigen::Matrix<double, 6, 3>;

class LpvMpc {
 public:
  LpvMpc(const Params& params, const ControllerSettings& settings);

  /// Inputs of one solve; the controller fills these in place.
  Vec6 x0 = Vec6::Zero();
  double thrust = 0.0;                ///< U1 held over the horizon [N]
  Eigen::Matrix<double, 3, Eigen::Dynamic> ref;      ///< angle references for k = 1..N (column k-1)
  Eigen::Matrix<double, 3, Eigen::Dynamic> u_ff;     ///< feed-forward moments for k = 0..N-1
  Eigen::Matrix<double, 6, Eigen::Dynamic> offset;   ///< c_k, k = 0..N-1
  Vec3 w_prev = Vec3::Zero();
  Vec4 rotor_speed = Vec4::Zero();    ///< measured [rad/s] (for the rotor-reach rows)
  Vec4 rotor_offset = Vec4::Zero();   ///< the plan's rotor-speed change over this step [rad/s]

  /// Solves; on success w_prev becomes the new correction w_0. Returns the QP's info.
  QpInfo solve();
  [[nodiscard]] Vec3 moments() const { return u_ff.col(0) + w_prev; }
  /// Discrete model at the last solve.
  [[nodiscard]] const Mat6& Ad() const { return Ad_; }
  [[nodiscard]] const Mat63& Bd() const { return Bd_; }
  /// Builds Ad, Bd for a scheduling point (also used to form the plan offsets).
  void discretise(double phi_rate, double theta_rate, double Or, double phi, double theta);
  [[nodiscard]] int horizon() const { return N_; }
  [[nodiscard]] double last_qp_seconds() const { return qp_seconds_; }
  /// Condensed QP of the last solve (for tests).
  [[nodiscard]] const Eigen::MatrixXd& hessian() const { return H_; }
  [[nodiscard]] const Eigen::VectorXd& gradient() const { return f_; }
  [[nodiscard]] const Eigen::VectorXd& increments() const { return dw_; }

 private:
  /// The condensed QP's H and f over the horizon (S_, QS_, yfree_ as scratch).
  void condense();
  /// The rotor-speed bounds (and du_max, and the rotors' reach in one step) as rows of Aqp_ x <= bqp_.
  void rotor_constraints();
  Params params_;
  ControllerSettings s_;
  int N_;
  int rows_;
  double reach_ = 0.0;  ///< delta, rotor-speed reach per step [rad/s]; 0: no reach rows
  Mat6 Ad_;
  Mat63 Bd_;
  Eigen::MatrixXd H_, Aqp_;
  Eigen::VectorXd f_, yfree_, qbar_, bqp_, dw_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> S_;   ///< C (sum Ad^l) Bd, blocks of 3 columns
  Eigen::Matrix<double, 3, Eigen::Dynamic> QS_;  ///< Q S_m
  DenseQpSolver qp_;
  double qp_seconds_ = 0.0;
};

}  // namespace quadjoule
