// random_missions: writes seeded random mission files (docs/mission.md) for checking the two planner
// backends against each other beyond the fixed sets in bench/missions and bench/missions_more:
//
//   build/bench/random_missions --seed 1 --count 50 --out /tmp/random_missions
//   build/bench/bench_missions --dir /tmp/random_missions --solver both
//
// Each mission draws a goal 10-150 m away (2-30 m up), 0-3 waypoints beside the straight route, 0-3
// vertical cylinders near a leg (kept at least 3 m beyond their radius from every named point), a steady
// wind of up to 5 m/s on four missions in ten and a speed bound of 6-12 m/s on three in ten. The
// draws use only the 64-bit Mersenne Twister's raw output, so a seed gives the same files everywhere.
#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Draw {
  std::mt19937_64 rng;
  /// Uniform in [a, b), from the top 53 bits of one draw.
  double uniform(double a, double b) { return a + (b - a) * static_cast<double>(rng() >> 11) * 0x1.0p-53; }
  int integer(int a, int b) { return a + static_cast<int>(uniform(0.0, 1.0) * (b - a + 1)); }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
};

struct Point {
  double x = 0.0, y = 0.0, z = 0.0;
};

struct Cylinder {
  double x = 0.0, y = 0.0, radius = 0.0;
};

/// A cylinder near the leg a -> b (within 2 m of it, in its middle 60 %), or none where it would come
/// within radius + 3 m of a named point (horizontally).
bool place_cylinder(Draw& d, const Point& a, const Point& b, const std::vector<Point>& named, Cylinder& c) {
  const double s = d.uniform(0.2, 0.8), dx = b.x - a.x, dy = b.y - a.y, len = std::hypot(dx, dy);
  if (len < 8.0) return false;
  const double off = d.uniform(-2.0, 2.0);
  c = {a.x + s * dx - off * dy / len, a.y + s * dy + off * dx / len, d.uniform(1.0, 2.5)};
  for (const Point& p : named)
    if (std::hypot(p.x - c.x, p.y - c.y) < c.radius + 3.0) return false;
  return true;
}

std::string mission_yaml(Draw& d, int index, unsigned long long seed) {
  const Point start{0.0, 0.0, 2.0};
  const double distance = d.uniform(10.0, 150.0), heading = d.uniform(-kPi, kPi);
  const Point goal{distance * std::cos(heading), distance * std::sin(heading), d.uniform(2.0, 30.0)};
  std::vector<Point> route{start};
  const int waypoints = d.integer(0, 3);
  for (int k = 1; k <= waypoints; ++k) {
    const double s = static_cast<double>(k) / (waypoints + 1), off = d.uniform(-15.0, 15.0);
    route.push_back({start.x + s * (goal.x - start.x) - off * std::sin(heading), start.y + s * (goal.y - start.y) + off * std::cos(heading),
                     d.uniform(2.0, 30.0)});
  }
  route.push_back(goal);
  std::vector<Cylinder> cylinders;
  const int wanted = d.integer(0, 3);
  for (int k = 0; k < wanted; ++k) {
    const int leg = d.integer(0, static_cast<int>(route.size()) - 2);
    Cylinder c;
    if (place_cylinder(d, route[leg], route[leg + 1], route, c)) cylinders.push_back(c);
  }
  std::string y = fmt::format("# Random mission {} of seed {} (bench/random_missions.cpp): {} waypoints, {} cylinders.\n", index, seed,
                              waypoints, cylinders.size());
  y += fmt::format("start: [{:.2f}, {:.2f}, {:.2f}]\ngoal: [{:.2f}, {:.2f}, {:.2f}]\nz_min: 0.5\ntf_max: 300\n", start.x, start.y, start.z,
                   goal.x, goal.y, goal.z);
  if (waypoints > 0) {
    y += "waypoints:\n";
    for (int k = 1; k <= waypoints; ++k) y += fmt::format("  - [{:.2f}, {:.2f}, {:.2f}]\n", route[k].x, route[k].y, route[k].z);
  }
  if (!cylinders.empty()) {
    y += "cylinders:\n";
    for (const Cylinder& c : cylinders) y += fmt::format("  - {{center: [{:.2f}, {:.2f}], radius: {:.2f}}}\n", c.x, c.y, c.radius);
  }
  if (d.chance(0.4)) {
    const double speed = d.uniform(1.0, 5.0), from = d.uniform(-kPi, kPi);
    y += fmt::format("wind: [{:.2f}, {:.2f}, 0]\n", speed * std::cos(from), speed * std::sin(from));
  }
  if (d.chance(0.3)) y += fmt::format("bounds:\n  speed_max: {:.1f}\n", d.uniform(6.0, 12.0));
  return y;
}

void usage(std::ostream& os) {
  os << "random_missions --out DIR [--seed S] [--count N]\n"
        "Writes N (default 50) seeded random missions, DIR/random_SSS_NNN.yaml, for\n"
        "bench_missions --dir DIR --solver both. Seed S (default 1). Exit codes: 0 ok, 2 bad input.\n";
}

}  // namespace

int main(int argc, char** argv) {
  std::string out;
  unsigned long long seed = 1;
  int count = 50;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--help" || a == "-h") {
      usage(std::cout);
      return 0;
    }
    if (a == "--out" && has_value) {
      out = argv[++i];
    } else if ((a == "--seed" || a == "--count") && has_value) {
      const std::string v = argv[++i];
      unsigned long long n = 0;
      const auto [end, err] = std::from_chars(v.data(), v.data() + v.size(), n);
      if (err != std::errc() || end != v.data() + v.size()) {
        std::cerr << "random_missions: " << a << ": '" << v << "' is not a whole number\n";
        return 2;
      }
      if (a == "--seed") {
        seed = n;
      } else {
        count = n > 10000 ? 10001 : static_cast<int>(n);
      }
    } else {
      std::cerr << "random_missions: unknown or incomplete argument '" << a << "'\n";
      usage(std::cerr);
      return 2;
    }
  }
  if (out.empty() || count < 1 || count > 10000) {
    std::cerr << "random_missions: --out DIR is required and --count must be 1-10000\n";
    return 2;
  }
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) {
    std::cerr << "random_missions: --out " << out << ": cannot create the directory (" << ec.message() << ")\n";
    return 2;
  }
  Draw d{std::mt19937_64(seed)};
  for (int k = 0; k < count; ++k) {
    const std::filesystem::path file = std::filesystem::path(out) / fmt::format("random_{:03d}_{:03d}.yaml", seed, k);
    const std::filesystem::path tmp = file.string() + ".tmp";
    {
      std::ofstream f(tmp);
      f << mission_yaml(d, k, seed);
      if (!f) {
        std::cerr << "random_missions: cannot write " << tmp.string() << "\n";
        return 2;
      }
    }
    std::filesystem::rename(tmp, file, ec);
    if (ec) {
      std::cerr << "random_missions: cannot rename " << tmp.string() << " to " << file.string() << " (" << ec.message() << ")\n";
      return 2;
    }
  }
  std::cout << fmt::format("wrote {} missions to {}\n", count, out);
  return 0;
}
