#include "quadjoule/sim/wind.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

#include "quadjoule/io/error.hpp"

namespace quadjoule {

Turbulence parse_turbulence(const std::string& name) {
  if (name == "none") return Turbulence::None;
  if (name == "light") return Turbulence::Light;
  if (name == "moderate") return Turbulence::Moderate;
  if (name == "severe") return Turbulence::Severe;
  throw InputError(fmt::format("--turbulence: '{}' is not one of none, light, moderate, severe", name));
}

const char* to_string(Turbulence t) {
  switch (t) {
    case Turbulence::None: return "none";
    case Turbulence::Light: return "light";
    case Turbulence::Moderate: return "moderate";
    case Turbulence::Severe: return "severe";
  }
  return "none";
}

Wind::Wind(const WindSettings& s, const Vec3& background) : s_(s), rng_(s.seed) {
  const Vec3 mean = s.steady + background;
  const Vec3 horizontal(mean.x(), mean.y(), 0.0);
  if (horizontal.norm() > 1e-9) along_ = horizontal.normalized();
  across_ = Vec3::UnitZ().cross(along_);
}

Vec3 Wind::step(double t, double dt, double altitude, double airspeed) {
  Vec3 wind = s_.steady;
  if (s_.turbulence != Turbulence::None) {
    constexpr double knot = 0.514444, foot = 0.3048;
    const double w20 = (s_.turbulence == Turbulence::Light ? 15.0 : s_.turbulence == Turbulence::Moderate ? 30.0 : 45.0) * knot;
    const double h = std::max(10.0, altitude / foot);  // ft
    const double k = 0.177 + 0.000823 * h;
    const double sigma_w = 0.1 * w20, sigma_uv = sigma_w / std::pow(k, 0.4);
    const double Lw = h * foot, Luv = h / std::pow(k, 1.2) * foot;  // m
    const double V = std::max(1.0, airspeed);
    const double Tu = Luv / V, Tw = Lw / V;
    const double sq_dt = std::sqrt(dt);
    // White noise whose one-sided spectrum in omega is 1 (Dryden's convention) has intensity pi: sampled every
    // dt it is N(0, pi/dt). Euler is exact enough with T >> dt.
    const double scale = std::sqrt(std::numbers::pi) / sq_dt;
    const double nu = n01_(rng_) * scale, nv = n01_(rng_) * scale, nw = n01_(rng_) * scale;
    // The filter states are kept as sqrt(T) times those of H(s) (x' = (sqrt(T) n - x)/T), so that their
    // variance does not depend on V: the output is sigma sqrt(2/pi) x (u) or sigma / sqrt(pi) (x2 + sqrt3
    // (x1 - x2)) (v, w), the same as H(s) at a constant V. With the states of H(s) itself, a drop in V
    // (a vehicle carried along by a gust) multiplied the gust by sqrt(V_before / V) at once and then held it
    // for L/V: gusts of 3-4 sigma that pushed a recovering vehicle downwind for tens of seconds
    // (docs/robustness.md, "Alternatives we measured").
    const double ru = std::sqrt(Tu), rw = std::sqrt(Tw);
    u_ += dt * (ru * nu - u_) / Tu;
    v1_ += dt * (ru * nv - v1_) / Tu;
    v2_ += dt * (v1_ - v2_) / Tu;
    w1_ += dt * (rw * nw - w1_) / Tw;
    w2_ += dt * (w1_ - w2_) / Tw;
    // Filter outputs: first order 1/(1 + T s) scaled; second order (1 + sqrt3 T s)/(1 + T s)^2 scaled, whose
    // derivative term is T y2' = y1 - y2.
    const double su = sigma_uv * std::sqrt(2.0 / std::numbers::pi) * u_;
    const double sv = sigma_uv / std::sqrt(std::numbers::pi) * (v2_ + std::sqrt(3.0) * (v1_ - v2_));
    const double sw = sigma_w / std::sqrt(std::numbers::pi) * (w2_ + std::sqrt(3.0) * (w1_ - w2_));
    wind += su * along_ + sv * across_ + sw * Vec3::UnitZ();
  }
  if (s_.gust_amplitude != 0.0 && t >= s_.gust_start && t <= s_.gust_start + 2.0 * s_.gust_length) {
    const double x = (t - s_.gust_start) / s_.gust_length;
    wind += 0.5 * s_.gust_amplitude * (1.0 - std::cos(std::numbers::pi * x)) * s_.gust_direction.normalized();
  }
  return wind;
}


}  // namespace quadjoule
