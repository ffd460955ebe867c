// Mission files (docs/mission.md): every key optional, unknown keys rejected, values checked.
#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/qgc_plan.hpp"
#include "quadjoule/plan/mission.hpp"
#include "yaml_util.hpp"

namespace quadjoule {

using yamlio::MapReader;

namespace {

Vec3 to_vec3(const std::vector<double>& v) { return Vec3(v[0], v[1], v[2]); }

bool read_vec3(MapReader& m, const std::string& key, Vec3& out) {
  std::vector<double> v;
  if (!m.numbers(key, v, 3)) return false;
  out = to_vec3(v);
  return true;
}

// A list of points [[x, y, z], ...] under `key` (at most kMaxWaypoints).
void read_points(MapReader& r, const std::string& key, std::vector<Vec3>& out) {
  auto seq = r.sequence(key);
  if (!seq) return;
  if (seq->size() > kMaxWaypoints)
    r.fail(key, fmt::format("{} given; at most {} (each waypoint is a phase of the optimal-control problem)", seq->size(), kMaxWaypoints));
  out.clear();
  for (std::size_t i = 0; i < seq->size(); ++i) {
    const YAML::Node n = (*seq)[i];
    if (!n.IsSequence() || n.size() != 3)
      throw InputError(fmt::format("{}: {}[{}]: expected a list of 3 numbers", r.where(n), r.path_of(key), i));
    Vec3 w;
    for (int c = 0; c < 3; ++c) {
      double v = 0.0;
      try {
        v = n[c].as<double>();
      } catch (const YAML::Exception&) {
        throw InputError(fmt::format("{}: {}[{}]: expected a number, got '{}'", r.where(n[c]), r.path_of(key), i,
                                     n[c].IsScalar() ? input_excerpt(n[c].Scalar()) : "a non-scalar"));
      }
      if (!std::isfinite(v))
        throw InputError(fmt::format("{}: {}[{}]: value {} is not finite", r.where(n[c]), r.path_of(key), i, input_excerpt(n[c].Scalar())));
      w(c) = v;
    }
    out.push_back(w);
  }
}

/// The planner's bounds and its margin for an unknown wind (docs/mission.md).
void read_bounds(MapReader& top, Mission& m) {
  if (auto u = top.map("uncertainty")) {
    u->number("wind", m.uncertainty.wind, yamlio::in_range(0.0, 20.0));
    double clearance = 0.0;
    if (u->number("clearance", clearance, yamlio::in_range(0.0, 100.0))) {
      m.uncertainty.clearance = clearance;
      // The clearance is the margin's, and wind 0 turns the margin off: taken silently it did nothing.
      if (clearance > 0.0 && m.uncertainty.wind == 0.0)
        u->fail("clearance", fmt::format("{:g} m with wind 0: wind 0 turns the margin and its clearance off; give the wind the margin is for, or grow the obstacles themselves", clearance));
    }
    u->finish();
  }
  if (auto b = top.map("bounds")) {
    b->number("rotor_margin", m.bounds.rotor_margin, yamlio::in_range(0.0, 0.49));
    b->number("accel_fraction", m.bounds.accel_fraction, yamlio::in_range(0.01, 1.0));
    b->number("angle_max_deg", m.bounds.angle_max_deg, yamlio::in_range(1.0, 89.0));
    double rate = 0.0;
    if (b->number("rate_max", rate, yamlio::in_range(0.1, 100.0))) m.bounds.rate_max = rate;
    double floor = 0.0;
    if (b->number("rotor_speed_min", floor, yamlio::in_range(0.0, 10000.0))) m.bounds.rotor_speed_min = floor;
    double vmax = 0.0;
    if (b->number("speed_max", vmax, yamlio::in_range(0.1, 100.0))) m.bounds.speed_max = vmax;
    double yaw_dev = 0.0;
    if (b->number("yaw_deviation_deg", yaw_dev, yamlio::in_range(0.0, 180.0))) m.bounds.yaw_deviation_deg = yaw_dev;
    double reserve = 0.0;
    if (b->number("battery_reserve", reserve, yamlio::in_range(0.0, 100.0))) m.bounds.battery_reserve = reserve;
    b->finish();
  }
}

Mission read(const YAML::Node& root, const std::string& origin) {
  Mission m;
  MapReader top(root, "", origin);
  read_vec3(top, "start", m.start);
  read_vec3(top, "goal", m.goal);
  double deg = 0.0;
  if (top.number("start_yaw_deg", deg, yamlio::in_range(-360.0, 360.0))) m.start_yaw = deg * std::numbers::pi / 180.0;
  if (top.number("goal_yaw_deg", deg, yamlio::in_range(-360.0, 360.0))) m.goal_yaw = deg * std::numbers::pi / 180.0;
  read_points(top, "waypoints", m.waypoints);
  double tf = 0.0;
  if (top.number("final_time", tf, yamlio::in_range(1e-3, 3600.0))) m.final_time = tf;
  top.number("tf_min", m.tf_min, yamlio::in_range(1e-3, 3600.0));
  top.number("tf_max", m.tf_max, yamlio::in_range(1e-3, 3600.0));
  read_vec3(top, "wind", m.wind);
  if (m.wind.norm() > 30.0) top.fail("wind", fmt::format("|wind| = {:g} m/s; at most 30 m/s", m.wind.norm()));
  if (m.tf_max > 0.0 && m.tf_min >= m.tf_max) top.fail(top.has("tf_min") ? "tf_min" : "tf_max", fmt::format("tf_min {} must be below tf_max {}", m.tf_min, m.tf_max));
  top.number("z_min", m.z_min);
  std::vector<double> geo;
  if (top.numbers("origin", geo, 3)) {
    const GeoPoint p{geo[0], geo[1], geo[2]};
    try {
      check_geo_point(p, "");
    } catch (const InputError& e) {
      top.fail("origin", std::string(e.what()).substr(2));  // the text after check_geo_point's empty "where: "
    }
    m.origin = p;
  }
  if (auto g = top.map("geofence")) {
    Geofence fence;
    read_vec3(*g, "min", fence.min);
    read_vec3(*g, "max", fence.max);
    if ((fence.min.array() >= fence.max.array()).any()) g->fail("max", "every component must exceed geofence.min");
    g->finish();
    m.geofence = fence;
  }
  const auto read_list = [&](const char* key, auto&& each) {
    if (auto seq = top.sequence(key)) {
      if (seq->size() > kMaxObstacles) top.fail(key, fmt::format("{} given; at most {}", seq->size(), kMaxObstacles));
      for (std::size_t i = 0; i < seq->size(); ++i) {
        MapReader item((*seq)[i], fmt::format("{}[{}]", key, i), origin);
        each(item);
        item.finish();
      }
    }
  };
  read_list("spheres", [&](MapReader& item) {
    SphereObstacle s;
    if (!read_vec3(item, "center", s.center)) item.fail("center", "is required");
    if (!item.number("radius", s.radius, yamlio::positive())) item.fail("radius", "is required");
    m.spheres.push_back(s);
  });
  read_list("cylinders", [&](MapReader& item) {
    CylinderObstacle c;
    std::vector<double> xy;
    if (!item.numbers("center", xy, 2)) item.fail("center", "is required ([x, y])");
    c.x = xy[0];
    c.y = xy[1];
    if (!item.number("radius", c.radius, yamlio::positive())) item.fail("radius", "is required");
    m.cylinders.push_back(c);
  });
  if (auto seq = top.sequence("events")) {
    if (seq->size() > kMaxEvents) top.fail("events", fmt::format("{} given; at most {}", seq->size(), kMaxEvents));
    for (std::size_t i = 0; i < seq->size(); ++i) {
      MapReader item((*seq)[i], fmt::format("events[{}]", i), origin);
      MissionEvent e;
      e.line = (*seq)[i].Mark().line + 1;
      if (!item.number("t", e.t, yamlio::in_range(1e-3, 3600.0))) item.fail("t", "is required (s after take-off)");
      if (!m.events.empty() && !(e.t > m.events.back().t))
        item.fail("t", fmt::format("{:g} s: events must come in increasing time (the last was at {:g} s)", e.t, m.events.back().t));
      Vec3 goal;
      if (read_vec3(item, "goal", goal)) e.goal = goal;
      if (item.has("waypoints")) {
        std::vector<Vec3> w;
        read_points(item, "waypoints", w);
        e.waypoints = std::move(w);
      }
      item.finish();
      if (!e.goal && !e.waypoints) item.fail("goal", "an event needs a goal, waypoints or both");
      m.events.push_back(std::move(e));
    }
  }
  read_bounds(top, m);
  top.finish();
  return m;
}

}  // namespace

Mission load_mission(const std::string& path) {
  // Read once and told apart by its name or text: a pipe or /dev/stdin can be read only once.
  const std::string text = read_text_file(path, yamlio::kMaxYamlBytes);
  if (path.ends_with(".plan") || path.ends_with(".waypoints") || is_qgc_plan_text(text)) return parse_qgc_mission(text, path);
  return read(yamlio::load_string(text, path), path);
}
std::string point_refusal(const Mission& m, const std::string& name, const Vec3& p) {
  const std::string at = fmt::format("{} ({:g}, {:g}, {:g}) m", name, p.x(), p.y(), p.z());
  if (p.z() < m.z_min - 1e-12) return fmt::format("{} is below the altitude floor z_min = {:g} m", at, m.z_min);
  if (m.geofence && ((p.array() < m.geofence->min.array()).any() || (p.array() > m.geofence->max.array()).any()))
    return fmt::format("{} is outside the geofence", at);
  for (std::size_t s = 0; s < m.spheres.size(); ++s)
    if ((p - m.spheres[s].center).norm() <= m.spheres[s].radius) return fmt::format("{} is inside sphere obstacle {}", at, s + 1);
  for (std::size_t c = 0; c < m.cylinders.size(); ++c)
    if (std::hypot(p.x() - m.cylinders[c].x, p.y() - m.cylinders[c].y) <= m.cylinders[c].radius)
      return fmt::format("{} is inside cylinder obstacle {}", at, c + 1);
  return {};
}

std::string event_refusal(const Mission& mission) {
  for (std::size_t i = 0; i < mission.events.size(); ++i) {
    const MissionEvent& e = mission.events[i];
    if (e.goal)
      if (std::string why = point_refusal(mission, fmt::format("events[{}].goal", i), *e.goal); !why.empty()) return why;
    if (e.waypoints)
      for (std::size_t w = 0; w < e.waypoints->size(); ++w)
        if (std::string why = point_refusal(mission, fmt::format("events[{}].waypoints[{}]", i, w), (*e.waypoints)[w]); !why.empty()) return why;
  }
  return {};
}

Mission parse_mission(const std::string& text, const std::string& origin) {
  return read(yamlio::load_string(text, origin), origin);
}

}  // namespace quadjoule
