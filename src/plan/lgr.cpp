#include "quadjoule/plan/lgr.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace quadjoule {

double legendre(int n, double x) {
  if (n == 0) return 1.0;
  double p0 = 1.0, p1 = x;
  for (int k = 2; k <= n; ++k) {
    const double p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
    p0 = p1;
    p1 = p2;
  }
  return p1;
}

namespace {
// P_n and its derivative together.
void legendre_and_derivative(int n, double x, double& p, double& dp) {
  double p0 = 1.0, p1 = x, d0 = 0.0, d1 = 1.0;
  if (n == 0) {
    p = 1.0;
    dp = 0.0;
    return;
  }
  for (int k = 2; k <= n; ++k) {
    const double p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
    const double d2 = d0 + (2.0 * k - 1.0) * p1;  // P'_k = P'_{k-2} + (2k - 1) P_{k-1}
    p0 = p1;
    p1 = p2;
    d0 = d1;
    d1 = d2;
  }
  p = p1;
  dp = d1;
}
}  // namespace

LgrRule lgr_rule(int n) {
  if (n < 1) throw std::invalid_argument("lgr_rule: need at least one point");
  LgrRule r;
  r.points.resize(n);
  r.points(0) = -1.0;
  // Interior roots of q(x) = P_{n-1}(x) + P_n(x), by Newton from Chebyshev-Gauss-Radau guesses
  // x_k = -cos(2 pi k / (2 n - 1)), which interlace the true roots closely.
  for (int k = 1; k < n; ++k) {
    double x = -std::cos(2.0 * std::numbers::pi * k / (2.0 * n - 1.0));
    for (int it = 0; it < 100; ++it) {
      double pa, da, pb, db;
      legendre_and_derivative(n - 1, x, pa, da);
      legendre_and_derivative(n, x, pb, db);
      // Deflate the known root at -1: Newton on q(x) / (1 + x).
      const double q = pa + pb, dq = da + db;
      const double step = q / (dq - q / (1.0 + x));
      x -= step;
      if (std::abs(step) < 1e-16) break;
    }
    r.points(k) = x;
  }
  r.weights.resize(n);
  const double nn = static_cast<double>(n) * n;
  r.weights(0) = 2.0 / nn;
  for (int k = 1; k < n; ++k) {
    const double p = legendre(n - 1, r.points(k));
    r.weights(k) = (1.0 - r.points(k)) / (nn * p * p);
  }
  r.support.resize(n + 1);
  r.support.head(n) = r.points;
  r.support(n) = 1.0;
  r.bary = barycentric_weights(r.support);
  r.D.resize(n, n + 1);
  for (int i = 0; i < n; ++i) r.D.row(i) = lagrange_derivative_row(r.support, r.bary, r.support(i));
  return r;
}

Eigen::VectorXd barycentric_weights(const Eigen::VectorXd& points) {
  const Eigen::Index m = points.size();
  Eigen::VectorXd w(m);
  for (Eigen::Index j = 0; j < m; ++j) {
    double prod = 1.0;
    for (Eigen::Index k = 0; k < m; ++k)
      if (k != j) prod *= (points(j) - points(k));
    w(j) = 1.0 / prod;
  }
  return w;
}

Eigen::RowVectorXd lagrange_row(const Eigen::VectorXd& points, const Eigen::VectorXd& bary, double x) {
  const Eigen::Index m = points.size();
  Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(m);
  for (Eigen::Index j = 0; j < m; ++j)
    if (x == points(j)) {
      row(j) = 1.0;
      return row;
    }
  double denom = 0.0;
  for (Eigen::Index j = 0; j < m; ++j) {
    row(j) = bary(j) / (x - points(j));
    denom += row(j);
  }
  return row / denom;
}

Eigen::RowVectorXd lagrange_derivative_row(const Eigen::VectorXd& points, const Eigen::VectorXd& bary, double x) {
  const Eigen::Index m = points.size();
  Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(m);
  Eigen::Index at = -1;
  for (Eigen::Index j = 0; j < m; ++j)
    if (x == points(j)) at = j;
  if (at >= 0) {
    // At a support point: D_ij = (w_j / w_i) / (x_i - x_j), D_ii = -sum_{j != i} D_ij.
    double diag = 0.0;
    for (Eigen::Index j = 0; j < m; ++j) {
      if (j == at) continue;
      row(j) = (bary(j) / bary(at)) / (points(at) - points(j));
      diag -= row(j);
    }
    row(at) = diag;
    return row;
  }
  // Elsewhere: l_j'(x) = l_j(x) (sum_k c_k/(x - x_k) ... ) via the quotient rule on the barycentric form.
  const Eigen::RowVectorXd l = lagrange_row(points, bary, x);
  double s = 0.0;  // sum_k b_k / (x - x_k)^2 / sum_k b_k / (x - x_k)
  double num = 0.0, den = 0.0;
  for (Eigen::Index k = 0; k < m; ++k) {
    const double d = x - points(k);
    num += bary(k) / (d * d);
    den += bary(k) / d;
  }
  s = num / den;
  for (Eigen::Index j = 0; j < m; ++j) row(j) = l(j) * (s - 1.0 / (x - points(j)));
  return row;
}

}  // namespace quadjoule
