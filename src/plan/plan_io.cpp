#include "quadjoule/plan/plan_io.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>

#include "quadjoule/io/error.hpp"

namespace quadjoule {

nlohmann::json plan_summary(const PlanInfo& info, const Mission& mission, const PlannerSettings& settings) {
  nlohmann::json j;
  j["status"] = to_string(info.status);
  j["message"] = info.message;
  j["tf_s"] = info.tf;
  j["energy_J"] = info.energy;
  j["phases"] = info.phases;
  j["mesh_intervals"] = info.mesh_intervals;
  j["nodes"] = info.nodes;
  j["mesh_error"] = info.mesh_error;
  j["mesh_tolerance"] = settings.mesh_tolerance;
  j["nlp_iterations"] = info.nlp_iterations;
  j["solve_time_s"] = info.solve_time;
  j["free_final_time"] = !mission.final_time.has_value();
  j["mission"] = {{"start_m", {mission.start.x(), mission.start.y(), mission.start.z()}},
                  {"goal_m", {mission.goal.x(), mission.goal.y(), mission.goal.z()}},
                  {"waypoints", mission.waypoints.size()}};
  nlohmann::json hist = nlohmann::json::array();
  for (const auto& h : info.history)
    hist.push_back({{"intervals", h.intervals}, {"nodes", h.points}, {"nlp_iterations", h.nlp_iterations},
                    {"nlp_status", h.nlp_status}, {"mesh_error", h.mesh_error}, {"energy_J", h.energy},
                    {"tf_s", h.tf}, {"solve_time_s", h.solve_time}});
  j["mesh_history"] = hist;
  return j;
}

std::vector<std::string> plan_columns() {
  return {"t_s",       "x_m",        "y_m",        "z_m",        "xdot_mps",   "ydot_mps",   "zdot_mps",
          "phi_rad",   "theta_rad",  "psi_rad",    "p_radps",    "q_radps",    "r_radps",    "O1_radps",
          "O2_radps",  "O3_radps",   "O4_radps",   "alpha1_radps2", "alpha2_radps2", "alpha3_radps2",
          "alpha4_radps2", "U1_N",   "U2_Nm",      "U3_Nm",      "U4_Nm",      "power_W"};
}

Table plan_table(const Trajectory& trajectory, double dt) {
  Table t(plan_columns());
  const double T = trajectory.duration();
  const long n = static_cast<long>(std::floor(T / dt + 1e-9));
  std::vector<double> row(plan_columns().size());
  for (long k = 0; k <= n + 1; ++k) {
    double time = std::min(T, static_cast<double>(k) * dt);
    if (k == n + 1 && (T - static_cast<double>(n) * dt) < 1e-9) break;
    const TrajectorySample s = trajectory.sample(time);
    row[0] = time;
    for (int i = 0; i < kOcpStates; ++i) row[1 + i] = s.state(i);
    for (int i = 0; i < kOcpControls; ++i) row[17 + i] = s.control(i);
    for (int i = 0; i < 4; ++i) row[21 + i] = s.wrench(i);
    row[25] = s.power;
    t.add_row(row);
  }
  return t;
}

nlohmann::json trajectory_to_json(const Trajectory& trajectory) {
  nlohmann::json ivs = nlohmann::json::array();
  const auto vec = [](const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); };
  const auto mat = [](const Eigen::MatrixXd& m) {
    nlohmann::json rows = nlohmann::json::array();
    for (Eigen::Index r = 0; r < m.rows(); ++r) {
      std::vector<double> row(m.cols());
      for (Eigen::Index c = 0; c < m.cols(); ++c) row[c] = m(r, c);
      rows.push_back(row);
    }
    return rows;
  };
  for (const auto& iv : trajectory.intervals())
    ivs.push_back({{"t0_s", iv.t0}, {"t1_s", iv.t1}, {"state_tau", vec(iv.state_tau)}, {"states", mat(iv.states)},
                   {"control_tau", vec(iv.control_tau)}, {"controls", mat(iv.controls)}});
  return {{"format", "quadjoule-trajectory-1"},
          {"control_limit_radps2", trajectory.control_limit()},
          {"state_order", "x y z xdot ydot zdot phi theta psi p q r O1 O2 O3 O4 [SI]"},
          {"control_order", "alpha1..alpha4 [rad/s^2]"},
          {"intervals", ivs}};
}

