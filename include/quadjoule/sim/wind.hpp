#pragma once
// Wind acting on the plant (docs/robustness.md): steady wind + Dryden turbulence (MIL-HDBK-1797
// low-altitude form, seeded) + a discrete 1-cosine gust. It moves the air; the force on the vehicle is the
// plant's aerodynamic drag in that air (Params::aero, model/aero.hpp).
// Dryden, with airspeed V and length scales L (h: altitude in ft, clamped to >= 10 ft):
//   sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
//   L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 [ft],
//   H_u(s) = sigma_u sqrt(2 L_u/(pi V)) / (1 + L_u s/V),
//   H_v(s) = sigma_v sqrt(L_v/(pi V)) (1 + sqrt(3) L_v s/V) / (1 + L_v s/V)^2, H_w likewise,
// driven by unit white noise; u along the mean wind (x without one), v horizontal across it, w vertical.
// W20 (wind speed at 20 ft): light 15 kt, moderate 30 kt, severe 45 kt.

#include <random>
#include <string>

#include "quadjoule/model/plant.hpp"

namespace quadjoule {

enum class Turbulence { None, Light, Moderate, Severe };
Turbulence parse_turbulence(const std::string& name);  ///< none|light|moderate|severe; InputError otherwise
const char* to_string(Turbulence t);

struct WindSettings {
  Vec3 steady = Vec3::Zero();          ///< mean wind [m/s], inertial
  Turbulence turbulence = Turbulence::None;
  double gust_amplitude = 0.0;         ///< peak 1-cosine gust speed [m/s]
  Vec3 gust_direction = Vec3::UnitX(); ///< unit vector
  double gust_start = 1.0;             ///< s
  double gust_length = 0.5;            ///< s to the peak (the gust lasts twice this)
  unsigned long seed = 1;
};

class Wind {
 public:
  /// `background`: a steady wind that blows beside s.steady and is not part of step()'s result (the wind
  /// the plan was made in, FlightVehicle); the turbulence's axes follow the mean of both.
  explicit Wind(const WindSettings& s, const Vec3& background = Vec3::Zero());
  /// Advances the turbulence filters by dt at altitude z [m] and airspeed V [m/s]; returns the wind [m/s].
  Vec3 step(double t, double dt, double altitude, double airspeed);
  [[nodiscard]] const WindSettings& settings() const { return s_; }

 private:
  WindSettings s_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> n01_{0.0, 1.0};
  double u_ = 0.0, v1_ = 0.0, v2_ = 0.0, w1_ = 0.0, w2_ = 0.0;  ///< filter states
  Vec3 along_ = Vec3::UnitX(), across_ = Vec3::UnitY();
};

}  // namespace quadjoule
