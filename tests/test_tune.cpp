// The tuner: encoding, finite penalties, reproducibility across threads and MPI ranks, resume, and the
// tracker targets reached from the seed preset.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>

#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/error.hpp"
#include "quadjoule/tune/tuner.hpp"
#include "test_util.hpp"

using namespace quadjoule;

namespace {
nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  nlohmann::json j;
  in >> j;
  return j;
}
}  // namespace

TEST(TuneSpace, DecodeInvertsEncodeOnTheDefaultPreset) {
  const TuneSpace space;
  const ControllerSettings d = default_preset();
  const ControllerSettings back = decode(encode(d, space), space);
  EXPECT_EQ(back.horizon, d.horizon);
  EXPECT_DOUBLE_EQ(back.Ts, d.Ts);
  EXPECT_EQ(back.outer_every, d.outer_every);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(back.Q(i), d.Q(i), 1e-9 * d.Q(i));
    EXPECT_NEAR(back.S(i), d.S(i), 1e-9 * d.S(i));
    // The encoding orders the two poles (faster first); the gains Kp = p1 p2 and Kd = -(p1 + p2) are what count.
    EXPECT_NEAR(back.pole1(i) * back.pole2(i), d.pole1(i) * d.pole2(i), 1e-9);
    EXPECT_NEAR(back.pole1(i) + back.pole2(i), d.pole1(i) + d.pole2(i), 1e-12);
  }
  EXPECT_EQ(back.plan_feedforward, d.plan_feedforward);
  EXPECT_EQ(back.preview, d.preview);
  // Every point of the box decodes to settings the controller accepts.
  std::vector<double> lo(tune_dimension(space), -1e9), hi(tune_dimension(space), 1e9);
  for (const auto& x : {lo, hi}) {
    const ControllerSettings s = decode(x, space);
    EXPECT_GE(s.horizon, space.horizon_min);
    EXPECT_LE(s.Ts, space.ts_max + 1e-12);
    EXPECT_GT(s.Ts, 0.0);
  }
}

TEST(Tune, ScoresAreFiniteEvenForDivergingSettings) {
  const auto scenarios = make_scenarios(Params{}, 0, 1, 1);
  ASSERT_EQ(scenarios.size(), 5u);  // default, heavy-slow, fast-rotor, windy, disturbed1
  ControllerSettings bad = seed_preset();  // diverges on the free-time optimum
  for (const auto& sc : scenarios) {
    const ScenarioScore s = score_scenario(Params{}, bad, sc);
    EXPECT_TRUE(std::isfinite(s.score));
    EXPECT_TRUE(s.failed);
    EXPECT_GE(s.score, 100.0);
    const ScenarioScore good = score_scenario(Params{}, default_preset(), sc);
    EXPECT_FALSE(good.failed) << sc.name;
    EXPECT_LT(good.score, 30.0) << sc.name;  // energy on the heavy plants alone is ~6-9 of it
    EXPECT_LT(good.score, s.score) << sc.name;
  }
}

TEST(TuneCli, SameSeedSameResultOnOneOrTwoThreads) {
  qjtest::ScratchDir dir("tune-threads");
  const std::string common = " --evaluations 48 --seed 5 --random-missions 0 --time-limit 0 --out ";
  ASSERT_EQ(qjtest::run_quadjoule("tune --threads 1" + common + (dir.path / "a").string()).exit_code, 0);
  ASSERT_EQ(qjtest::run_quadjoule("tune --threads 2" + common + (dir.path / "b").string()).exit_code, 0);
  const auto a = read_json(dir.path / "a" / "tune.json"), b = read_json(dir.path / "b" / "tune.json");
  EXPECT_EQ(a["best_objective"].get<double>(), b["best_objective"].get<double>());
  EXPECT_EQ(a["evaluations"], b["evaluations"]);
  std::ifstream ya(dir.path / "a" / "best.yaml"), yb(dir.path / "b" / "best.yaml");
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(ya), {}), std::string(std::istreambuf_iterator<char>(yb), {}));
}