Trajectory trajectory_from_json(const nlohmann::json& j, const Params& params, const std::string& origin) {
  std::vector<TrajectoryInterval> out;
  try {
    if (j.at("format").get<std::string>() != "quadjoule-trajectory-1")
      throw InputError(fmt::format("{}: unknown trajectory format '{}'", origin, j.at("format").get<std::string>()));
    const auto to_vec = [](const nlohmann::json& a) {
      const auto v = a.get<std::vector<double>>();
      return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size())));
    };
    const auto to_mat = [](const nlohmann::json& a, int cols) {
      Eigen::MatrixXd m(static_cast<Eigen::Index>(a.size()), cols);
      for (std::size_t r = 0; r < a.size(); ++r) {
        const auto row = a[r].get<std::vector<double>>();
        if (static_cast<int>(row.size()) != cols) throw std::runtime_error("row of the wrong length");
        for (int c = 0; c < cols; ++c) m(static_cast<Eigen::Index>(r), c) = row[c];
      }
      return m;
    };
    for (const auto& iv : j.at("intervals")) {
      TrajectoryInterval ti;
      ti.t0 = iv.at("t0_s").get<double>();
      ti.t1 = iv.at("t1_s").get<double>();
      ti.state_tau = to_vec(iv.at("state_tau"));
      ti.control_tau = to_vec(iv.at("control_tau"));
      ti.states = to_mat(iv.at("states"), kOcpStates);
      ti.controls = to_mat(iv.at("controls"), kOcpControls);
      if (ti.states.rows() != ti.state_tau.size() || ti.controls.rows() != ti.control_tau.size() || !(ti.t1 > ti.t0) ||
          !ti.states.allFinite() || !ti.controls.allFinite())
        throw std::runtime_error("inconsistent interval");
      ti.state_bary = barycentric_weights(ti.state_tau);
      ti.control_bary = barycentric_weights(ti.control_tau);
      out.push_back(std::move(ti));
    }
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(fmt::format("{}: malformed trajectory: {}", origin, e.what()));
  }
  if (out.empty()) throw InputError(fmt::format("{}: trajectory has no intervals", origin));
  return Trajectory(params, std::move(out), j.value("control_limit_radps2", 1e300));
}

void write_plan(const std::filesystem::path& dir, const PlanResult& result, const Mission& mission,
                const PlannerSettings& settings, double csv_dt) {
  ensure_directory(dir);
  const bool ok = succeeded(result.info.status);
  if (ok) {
    write_file_atomic(dir / "plan.csv", plan_table(result.trajectory, csv_dt).to_csv());
    write_file_atomic(dir / "plan_trajectory.json", trajectory_to_json(result.trajectory).dump() + "\n");
  } else {
    std::error_code ec;
    std::filesystem::remove(dir / "plan.csv", ec);
    std::filesystem::remove(dir / "plan_trajectory.json", ec);
  }
  write_file_atomic(dir / "plan.json", plan_summary(result.info, mission, settings).dump(2) + "\n");
}

Trajectory load_plan(const std::filesystem::path& dir, const Params& params) {
  const auto path = dir / "plan_trajectory.json";
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open (is {} a plan output directory?)", path.string(), dir.string()));
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& e) {
    throw InputError(fmt::format("{}: not valid JSON: {}", path.string(), e.what()));
  }
  return trajectory_from_json(j, params, path.string());
}

}  // namespace quadjoule
