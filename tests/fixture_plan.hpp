#pragma once
// Plans the tests share, solved once per CTest run instead of once per test process: the fixture tests
// `Fixture.DefaultPlan*` (tests/CMakeLists.txt) run `quadjoule plan` into subdirectories of the directory
// that QUADJOULE_TEST_FIXTURES names, before any test. A test executable run outside CTest (no variable)
// solves the plan in-process, as the fixture does. A plan read back from its files is the plan in memory
// to the last bit (Planner.APlanReadBackFromItsFilesIsThePlanToTheLastBit), so seeded results do not
// depend on which.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "quadjoule/plan/plan_io.hpp"
#include "quadjoule/plan/planner.hpp"

namespace qjtest {

/// The built-in default mission on the built-in model at mesh tolerance `tolerance`, read from the fixture
/// subdirectory `name` when QUADJOULE_TEST_FIXTURES is set.
inline quadjoule::PlanResult fixture_plan(const std::string& name, double tolerance) {
  using namespace quadjoule;
  if (const char* dir = std::getenv("QUADJOULE_TEST_FIXTURES")) {
    const std::filesystem::path d = std::filesystem::path(dir) / name;
    const std::string variable = "fixture " + name;
    std::ifstream in(d / "plan.json");
    if (!in) throw std::runtime_error(variable + ": no plan.json in " + d.string() + " (fixture not run?)");
    nlohmann::json j;
    in >> j;
    PlanResult r;
    const std::string status = j.at("status");
    for (PlanStatus s : {PlanStatus::Solved, PlanStatus::MeshToleranceNotMet, PlanStatus::Infeasible,
                         PlanStatus::IterationLimit, PlanStatus::SolverFailed})
      if (status == to_string(s)) r.info.status = s;
    if (j.at("mesh_tolerance").get<double>() != tolerance)
      throw std::runtime_error(variable + ": the fixture plan was made at another tolerance");
    r.info.message = j.at("message");
    r.info.tf = j.at("tf_s");
    r.info.energy = j.at("energy_J");
    r.info.phases = j.at("phases");
    r.info.mesh_intervals = j.at("mesh_intervals");
    r.info.nodes = j.at("nodes");
    r.info.mesh_error = j.at("mesh_error");
    r.info.nlp_iterations = j.at("nlp_iterations");
    r.info.solve_time = j.at("solve_time_s");
    if (succeeded(r.info.status)) r.trajectory = load_plan(d, Params{});
    return r;
  }
  PlannerSettings ps;
  ps.mesh_tolerance = tolerance;
  return plan_mission(Params{}, Mission{}, ps);
}

/// The default mission at the planner's default tolerance (1e-6).
inline const quadjoule::PlanResult& default_mission_plan() {
  static const quadjoule::PlanResult r = fixture_plan("default-plan", quadjoule::PlannerSettings{}.mesh_tolerance);
  return r;
}
/// The default mission at 1e-5 (the Monte Carlo tests' plan).
inline const quadjoule::PlanResult& default_mission_plan_1e5() {
  static const quadjoule::PlanResult r = fixture_plan("default-plan-1e-5", 1e-5);
  return r;
}

}  // namespace qjtest
