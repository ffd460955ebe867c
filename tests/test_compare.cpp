// `quadjoule compare` and the orderings that must hold between its planners (docs/compare.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "quadjoule/compare/compare.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "test_util.hpp"

using namespace quadjoule;

namespace {

Params drag_model() { return load_params(std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml"); }

bool within_plan_bounds(const ReferenceStats& st, const Params& p, const Mission& m) {
  const double speed_max = std::min(p.vehicle.speed_max, m.bounds.speed_max.value_or(1e300));
  return st.path_violation.empty() && st.peak_tilt_deg <= m.bounds.angle_max_deg && st.peak_speed <= speed_max &&
         st.peak_rotor_speed <= (1.0 - m.bounds.rotor_margin) * p.vehicle.rotor_speed_max &&
         st.min_rotor_speed >= (1.0 + m.bounds.rotor_margin) * p.vehicle.rotor_speed_min &&
         st.peak_rotor_accel <= m.bounds.accel_fraction * p.actuator.accel_max;
}

}  // namespace

// Least energy at a duration T never costs more than a minimum-snap path of that duration that keeps the
// plan's bounds (a feasible point of the same problem, up to the rotor speeds' step at the two ends, which
// the metered energy includes). Over the mission benchmark set at a 4 m/s mean speed; a path that breaks a
// bound is not a feasible point and is left out (forest's goes through the trees, long_300m_vmax8's is
// faster than its 8 m/s bound; measured: 8 of 10 compared, least energy 1.7-6.3 % below).
TEST(Compare, LeastEnergyNeverCostsMoreThanAFeasibleMinimumSnapOfTheSameDuration) {
  const Params p = drag_model();
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-4;
  ps.time_limit = 20.0;  // a best mesh at the limit is still a feasible point of the same problem
  int compared = 0, left_out = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::string(QUADJOULE_SOURCE_DIR) + "/bench/missions")) {
    const Mission m = load_mission(entry.path().string());
    if (m.final_time) continue;  // the fixed-time mission: its duration is not min snap's
    for (double mean_speed : {4.0}) {  // at 8 m/s every mission's minimum snap broke a bound (measured)
      const auto route = m.route();
      const FlatTrajectory snap(p, minimum_snap(route, allocate_leg_times(route, mean_speed), m.start_yaw), m.wind);
      const ReferenceStats st = reference_stats(snap, p, m);
      if (!within_plan_bounds(st, p, m)) {
        ++left_out;
        continue;
      }
      Mission fixed = m;
      fixed.final_time = snap.duration();
      fixed.tf_max = std::max(fixed.tf_max, 2.0 * snap.duration());
      const PlanResult le = plan_mission(p, fixed, ps);
      ASSERT_TRUE(succeeded(le.info.status)) << entry.path().filename() << " " << le.info.message;
      EXPECT_LT(le.info.energy, st.energy) << entry.path().filename() << " at " << snap.duration() << " s";
      std::printf("%-24s %5.1f m/s  T %7.2f s  least energy %10.1f J  min snap %10.1f J  (%.1f s)\n", entry.path().filename().c_str(),
                  mean_speed, snap.duration(), le.info.energy, st.energy, le.info.solve_time);
      ++compared;
    }
  }
  EXPECT_GE(compared, 8) << left_out << " left out";
}

// The minimum-time plan is the shortest duration the least-energy planner can meet: a little less has no
// plan, a little more has one.
TEST(Compare, MinimumTimeIsTheShortestFeasibleFinalTime) {
  const Params p;
  Mission m;
  PlannerSettings ps;
  ps.mesh_tolerance = 1e-4;
  PlannerSettings mt = ps;
  mt.objective = PlanObjective::Time;
  const PlanResult fastest = plan_mission(p, m, mt);
  ASSERT_EQ(fastest.info.status, PlanStatus::Solved) << fastest.info.message;
  const double T = fastest.info.tf;
  EXPECT_LT(T, 3.548);  // faster than the least-energy plan's 3.548 s
  m.final_time = 0.97 * T;
  EXPECT_FALSE(succeeded(plan_mission(p, m, ps).info.status)) << "a plan at " << 0.97 * T << " s";
  m.final_time = 1.03 * T;
  const PlanResult slower = plan_mission(p, m, ps);
  EXPECT_TRUE(succeeded(slower.info.status)) << slower.info.message;
  // ... and costs more energy than the least-energy plan, less than the fastest one.
  EXPECT_GT(slower.info.energy, 3293.5);
  EXPECT_LT(slower.info.energy, fastest.info.energy);
}