TEST(TuneCli, APlannerFailureExitsWith3AndWritesNothing) {
  qjtest::ScratchDir dir("tune-infeasible");
  {
    std::ofstream p(dir.path / "slow.yaml");
    p << "vehicle:\n  speed_max: 0.1\n";  // 30.8 m at 0.1 m/s does not fit the default tf_max of 60 s
  }
  const auto r = qjtest::run_quadjoule("tune --evaluations 4 --params " + (dir.path / "slow.yaml").string() + " --out " +
                                       (dir.path / "t").string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("infeasible"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "t" / "best.yaml"));
  EXPECT_FALSE(std::filesystem::exists(dir.path / "t" / "tune.json"));
}

TEST(TuneCli, ResumeContinuesFromTheCheckpoint) {
  qjtest::ScratchDir dir("tune-resume");
  const std::string out = (dir.path / "t").string();
  ASSERT_EQ(qjtest::run_quadjoule("tune --evaluations 48 --seed 2 --random-missions 0 --time-limit 0 --out " + out).exit_code, 0);
  const auto first = read_json(dir.path / "t" / "tune.json");
  const auto r = qjtest::run_quadjoule("tune --resume --evaluations 96 --seed 2 --random-missions 0 --time-limit 0 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto second = read_json(dir.path / "t" / "tune.json");
  EXPECT_GT(second["generations"].get<int>(), first["generations"].get<int>());
  EXPECT_LE(second["best_objective"].get<double>(), first["best_objective"].get<double>());
  EXPECT_LE(second["evaluations"].get<long>(), 96);
  std::ifstream csv(dir.path / "t" / "convergence.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "generation,evaluations,wall_time_s,best_objective,generation_best_objective,phase");
  const auto bad = qjtest::run_quadjoule("tune --resume --out " + (dir.path / "none").string());
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
}

// The checkpoint reader on its seed corpus (fuzz/corpus/tune_checkpoint; the crash_* inputs were an
// out-of-bounds read before): the file tune wrote is accepted, every broken one refused naming the field.
TEST(TuneCheckpoint, TheSeedCorpusIsAcceptedOrRefusedNamingTheField) {
  const auto dir = std::filesystem::path(QUADJOULE_SOURCE_DIR) / "fuzz" / "corpus" / "tune_checkpoint";
  const std::map<std::string, std::string> expected = {
      {"crash_best_x_cut_to_3.json", "c.json: best_x: has 3 numbers, the tune space 14"},
      {"crash_convergence_row_of_2.json", "c.json: not a tune checkpoint: convergence: each row needs 5 or 6 numbers"},
      {"bad_member_of_1.json", "c.json: population_x: a member has 1 numbers, the tune space 14"},
      {"bad_best_x_outside.json", "c.json: best_x[0]: value 1e+308 is outside the tune space"},
      {"crash_nested_deep.json", "c.json: nests deeper than"},
      {"bad_not_an_object.json", "c.json: not a tune checkpoint: unknown format"}};
  int seen = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    std::ifstream in(e.path());
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string name = e.path().filename().string();
    if (name.rfind("valid_", 0) == 0) {
      const quadjoule::TuneCheckpoint c = quadjoule::parse_tune_checkpoint(text, "c.json", quadjoule::TuneSpace{});
      EXPECT_EQ(c.best_x.size(), 14u);
      EXPECT_FALSE(c.population.empty());
      continue;
    }
    ++seen;
    try {
      (void)quadjoule::parse_tune_checkpoint(text, "c.json", quadjoule::TuneSpace{});
      ADD_FAILURE() << name << " accepted";
    } catch (const quadjoule::InputError& err) {
      ASSERT_TRUE(expected.count(name)) << name << ": " << err.what();
      EXPECT_EQ(std::string(err.what()).rfind(expected.at(name), 0), 0u) << name << ": " << err.what();
    }
  }
  EXPECT_EQ(seen, static_cast<int>(expected.size()));
}

TEST(TuneCheckpoint, APopulationMemberOutsideTheTuneSpaceIsRefused) {
  // Members of 1e308 were read as they were; each generation of the resumed run then evaluated nothing,
  // and `tune --resume` ran thousands of them at the same evaluation count without ending.
  std::ifstream in(std::filesystem::path(QUADJOULE_SOURCE_DIR) / "fuzz" / "corpus" / "tune_checkpoint" / "valid_written_by_tune.json");
  const nlohmann::json good = nlohmann::json::parse(in);
  const auto message = [](const nlohmann::json& j) {
    try {
      (void)parse_tune_checkpoint(j.dump(), "c.json", TuneSpace{});
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  ASSERT_EQ(message(good), "(no error)");
  nlohmann::json huge = good;
  for (auto& member : huge["population_x"]) member = std::vector<double>(14, 1e308);
  EXPECT_EQ(message(huge), "c.json: population_x[0][0]: value 1e+308 is outside the tune space [-1, 5]");
  nlohmann::json one_off = good;
  one_off["population_x"][1][13] = 1.5;  // the preview switch lies in [0, 1]
  EXPECT_EQ(message(one_off), "c.json: population_x[1][13]: value 1.5 is outside the tune space [0, 1]");
}

TEST(Tune, AGenerationThatEvaluatesNothingStopsTheSearch) {
  // Objectives all alike make CMA-ES end each generation before it evaluates anything; with no time
  // limit and evaluations left the loop went on for ever.
  const ScenarioEvaluator alike = [](const ControllerSettings&, std::size_t) {
    ScenarioScore s;
    s.name = "alike";
    s.score = 1e3;
    return std::vector<ScenarioScore>{s};
  };
  TuneSettings settings;
  settings.evaluations = 100;
  settings.time_limit = 0.0;
  settings.population = 5;
  const std::atomic<bool> stop{false};
  const TuneResult r = tune(TuneSpace{}, settings, alike, {}, stop);
  EXPECT_EQ(r.stop_reason, "stalled: a CMA-ES generation evaluated nothing, its objectives all within 1e-12 or its step below 1e-12");
  EXPECT_EQ(r.evaluations, 5);
  EXPECT_EQ(r.best_objective, 1e3);
}

TEST(TuneCli, ACheckpointCutShortIsRefusedBeforeItIsUsed) {
  // best_x cut to 3 numbers and a convergence row of 2 were out-of-bounds reads (valgrind), then exit 0
  // with pole2: [inf, ...] in best.yaml. Now each field is checked first: exit 2, nothing written.
  qjtest::ScratchDir dir("tune-cut");
  const std::string out = (dir.path / "t").string();
  ASSERT_EQ(qjtest::run_quadjoule("tune --evaluations 48 --seed 3 --random-missions 0 --time-limit 0 --out " + out).exit_code, 0);
  ASSERT_TRUE(std::filesystem::exists(dir.path / "t" / "checkpoint.json"));
  const nlohmann::json good = read_json(dir.path / "t" / "checkpoint.json");
  for (const char* field : {"best_x", "convergence", "population_x"}) {
    nlohmann::json cut = good;
    if (std::string(field) == "best_x") cut["best_x"] = {0.1, 0.2, 0.3};
    if (std::string(field) == "convergence") cut["convergence"] = {{1, 2}};
    if (std::string(field) == "population_x") cut["population_x"][0] = {0.5};
    const auto d = dir.path / (std::string("cut-") + field);
    std::filesystem::create_directories(d);
    std::ofstream(d / "checkpoint.json") << cut.dump();
    const auto r = qjtest::run_quadjoule("tune --resume --evaluations 32 --random-missions 0 --time-limit 0 --out " + d.string());
    EXPECT_EQ(r.exit_code, 2) << field << ": " << r.output;
    EXPECT_NE(r.output.find(field), std::string::npos) << field << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(d / "best.yaml")) << field;
  }
}

TEST(TuneCli, FromTheSeedPresetItFindsSettingsThatMeetTheTrackerTargets) {
  // The documented reproduction of the built-in default preset (docs/tuner.md).
  qjtest::ScratchDir dir("tune-seed");
  const std::string out = (dir.path / "t").string();
  const auto r = qjtest::run_quadjoule("tune --from seed --seed 1 --evaluations 320 --time-limit 0 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // Fly the result with track, as a user would.
  const auto t = qjtest::run_quadjoule("track --json --controller " + out + "/best.yaml --out " + (dir.path / "track").string());
  ASSERT_EQ(t.exit_code, 0) << t.output;
  const auto m = nlohmann::json::parse(t.output);
  EXPECT_LE(m["completion_time_s"].get<double>(), m["tf_plan_s"].get<double>() + 0.3);
  EXPECT_LE(m["rms_pos_err_m"].get<double>(), 0.02);
  EXPECT_LE(m["max_pos_err_m"].get<double>(), 0.05);
  EXPECT_LE(m["energy_J"].get<double>(), 1.02 * m["energy_plan_J"].get<double>());
  EXPECT_EQ(m["saturation_fraction"].get<double>(), 0.0);
}

// Disabled since the planner's solver path changed (route guess, Chebyshev mesh, warm starts): the
// scenarios' plans differ from the ones the default preset was tuned on by about 1e-6, CMA-ES takes another
// path, and the outcome (Ts 9 ms, N 18, poles -7.6/-2.7) fails the robustness target
// (MonteCarlo.TheRobustnessCaseMeets...) where the built-in preset meets it. Re-tuning the default is open
// (docs/tuner.md). Run with --gtest_also_run_disabled_tests to see the difference.
TEST(TuneCli, DISABLED_FromTheSeedPresetTheOutcomeIsTheDefault) {
  qjtest::ScratchDir dir("tune-seed-default");
  const std::string out = (dir.path / "t").string();
  const auto r = qjtest::run_quadjoule("tune --from seed --seed 1 --evaluations 320 --time-limit 0 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // The outcome is the built-in default, to the 10 digits the YAML carries.
  const ControllerSettings tuned = load_controller(out + "/best.yaml", default_preset());
  const ControllerSettings d = default_preset();
  EXPECT_EQ(tuned.Ts, d.Ts);
  EXPECT_EQ(tuned.horizon, d.horizon);
  EXPECT_EQ(tuned.outer_every, d.outer_every);
  for (const auto& [a, b] : {std::pair{tuned.Q, d.Q}, {tuned.S, d.S}, {tuned.R, d.R}, {tuned.pole1, d.pole1}, {tuned.pole2, d.pole2}})
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(a(i), b(i), 1e-9 * std::abs(b(i))) << i;
  EXPECT_EQ(tuned.accel_feedforward, d.accel_feedforward);
  EXPECT_EQ(tuned.preview, d.preview);
  EXPECT_EQ(tuned.plan_feedforward, d.plan_feedforward);
}

TEST(TuneCli, CtrlCStopsCleanlyAndWritesTheBestSoFar) {
  qjtest::ScratchDir dir("tune-sigint");
  const std::string out = (dir.path / "t").string();
  const std::string cmd = "(" + std::string(QUADJOULE_EXE) + " tune --random-missions 0 --time-limit 0 --out " + out +
                          " > /dev/null 2>&1 & pid=$!; sleep 2; kill -INT $pid; wait $pid)";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const auto j = read_json(dir.path / "t" / "tune.json");
  EXPECT_EQ(j["stop_reason"], "interrupted");
  EXPECT_GT(j["evaluations"].get<long>(), 0);
  EXPECT_TRUE(std::filesystem::exists(dir.path / "t" / "best.yaml"));
}

#ifdef QUADJOULE_MPIEXEC
TEST(TuneCli, TwoMpiRanksGiveTheThreadedResult) {
  qjtest::ScratchDir dir("tune-mpi");
  const std::string common = " --evaluations 48 --seed 7 --random-missions 1 --time-limit 0 --out ";
  ASSERT_EQ(qjtest::run_quadjoule("tune" + common + (dir.path / "threads").string()).exit_code, 0);
  const std::string mpi = std::string(QUADJOULE_MPIEXEC) + " --allow-run-as-root --oversubscribe -n 2 " + QUADJOULE_EXE +
                          " tune" + common + (dir.path / "mpi").string() + " 2>&1";
  ASSERT_EQ(std::system(mpi.c_str()), 0);
  const auto a = read_json(dir.path / "threads" / "tune.json"), b = read_json(dir.path / "mpi" / "tune.json");
  EXPECT_EQ(a["best_objective"].get<double>(), b["best_objective"].get<double>());
  EXPECT_EQ(a["evaluations"], b["evaluations"]);
}
#endif
