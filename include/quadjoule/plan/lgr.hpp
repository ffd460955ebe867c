#pragma once
// Legendre-Gauss-Radau (LGR) points, quadrature weights and differentiation matrix on [-1, 1].
//
// The N LGR points are tau_1 = -1 and the N-1 roots of (P_{N-1} + P_N)(tau)/(1 + tau); the quadrature
// sum_i w_i g(tau_i) is exact for polynomials of degree <= 2N - 2, with w_1 = 2/N^2 and
// w_i = (1 - tau_i) / (N P_{N-1}(tau_i))^2. The state is a polynomial of degree N through the N points
// plus the non-collocated end tau_{N+1} = +1; D (N x (N+1)) maps its N+1 values to its derivative at
// the N collocation points: D_ij = l_j'(tau_i), with l_j the Lagrange basis on the N+1 support points.

#include <Eigen/Core>

namespace quadjoule {

struct LgrRule {
  Eigen::VectorXd points;        ///< N collocation points, points(0) = -1
  Eigen::VectorXd weights;       ///< N quadrature weights (sum 2)
  Eigen::VectorXd support;       ///< N + 1 support points: the collocation points and +1
  Eigen::VectorXd bary;          ///< barycentric weights of the support points
  Eigen::MatrixXd D;             ///< N x (N + 1) differentiation matrix
};

/// The rule with N >= 1 collocation points; accurate to ~1e-15 for N up to 40.
LgrRule lgr_rule(int n);

/// Legendre polynomial P_n(x) (three-term recurrence).
double legendre(int n, double x);

/// Barycentric weights of arbitrary distinct points.
Eigen::VectorXd barycentric_weights(const Eigen::VectorXd& points);
/// Row vector of Lagrange basis values at x for the given points and barycentric weights.
Eigen::RowVectorXd lagrange_row(const Eigen::VectorXd& points, const Eigen::VectorXd& bary, double x);
/// Row vector of Lagrange basis derivatives at x.
Eigen::RowVectorXd lagrange_derivative_row(const Eigen::VectorXd& points, const Eigen::VectorXd& bary, double x);

}  // namespace quadjoule