TEST(Compare, EveryRowIsPlannedMeteredAndFlownOnTheDefaultMission) {
  const Params p;
  CompareSettings s;
  s.planner.mesh_tolerance = 1e-5;
  s.front_points = 3;
  s.mc_runs = 2;
  s.robustness = robustness_case(3);
  const CompareResult r = compare_planners(p, preset("default"), Mission{}, s);
  ASSERT_EQ(r.rows.size(), 8u);
  const CompareRow* le = r.find("least_energy");
  ASSERT_NE(le, nullptr);
  ASSERT_TRUE(le->planned && le->flown);
  // The meter (trapezoid rule on a 2 ms grid of the sampled reference) against the planner's quadrature.
  EXPECT_NEAR(le->planned_energy, 3293.5, 0.5);
  EXPECT_GE(le->nominal.completion_time, 0.0);
  for (const CompareRow& row : r.rows) {
    EXPECT_TRUE(row.planned) << row.name << ": " << row.note;
    EXPECT_EQ(row.mc.runs.size(), row.flown ? 2u : 0u) << row.name;
  }
  // Equal durations: the least-energy rows plan for less than each baseline of the same time.
  EXPECT_LT(r.find("least_energy")->planned_energy, r.find("min_snap_at_T_star")->planned_energy);
  EXPECT_LT(r.find("least_energy_at_T_min_snap")->planned_energy, r.find("min_snap")->planned_energy);
  EXPECT_NEAR(r.find("min_snap_at_T_star")->stats.duration, le->stats.duration, 1e-9);
  // The trapezoid steps its attitude at every switch: rotor-speed steps no rotor can follow, reported.
  EXPECT_FALSE(r.find("trapezoid")->stats.within_rotor_limits());
  EXPECT_TRUE(r.find("min_snap")->stats.within_rotor_limits());
  const nlohmann::json j = r.to_json();
  EXPECT_GT(j["savings"]["min_snap_free_time"]["planned_saving_pct"].get<double>(), 10.0);
  EXPECT_EQ(j["front"].size(), 3u);
}

// Under a mission speed bound of 8 m/s minimum snap at the optimum's duration peaks at 14 m/s: a point
// outside the least-energy problem, said in its row, in compare.json and beside its saving (it was
// flown and compared without a word). The savings name the rows of the table.
TEST(Compare, ABaselineFasterThanTheMissionsSpeedBoundIsFlaggedInItsRowAndSaving) {
  qjtest::ScratchDir dir("compare-speed");
  const std::string mission = dir.file("m.yaml", "goal: [10, 25, 15]\nbounds: {speed_max: 8}\n");
  const auto r = qjtest::run_quadjoule("compare --mission " + mission + " --runs 0 --front 0 --quiet --out " + (dir.path / "out").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("breaks the mission's bounds: peak speed 1"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("least_energy                 vs min_snap_at_T_star"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("(min_snap_at_T_star breaks the bounds)"), std::string::npos) << r.output;
  const nlohmann::json j = read_json_file((dir.path / "out" / "compare.json").string());
  for (const auto& row : j["rows"]) {
    const std::string name = row["name"].get<std::string>();
    if (name.rfind("least_energy", 0) == 0) EXPECT_EQ(row["breaks"], "") << name;
    if (name == "min_snap_at_T_star") EXPECT_NE(row["breaks"].get<std::string>().find("above the bound of 8 m/s"), std::string::npos);
  }
}

TEST(Compare, AMinimumSnapThroughAnObstacleIsReportedAndNotFlown) {
  qjtest::ScratchDir dir("compare-obstacle");
  const std::string mission = dir.file("m.yaml", "goal: [10, 25, 15]\ncylinders:\n  - {center: [5, 12.5], radius: 1.5}\n");
  const auto r = qjtest::run_quadjoule("compare --mission " + mission + " --runs 0 --front 0 --quiet --out " + (dir.path / "out").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("not flown: the path enters cylinder 1"), std::string::npos) << r.output;
  const nlohmann::json j = read_json_file((dir.path / "out" / "compare.json").string());
  bool least_energy_flown = false;
  for (const auto& row : j["rows"])
    if (row["name"] == "least_energy") least_energy_flown = row["flown"].get<bool>();
  EXPECT_TRUE(least_energy_flown);
  EXPECT_TRUE(std::filesystem::exists(dir.path / "out" / "compare.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir.path / "out" / "compare_min_snap.csv"));
  EXPECT_EQ(read_csv((dir.path / "out" / "compare.csv").string()).rows(), 8u);
}

TEST(Compare, BadFlagsAreRefusedWithNothingWritten) {
  qjtest::ScratchDir dir("compare-bad");
  for (const std::string flag : {"--mean-speed 0", "--cruise-speed nan", "--accel -1", "--runs -3"}) {
    const auto r = qjtest::run_quadjoule("compare " + flag + " --out " + (dir.path / "out").string());
    EXPECT_EQ(r.exit_code, 2) << flag << "\n" << r.output;
    EXPECT_FALSE(std::filesystem::exists(dir.path / "out" / "compare.json")) << flag;
  }
}

TEST(Compare, PlanObjectiveTimeIsRefusedWithAFixedFinalTime) {
  qjtest::ScratchDir dir("objective-time");
  const auto r = qjtest::run_quadjoule("plan --objective time --tf 5 --out " + (dir.path / "out").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "out" / "plan.json"));
  const std::string mission = dir.file("m.yaml", "goal: [10, 25, 15]\nfinal_time: 6\n");
  const auto m = qjtest::run_quadjoule("plan --objective time --mission " + mission + " --out " + (dir.path / "out2").string());
  EXPECT_EQ(m.exit_code, 2) << m.output;
  EXPECT_NE(m.output.find("minimum time needs it free"), std::string::npos) << m.output;
}

// Ctrl-C stops the solves and flights in progress: exit 130, nothing written (not even the directory).
TEST(Compare, CtrlCStopsAndWritesNothing) {
  qjtest::ScratchDir dir("compare-sigint");
  const auto out = dir.path / "out";
  const std::string cmd = "(" + std::string(QUADJOULE_EXE) + " compare --runs 0 --front 0 --quiet --out " + out.string() + " > " +
                          (dir.path / "log.txt").string() + " 2>&1 & pid=$!; sleep 2; kill -INT $pid; wait $pid; echo $? > " +
                          (dir.path / "rc").string() + ")";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream rc(dir.path / "rc");
  int code = -1;
  rc >> code;
  std::ifstream log(dir.path / "log.txt");
  const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_EQ(code, 130) << text;
  EXPECT_NE(text.find("interrupted; nothing written"), std::string::npos) << text;
  EXPECT_FALSE(std::filesystem::exists(out));
}

namespace quadjoule {
namespace {

TEST(CompareFront, TheFrontsFinalTimesHoldTheOptimumAndCrowdAroundIt) {
  const std::vector<double> t = front_times(3.0, 3.5, 9.0, 9);
  ASSERT_EQ(t.size(), 9u);
  EXPECT_TRUE(std::is_sorted(t.begin(), t.end()));
  EXPECT_DOUBLE_EQ(t.front(), 3.0);
  EXPECT_DOUBLE_EQ(t.back(), 9.0);
  EXPECT_NE(std::find(t.begin(), t.end(), 3.5), t.end());
  // The points beside the optimum are its nearest: closer to it than an even spacing would put them.
  const auto at = std::find(t.begin(), t.end(), 3.5) - t.begin();
  EXPECT_LT(t[at + 1] - 3.5, (9.0 - 3.0) / 8);
  EXPECT_LT(3.5 - t[at - 1], (9.0 - 3.0) / 8);
  // Gaps grow away from the optimum on each side.
  for (auto i = at + 1; i + 1 < static_cast<long>(t.size()); ++i) EXPECT_GT(t[i + 1] - t[i], t[i] - t[i - 1]);
  for (auto i = at - 1; i > 0; --i) EXPECT_GT(t[i] - t[i - 1], t[i + 1] - t[i]);
  // Too few points for both sides, or an optimum outside the range: still `count` times, in order.
  EXPECT_EQ(front_times(3.0, 3.5, 9.0, 3), (std::vector<double>{3.0, 3.5, 9.0}));
  EXPECT_EQ(front_times(3.0, 10.0, 9.0, 4).size(), 4u);
  EXPECT_TRUE(front_times(3.0, 3.5, 9.0, 0).empty());
}

}  // namespace
}  // namespace quadjoule
