// The executable: help, version, parameter validation exit codes, and the open-loop sim outputs.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <nlohmann/json.hpp>

#include "quadjoule/io/output.hpp"
#include "test_util.hpp"

using qjtest::run_quadjoule;
using qjtest::ScratchDir;

TEST(Cli, HelpAndVersionExit0AndAnUnknownCommandExits2) {
  EXPECT_EQ(run_quadjoule("--help").exit_code, 0);
  const auto v = run_quadjoule("--version");
  EXPECT_EQ(v.exit_code, 0);
  EXPECT_NE(v.output.find("quadjoule"), std::string::npos);
  for (const char* cmd : {"params", "sim", "plan", "track", "tune", "mc", "report", "run"}) {
    const auto h = run_quadjoule(std::string(cmd) + " --help");
    EXPECT_EQ(h.exit_code, 0) << cmd;
    EXPECT_NE(h.output.find("Usage"), std::string::npos) << cmd;
  }
  EXPECT_EQ(run_quadjoule("no-such-command").exit_code, 2);
  EXPECT_EQ(run_quadjoule("sim --dt -1").exit_code, 2);
}

TEST(Cli, DocsCliListsEverySubcommandAndEveryExitCode) {
  std::ifstream in(std::string(QUADJOULE_SOURCE_DIR) + "/docs/cli.md");
  ASSERT_TRUE(in) << "docs/cli.md";
  const std::string doc((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The subcommands the executable offers, from its own help.
  const std::string help = run_quadjoule("--help").output;
  const std::size_t from = help.find("Subcommands:");
  ASSERT_NE(from, std::string::npos);
  std::istringstream lines(help.substr(from));
  std::string line;
  std::getline(lines, line);
  int listed = 0;
  while (std::getline(lines, line)) {
    std::istringstream words(line);
    std::string name;
    if (!(words >> name) || line.rfind("  ", 0) != 0) break;
    ++listed;
    EXPECT_NE(doc.find("| `" + name), std::string::npos) << "docs/cli.md has no row for " << name;
  }
  EXPECT_EQ(listed, 10);
  for (const char* code : {"| 0 | `Ok`", "| 1 | `Internal`", "| 2 | `BadInput`", "| 3 | `SolverFailed`", "| 4 | `TrackFailed`", "| 130 | `Interrupted`", "| 143 | `Terminated`"})
    EXPECT_NE(doc.find(code), std::string::npos) << code;
}

TEST(Cli, EveryNumericFlagRefusesNanWithExit2AndWritesNothing) {
  // Every FLOAT option each subcommand's --help lists, given nan (CLI11's range checks let NaN through).
  qjtest::ScratchDir dir("nan-flags");
  int checked = 0;
  for (const char* cmd : {"params", "sim", "plan", "track", "tune", "mc", "run", "compare"}) {
    std::istringstream help(run_quadjoule(std::string(cmd) + " --help").output);
    std::string line;
    while (std::getline(help, line)) {
      std::istringstream words(line);
      std::string flag, type;
      if (!(words >> flag >> type) || flag.rfind("--", 0) != 0 || type.rfind("FLOAT", 0) != 0) continue;
      int count = 1;  // "x N" anywhere after the type (after a range check's text, say): N values
      std::string w, last;
      while (words >> w) {
        if (last == "x" && !w.empty() && std::isdigit(static_cast<unsigned char>(w[0]))) count = std::stoi(w);
        last = w;
      }
      std::string args = std::string(cmd) + " " + flag;
      for (int i = 0; i < count; ++i) args += " nan";
      const auto out = dir.path / (std::string(cmd) + flag);
      const auto r = run_quadjoule(args + " --out " + out.string());
      EXPECT_EQ(r.exit_code, 2) << args << ": " << r.output;
      EXPECT_NE(r.output.find(flag + ": nan is not a finite number"), std::string::npos) << args << ": " << r.output;
      EXPECT_FALSE(std::filesystem::exists(out)) << args;
      ++checked;
    }
  }
  EXPECT_GE(checked, 33) << "FLOAT options found in the help texts";
}

TEST(Cli, ParamsPrintsDerivedValues) {
  const auto r = run_quadjoule("params");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("hover power = 692.1"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("hover speed = 496.4"), std::string::npos) << r.output;
  const auto j = run_quadjoule("params --json");
  ASSERT_EQ(j.exit_code, 0);
  const auto js = nlohmann::json::parse(j.output);
  EXPECT_NEAR(js["hover_power_W"].get<double>(), 692.1, 0.1);
}

TEST(Cli, BadParameterFilesExitWith2AndWriteNothing) {
  ScratchDir dir("cli-params");
  struct Case {
    std::string yaml, expected;
  };
  const std::vector<Case> cases = {
      {"vehicle:\n  mass: 0\n", ":2: vehicle.mass: value 0 must be > 0"},
      {"vehicle:\n  mass: 0.7\n  wingspan: 1\n", ":3: vehicle.wingspan: unknown key"},
      {"vehicle:\n  Ix: fast\n", ":2: vehicle.Ix: expected a number, got 'fast'"},
      {"vehicle:\n  Iy: -1\n", ":2: vehicle.Iy: value -1 must be > 0"},
      {"vehicle:\n  rotor_speed_min: 950\n", ":2: vehicle.rotor_speed_min: rotor_speed_min 950 must be below"},
      {"motor:\n  kv: .nan\n", ":2: motor.kv: value .nan is not finite"},
      {"motor:\n  kv: -.inf\n", ":2: motor.kv: value -.inf is not finite"},
  };
  int i = 0;
  for (const auto& c : cases) {
    const std::string file = dir.file("p" + std::to_string(i++) + ".yaml", c.yaml);
    const auto out = dir.path / ("out" + std::to_string(i));
    const auto r = run_quadjoule("sim --duration 0.1 --params " + file + " --out " + out.string());
    EXPECT_EQ(r.exit_code, 2) << c.yaml;
    EXPECT_NE(r.output.find(file + c.expected), std::string::npos) << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
    EXPECT_FALSE(std::filesystem::exists(out)) << "output written despite bad input";
  }
}

TEST(Cli, SimHoverWritesCsvAndJson) {
  ScratchDir dir("cli-sim");
  const auto r = run_quadjoule("sim --duration 10 --json --out " + dir.path.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto js = nlohmann::json::parse(r.output);
  EXPECT_NEAR(js["energy_J"].get<double>(), 6921.0, 1.0);
  std::ifstream csv(dir.path / "sim.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header.rfind("t_s,x_m,y_m,z_m,u_mps", 0), 0u);
  EXPECT_TRUE(std::filesystem::exists(dir.path / "sim.json"));
}

TEST(Cli, SimFollowsAProfileAndRejectsABadOne) {
  ScratchDir dir("cli-profile");
  const std::string good = dir.file("p.csv", "t_s,O1_radps,O2_radps,O3_radps,O4_radps\n0,600,600,600,600\n1,600,600,600,600\n");
  const auto r = run_quadjoule("sim --duration 1 --json --profile " + good + " --out " + (dir.path / "a").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_GT(nlohmann::json::parse(r.output)["final_position_m"][2].get<double>(), 0.5);  // climbs
  const std::string bad = dir.file("b.csv", "t_s,O1_radps,O2_radps,O3_radps,O4_radps\n0,600,600,600,600\n0,600,inf,600,600\n");
  const auto b = run_quadjoule("sim --profile " + bad + " --out " + (dir.path / "b").string());
  EXPECT_EQ(b.exit_code, 2);
  EXPECT_NE(b.output.find(bad + ":3: column O2_radps: value inf is not finite"), std::string::npos) << b.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "b"));
}

TEST(Cli, EachCommandWritesToItsOwnDefaultDirectory) {
  ScratchDir dir("cli-default-out");
  const std::string cd = "cd " + dir.path.string() + " && " + std::string(QUADJOULE_EXE);
  ASSERT_EQ(std::system((cd + " sim --duration 0.05 > /dev/null").c_str()), 0);
  EXPECT_TRUE(std::filesystem::exists(dir.path / "quadjoule-out" / "sim" / "sim.json"));
  ASSERT_EQ(std::system((cd + " plan --tolerance 1e-2 > /dev/null").c_str()), 0);
  EXPECT_TRUE(std::filesystem::exists(dir.path / "quadjoule-out" / "plan" / "plan.json"));
}

TEST(Cli, McAndTrackPlanWithTheRotorAccelerationWeightTheyAreGiven) {
  // `--rotor-accel-weight` reaches the plan that mc and track make themselves (PlannerSettings::
  // rotor_accel_weight, docs/planner.md): a slightly dearer plan, recorded in mc.json's settings.
  qjtest::ScratchDir dir("rotor-accel-weight");
  const std::string drag = " --params " + std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml";
  const auto summary = [&](const std::string& args, const std::string& name, const std::string& file) {
    const auto out = dir.path / name;
    const auto r = run_quadjoule(args + drag + " --out " + out.string());
    EXPECT_EQ(r.exit_code, 0) << args << ": " << r.output;
    std::ifstream in(out / file);
    return nlohmann::json::parse(in);
  };
  const nlohmann::json exact = summary("mc -n 2", "mc_exact", "mc.json");
  const nlohmann::json weighted = summary("mc -n 2 --rotor-accel-weight 5.8e-6", "mc_weighted", "mc.json");
  EXPECT_EQ(exact["settings"]["rotor_accel_weight_W_s4_per_rad4"].get<double>(), 0.0);
  EXPECT_EQ(weighted["settings"]["rotor_accel_weight_W_s4_per_rad4"].get<double>(), 5.8e-6);
  const double e0 = exact["energy_plan_J"].get<double>(), e1 = weighted["energy_plan_J"].get<double>();
  EXPECT_GT(e1, e0) << "J";
  EXPECT_LT(e1, 1.005 * e0) << "J";
  const nlohmann::json track = summary("track --rotor-accel-weight 5.8e-6", "track", "track.json");
  EXPECT_DOUBLE_EQ(track["energy_plan_J"].get<double>(), e1) << "J: track plans the same way";
  EXPECT_EQ(run_quadjoule("mc -n 2 --rotor-accel-weight -1 --out " + (dir.path / "bad").string()).exit_code, 2);
  EXPECT_FALSE(std::filesystem::exists(dir.path / "bad"));
}

namespace {
std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void write_text(const std::filesystem::path& p, const std::string& text) { std::ofstream(p) << text; }
}  // namespace

TEST(Cli, APlanCarriesItsParametersAndFlightsUseThemOrRefuseADifferentParamsFile) {
  // A plan made on the drag model (and a higher rotor-speed bound) records them; track and mc --plan fly on
  // them without --params, and refuse a --params that differs, naming each key, before writing anything.
  ScratchDir dir("plan-carries-params");
  const std::string drag = std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml";
  const std::string seed = std::string(QUADJOULE_SOURCE_DIR) + "/presets/seed_model.yaml";
  const auto model = dir.path / "model.yaml";
  write_text(model, "vehicle: {speed_max: 15, rotor_speed_max: 950}\naero: {linear_drag: [0.1, 0.1, 0.1], quadratic_drag: 0.03}\n");
  const auto plan = dir.path / "plan";
  ASSERT_EQ(run_quadjoule("plan --tolerance 1e-3 --params " + model.string() + " --out " + plan.string()).exit_code, 0);
  const nlohmann::json summary = qjtest::read_json(plan / "plan.json");
  const nlohmann::json trajectory = qjtest::read_json(plan / "plan_trajectory.json");
  ASSERT_TRUE(summary.contains("params")) << summary.dump();
  EXPECT_EQ(summary["params"]["aero"]["linear_drag"], nlohmann::json({0.1, 0.1, 0.1}));
  EXPECT_EQ(summary["params"]["vehicle"]["rotor_speed_max"].get<double>(), 950.0);
  EXPECT_EQ(trajectory["params"], summary["params"]);
  EXPECT_EQ(summary["params_fnv1a64"].get<std::string>().size(), 16u);
  EXPECT_EQ(trajectory["params_fnv1a64"], summary["params_fnv1a64"]);

  // No --params: the plan's. The drag-free plant would leave 13 cm RMS (completion 6.6 s) on this plan.
  const auto flown = run_quadjoule("track --json --plan " + plan.string() + " --out " + (dir.path / "t").string());
  ASSERT_EQ(flown.exit_code, 0) << flown.output;
  const nlohmann::json t = qjtest::read_json(dir.path / "t" / "track.json");
  EXPECT_LT(t["rms_pos_err_m"].get<double>(), 0.01) << "m";
  // The same parameters given: flown alike.
  const auto same = run_quadjoule("track --plan " + plan.string() + " --params " + model.string() + " --out " + (dir.path / "t2").string());
  EXPECT_EQ(same.exit_code, 0) << same.output;
  EXPECT_EQ(qjtest::read_json(dir.path / "t2" / "track.json")["rms_pos_err_m"], t["rms_pos_err_m"]);

  // Different ones: exit 2, one line naming the keys that differ and only those, nothing written.
  for (const std::string cmd : {"track", "mc -n 2"}) {
    const auto out = dir.path / "refused";
    const auto r = run_quadjoule(cmd + " --plan " + plan.string() + " --params " + drag + " --out " + out.string());
    EXPECT_EQ(r.exit_code, 2) << cmd << ": " << r.output;
    EXPECT_EQ(r.output.rfind("quadjoule: error: --params " + drag + ": differs from the parameters", 0), 0u) << r.output;
    EXPECT_NE(r.output.find("(1 key, given vs the plan's): vehicle.rotor_speed_max: 900.589894029074 vs 950.0"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("aero."), std::string::npos) << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
    EXPECT_FALSE(std::filesystem::exists(out)) << cmd;
  }
  const auto r = run_quadjoule("track --plan " + plan.string() + " --params " + seed + " --out " + (dir.path / "refused").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  for (const char* key : {"aero.linear_drag: [0.0,0.0,0.0] vs [0.1,0.1,0.1]", "aero.quadratic_drag: 0.0 vs 0.03", "vehicle.speed_max: 0.0 vs 15.0",
                          "vehicle.rotor_speed_max"})
    EXPECT_NE(r.output.find(key), std::string::npos) << key << ": " << r.output;

  // An edited params block no longer matches its checksum: refused, not flown on.
  std::string text = slurp(plan / "plan_trajectory.json");
  const auto at = text.find("\"quadratic_drag\":0.03");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 21, "\"quadratic_drag\":0.00");
  write_text(dir.path / "edited.json", text);
  std::filesystem::create_directories(dir.path / "edited");
  std::filesystem::copy_file(dir.path / "edited.json", dir.path / "edited" / "plan_trajectory.json");
  const auto edited = run_quadjoule("track --plan " + (dir.path / "edited").string() + " --out " + (dir.path / "refused").string());
  EXPECT_EQ(edited.exit_code, 2) << edited.output;
  EXPECT_NE(edited.output.find("params_fnv1a64"), std::string::npos) << edited.output;

  // report draws the rotor-speed bounds of the plan's parameters.
  ASSERT_EQ(run_quadjoule("report " + plan.string()).exit_code, 0);
  EXPECT_NE(slurp(plan / "report" / "figures.gp").find("first 950 to graph 1"), std::string::npos);
}

TEST(Cli, WindGivenToAModelWithoutDragIsWarnedAboutOnceOnStderr) {
  // On the built-in model (no drag) wind changes neither plan nor flight: each command says so in one line.
  ScratchDir dir("wind-without-drag");
  const std::string drag = " --params " + std::string(QUADJOULE_SOURCE_DIR) + "/presets/drag_model.yaml";
  const auto windy = dir.path / "windy.yaml";
  write_text(windy, "goal: [4, 3, 2]\nwind: [-6, 0, 0]\n");
  const std::string warning = "given to a model without drag (aero.linear_drag [0, 0, 0], aero.quadratic_drag 0): it changes nothing";
  const auto count = [&](const std::string& text) {
    std::size_t n = 0;
    for (std::size_t at = text.find(warning); at != std::string::npos; at = text.find(warning, at + 1)) ++n;
    return n;
  };
  const auto plan = run_quadjoule("plan --tolerance 1e-3 --mission " + windy.string() + " --out " + (dir.path / "p").string());
  EXPECT_EQ(plan.exit_code, 0) << plan.output;
  EXPECT_EQ(count(plan.output), 1u) << plan.output;
  EXPECT_NE(plan.output.find("quadjoule plan: warning: " + windy.string() + ": wind [-6, 0, 0] m/s " + warning), std::string::npos) << plan.output;
  const auto with_drag = run_quadjoule("plan --tolerance 1e-3 --mission " + windy.string() + drag + " --out " + (dir.path / "pd").string());
  EXPECT_EQ(with_drag.exit_code, 0) << with_drag.output;
  EXPECT_EQ(count(with_drag.output), 0u) << with_drag.output;

  const std::string calm = (dir.path / "pd").string();  // a drag-model plan, flown on the drag model
  const auto calm_plan = dir.path / "calm";
  ASSERT_EQ(run_quadjoule("plan --tolerance 1e-3 --mission " + windy.string() + " --out " + calm_plan.string()).exit_code, 0);
  const auto track = run_quadjoule("track --plan " + calm_plan.string() + " --wind 3 0 0 --turbulence light --max-extra-time 0 --out " + (dir.path / "t").string());
  EXPECT_EQ(count(track.output), 1u) << track.output;
  EXPECT_NE(track.output.find("quadjoule track: warning: --wind and --turbulence " + warning), std::string::npos) << track.output;
  const auto track_drag = run_quadjoule("track --plan " + calm + " --wind 3 0 0 --max-extra-time 0 --out " + (dir.path / "td").string());
  EXPECT_EQ(count(track_drag.output), 0u) << track_drag.output;
  const auto mc = run_quadjoule("mc -n 1 --plan " + calm_plan.string() + " --wind 3 --unmodelled-drag 0 --out " + (dir.path / "m").string());
  EXPECT_EQ(mc.exit_code, 0) << mc.output;
  EXPECT_EQ(count(mc.output), 1u) << mc.output;
  // mc's plant has 0.1 N s/m of drag of its own by default: its wind is felt, no warning.
  const auto mc_felt = run_quadjoule("mc -n 1 --plan " + calm_plan.string() + " --wind 3 --out " + (dir.path / "m2").string());
  EXPECT_EQ(count(mc_felt.output), 0u) << mc_felt.output;
}

TEST(Cli, AMissionFromAPipeOrStdinIsReadOnceWithItsEvents) {
  // track read --mission twice: from /dev/stdin its events vanished (no re-plan), and a FIFO blocked forever.
  ScratchDir dir("mission-once");
  const auto mission = dir.path / "events.yaml";
  write_text(mission, "goal: [10, 25, 15]\nevents:\n  - {t: 1.5, goal: [12, 25, 15]}\n");
  const auto r = run_quadjoule("track --mission /dev/stdin --replan --out " + (dir.path / "t").string() + " < " + mission.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = qjtest::read_json(dir.path / "t" / "track.json");
  ASSERT_TRUE(j["replan"]["records"].is_array()) << j.dump();
  ASSERT_EQ(j["replan"]["records"].size(), 1u) << j["replan"].dump();
  EXPECT_EQ(j["replan"]["records"][0]["trigger"], "event");
  EXPECT_EQ(j["replan"]["records"][0]["outcome"], "switched");

  const auto fifo = dir.path / "mission.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  // The writer opens the FIFO once; a second open by the reader would wait for a writer that never comes.
  const std::string cmd = "(cat " + mission.string() + " > " + fifo.string() + " &) ; timeout 120 " + std::string(QUADJOULE_EXE) +
                          " track --mission " + fifo.string() + " --out " + (dir.path / "f").string() + " > /dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "124: the second open of the FIFO blocked";
  EXPECT_TRUE(std::filesystem::exists(dir.path / "f" / "track.json"));
}

TEST(Cli, YamlInputsAreCappedAt1MiBAndASecondDocumentIsRefused) {
  // A 10 MB mission of one unknown key took 2.4 GB and 13 s before "unknown key"; the cap refuses it unread.
  ScratchDir dir("yaml-caps");
  const auto big = dir.path / "big.yaml";
  {
    std::ofstream out(big);
    out << "junk: [";
    for (int i = 0; i < 600000; ++i) out << "1, ";
    out << "1]\n";
  }
  ASSERT_GT(std::filesystem::file_size(big), std::size_t{1} << 20);
  for (const std::string flag : {"plan --mission", "plan --params", "track --controller"}) {
    const auto r = run_quadjoule(flag + " " + big.string() + " --out " + (dir.path / "out").string());
    EXPECT_EQ(r.exit_code, 2) << flag << ": " << r.output;
    EXPECT_EQ(r.output, "quadjoule: error: " + big.string() + ": larger than the 1 MiB an input file may have\n") << flag;
    EXPECT_FALSE(std::filesystem::exists(dir.path / "out")) << flag;
  }
  const auto two = dir.path / "two.yaml";
  write_text(two, "vehicle: {mass: 0.7}\n---\nvehicle: {mass: 2}\n");
  const auto r = run_quadjoule("params --params " + two.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_EQ(r.output, "quadjoule: error: " + two.string() + ":3: a second YAML document (after `---`): one document per file\n");
  const auto m = run_quadjoule("plan --mission " + two.string() + " --out " + (dir.path / "out").string());
  EXPECT_EQ(m.exit_code, 2) << m.output;
}

TEST(Cli, EventsThatCannotBeFlownAreRefusedBeforeAnySolveOrFlight) {
  // An event goal inside an obstacle, outside the geofence or below z_min was flown for 18.5 s (exit 4);
  // an event at 3600 s on a 3.5 s plan hovered for an hour. Now: exit 3 with the reason before any solve,
  // and exit 2 before any flight; nothing written.
  ScratchDir dir("event-checks");
  const std::string base = "goal: [10, 25, 15]\ngeofence: {min: [-5, -5, 0], max: [20, 30, 20]}\nspheres:\n  - {center: [0, 20, 10], radius: 2}\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"  - {t: 1.5, goal: [0, 20, 10]}\n", "events[0].goal (0, 20, 10) m is inside sphere obstacle 1"},
      {"  - {t: 1.5, goal: [40, 20, 10]}\n", "events[0].goal (40, 20, 10) m is outside the geofence"},
      {"  - {t: 1, goal: [9, 25, 15]}\n  - {t: 2, waypoints: [[1, 2, -3]]}\n", "events[1].waypoints[0] (1, 2, -3) m is below the altitude floor z_min = 0 m"}};
  int i = 0;
  for (const auto& [events, why] : cases) {
    const auto file = dir.path / ("m" + std::to_string(i++) + ".yaml");
    write_text(file, base + "events:\n" + events);
    for (const std::string cmd : {"track --replan", "mc -n 1 --replan"}) {
      const auto out = dir.path / "out";
      const auto r = run_quadjoule(cmd + " --mission " + file.string() + " --out " + out.string());
      EXPECT_EQ(r.exit_code, 3) << cmd << ": " << r.output;
      const std::string name = cmd.substr(0, cmd.find(' '));
      EXPECT_EQ(r.output, "quadjoule " + name + ": planning " + file.string() + " failed: infeasible: " + why + "\n") << cmd;
      // The whole output is the one line: no solve ran (it would print its summary), nothing was written.
      EXPECT_FALSE(std::filesystem::exists(out)) << cmd;
    }
  }
  const auto late = dir.path / "late.yaml";
  write_text(late, "goal: [10, 25, 15]\nevents:\n  - {t: 3600, goal: [12, 25, 15]}\n");
  const auto r = run_quadjoule("track --replan --max-extra-time 5 --mission " + late.string() + " --out " + (dir.path / "late").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("quadjoule: error: " + late.string() + ":3: events[0].t: 3600 s is after the end of the flight, the plan's 3.548 s + 5 s of extra time"),
            std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "late"));
}

TEST(Cli, FlagProductsThatWouldWriteMoreThanAMillionCsvRowsAreRefusedBeforeAnyWork) {
  // plan --csv-dt 1e-4 --tf 3600 reached 10.5 GB before it was killed; sim --dt 1e-6 --record-period 1e-6
  // took 428 MB per simulated second.
  ScratchDir dir("csv-caps");
  const auto plan = run_quadjoule("plan --tf 3600 --csv-dt 1e-4 --out " + (dir.path / "p").string());
  EXPECT_EQ(plan.exit_code, 2) << plan.output;
  EXPECT_EQ(plan.output, "quadjoule: error: --csv-dt 0.0001 (tf 3600 s): plan.csv would have 36000002 rows, more than the 1000000 a CSV may have; sample it more coarsely\n");
  const auto sim = run_quadjoule("sim --duration 3600 --dt 1e-6 --record-period 1e-6 --out " + (dir.path / "s").string());
  EXPECT_EQ(sim.exit_code, 2) << sim.output;
  EXPECT_NE(sim.output.find("sim.csv would have 3600000001 rows, more than the 1000000 a CSV may have"), std::string::npos) << sim.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "p"));
  EXPECT_FALSE(std::filesystem::exists(dir.path / "s"));
  // Under the cap: written as before.
  const auto ok = run_quadjoule("sim --duration 1 --dt 1e-5 --record-period 1e-5 --out " + (dir.path / "ok").string());
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
}

TEST(Cli, AStdoutThatCannotBeWrittenIsExit2AndParseErrorsAreOneLine) {
  ScratchDir dir("stdout-errors");
  // stdout redirected as `redirect`, stderr into a file: the exit code and what stderr said.
  const auto run = [&](const std::string& args, const std::string& redirect) {
    const auto err = dir.path / "stderr.txt";
    const int status = std::system((std::string(QUADJOULE_EXE) + " " + args + " " + redirect + " 2> " + err.string()).c_str());
    return std::make_pair(WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(err));
  };
  if (std::filesystem::exists("/dev/full")) {
    for (const std::string& args : std::vector<std::string>{"params", "params --json", "plan --tolerance 1e-2 --json --out " + (dir.path / "p").string()}) {
      const auto [rc, err] = run(args, "> /dev/full");
      EXPECT_EQ(rc, 2) << args << ": " << err;
      EXPECT_NE(err.find("quadjoule: error: stdout: cannot write the output (No space left on device)"), std::string::npos) << args << ": " << err;
    }
  }
  const auto [rc, err] = run("params", ">&-");
  EXPECT_EQ(rc, 2) << err;
  EXPECT_EQ(err, "quadjoule: error: stdout is closed; nothing was run\n");
  EXPECT_EQ(run_quadjoule("params > /dev/null").exit_code, 0);
  {  // a pipe whose reader has gone (`quadjoule params | true`): exit 2 with the message, not SIGPIPE's 141
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    ::close(fds[0]);
    const auto err = dir.path / "pipe.txt";
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::dup2(fds[1], STDOUT_FILENO);
      const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(e, STDERR_FILENO);
      ::execl(QUADJOULE_EXE, QUADJOULE_EXE, "params", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::close(fds[1]);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
    EXPECT_EQ(WEXITSTATUS(status), 2);
    EXPECT_NE(slurp(err).find("quadjoule: error: stdout: cannot write the output (Broken pipe)"), std::string::npos) << slurp(err);
  }
  // CLI11's errors in the one-line form of every other error, and a command that does not exist named.
  const auto bogus = run_quadjoule("bogus");
  EXPECT_EQ(bogus.exit_code, 2);
  EXPECT_EQ(bogus.output.rfind("quadjoule: error: unknown command 'bogus'; the commands are params, ", 0), 0u) << bogus.output;
  for (const std::string args : {"sim --dt -1", "sim --bogus", "plan --tf", "", "track --preset fast", "bogus --out x"}) {
    const auto r = run_quadjoule(args);
    EXPECT_EQ(r.exit_code, 2) << args << ": " << r.output;
    EXPECT_EQ(r.output.rfind("quadjoule: error: ", 0), 0u) << args << ": " << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << args << ": " << r.output;
  }
}

TEST(Cli, InputsOnceAcceptedSilentlyAreRefusedInOneLineBeforeAnyWork) {
  ScratchDir dir("silently-accepted");
  const auto plan = dir.path / "plan";
  ASSERT_EQ(run_quadjoule("plan --tolerance 1e-2 --out " + plan.string()).exit_code, 0);
  const auto ts = dir.path / "ts.yaml";
  write_text(ts, "Ts: 0.0001\n");  // the documented minimum, but not a multiple of the 1 ms plant step
  const auto same = dir.path / "same.yaml";
  write_text(same, "start: [1, 2, 3]\ngoal: [1, 2, 3]\n");
  // plan_trajectory.json with a wind no mission may have (1e6 m/s flew into NaN in track.csv).
  std::string text = slurp(plan / "plan_trajectory.json");
  const auto at = text.find("\"wind_mps\":[0.0,0.0,0.0]");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 24, "\"wind_mps\":[1e6,0.0,0.0]");
  std::filesystem::create_directories(dir.path / "windy");
  write_text(dir.path / "windy" / "plan_trajectory.json", text);
  const auto fine = dir.path / "fine.yaml";
  write_text(fine, "Ts: 0.0001\n");
  const auto origin = dir.path / "origin.yaml";
  write_text(origin, "origin: [47.3977, 8.5456, 488]\n");
  std::filesystem::create_directories(dir.path / "a_directory");
  const auto out = dir.path / "out" / "deep";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"plan --sweep-tf 1:1e5:2", "--sweep-tf: '1:1e5:2' is not A:B:N with 0 < A <= B <= 3600 [s]"},
      {"run --mission " + same.string(), same.string() + ": goal: the route from the start has no length (0 m); run's compare/ needs one to fly"},
      // 6 M rows of Ts = 0.1 ms over 600 s of extra time: refused before the flight (it ran out of memory)
      {"track --plan " + plan.string() + " --controller " + fine.string() + " --plant-dt 1e-5 --max-extra-time 600",
       "Ts 0.0001 s over the plan's "},
      // --export-qgc onto what a rename would replace, or onto the plan set's own file, before the solve
      {"plan --mission " + origin.string() + " --export-qgc /dev/null", "--export-qgc /dev/null: is a device or special file, not a regular file"},
      {"plan --mission " + origin.string() + " --export-qgc " + (dir.path / "a_directory").string(), "a_directory: is a directory, not a regular file"},
      {"plan --mission " + origin.string() + " --export-qgc " + (out / "plan.json").string(), "plan.json: is the plan set's own plan.json in --out"},
      {"plan --mission " + origin.string() + " --export-qgc " + (dir.path / "nowhere" / "m.plan").string(), "nowhere does not exist"},
      {"track --plan " + plan.string() + " --controller " + ts.string(), ts.string() + ": Ts: 0.0001 s is not a whole number of plant steps of 0.001 s"},
      {"mc -n 1 --plan " + plan.string() + " --controller " + ts.string(), ts.string() + ": Ts: 0.0001 s is not a whole number of plant steps"},
      {"plan --sweep-tf 3:4:2:99", "--sweep-tf: '3:4:2:99' is not A:B:N"},
      {"mc -n 3 --replay 5 --plan " + plan.string(), "mc: --replay 5: the table has runs 0 to 2 (-n 3)"},
      {"compare --mission " + same.string(), same.string() + ": goal: the route from the start has no length (0 m)"},
      {"track --plan " + (dir.path / "windy").string(), "plan_trajectory.json: wind_mps: |wind| = 1e+06 m/s; at most 30 m/s"}};
  for (const auto& [args, why] : cases) {
    const auto r = run_quadjoule(args + " --out " + out.string());
    EXPECT_EQ(r.exit_code, 2) << args << ": " << r.output;
    EXPECT_EQ(r.output.rfind("quadjoule: error: ", 0), 0u) << args << ": " << r.output;
    EXPECT_NE(r.output.find(why), std::string::npos) << args << ": " << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << args << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(dir.path / "out")) << args << ": nothing written, no parent made";
  }
}

TEST(Cli, AnExportIntoOutIsAFileOfThePlanSetAndAReportNeverReplacesItsInput) {
  ScratchDir dir("export-report");
  const auto origin = dir.path / "origin.yaml";
  write_text(origin, "origin: [47.3977, 8.5456, 488]\n");
  const auto plan = dir.path / "p";
  const auto made = run_quadjoule("plan --tolerance 1e-2 --mission " + origin.string() + " --export-qgc " + (plan / "mission.plan").string() + " --out " + plan.string());
  ASSERT_EQ(made.exit_code, 0) << made.output;
  const nlohmann::json manifest = qjtest::read_json(plan / "manifest.json");
  EXPECT_TRUE(manifest["files"].contains("mission.plan")) << manifest.dump();
  // report --out onto its input replaced the input's manifest (a run tree then read as mixed)
  const std::string before = slurp(plan / "manifest.json");
  const auto onto = run_quadjoule("report " + plan.string() + " --out " + plan.string());
  EXPECT_EQ(onto.exit_code, 2) << onto.output;
  EXPECT_NE(onto.output.find("is its input: the report would replace the outputs it reads"), std::string::npos) << onto.output;
  EXPECT_EQ(slurp(plan / "manifest.json"), before);
  const auto other = dir.path / "other";
  ASSERT_EQ(run_quadjoule("plan --tolerance 1e-2 --out " + other.string()).exit_code, 0);
  const auto over = run_quadjoule("report " + plan.string() + " --out " + other.string());
  EXPECT_EQ(over.exit_code, 2) << over.output;
  EXPECT_NE(over.output.find("holds another command's outputs (plan.json)"), std::string::npos) << over.output;
  // A plan directory without its plan.json is flown with the energy comparison left out (it said
  // "+inf% vs plan", and track.json a ratio of 0).
  std::filesystem::create_directories(dir.path / "bare");
  std::filesystem::copy_file(plan / "plan_trajectory.json", dir.path / "bare" / "plan_trajectory.json");
  const auto flown = run_quadjoule("track --plan " + (dir.path / "bare").string() + " --out " + (dir.path / "t").string());
  EXPECT_EQ(flown.exit_code, 0) << flown.output;
  EXPECT_NE(flown.output.find("(the plan's energy unknown: no plan.json)"), std::string::npos) << flown.output;
  const nlohmann::json track = qjtest::read_json(dir.path / "t" / "track.json");
  EXPECT_TRUE(track["energy_plan_J"].is_null());
  EXPECT_TRUE(track["energy_ratio"].is_null());
}

TEST(Cli, AnEventGoalInsideAnObstacleGrownByTheMarginsClearanceIsRefusedBeforeTheFlight) {
  // The same point as the mission's goal is refused by plan; as an event goal it flew 18.5 s, then exit 4.
  ScratchDir dir("event-clearance");
  const auto m = dir.path / "m.yaml";
  write_text(m, "goal: [10, 25, 15]\nuncertainty: {wind: 1, clearance: 1.0}\nspheres:\n  - {center: [0, 20, 10], radius: 2}\n"
                "events: [{t: 1.5, goal: [0, 20, 12.5]}]\n");
  const auto r = run_quadjoule("track --replan --mission " + m.string() + " --out " + (dir.path / "t").string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("infeasible: with the clearance of 1 m for an unknown wind (uncertainty.clearance): events[0].goal (0, 20, 12.5) m is inside sphere obstacle 1"),
            std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "t"));
}

TEST(Output, AnAbandonedSetRemovesTheEmptyParentsItMadeAndNoneThatWereThere) {
  // `plan --out N/deep/o` stopped before its first mesh left N/ and N/deep/.
  ScratchDir dir("abandoned-parents");
  {
    quadjoule::OutputSet set(dir.path / "a" / "b" / "c");
    set.add("x.txt", "1\n");
  }
  EXPECT_FALSE(std::filesystem::exists(dir.path / "a"));
  std::filesystem::create_directories(dir.path / "keep");
  { quadjoule::OutputSet set(dir.path / "keep" / "n" / "m"); }
  EXPECT_TRUE(std::filesystem::exists(dir.path / "keep"));
  EXPECT_FALSE(std::filesystem::exists(dir.path / "keep" / "n"));
  { quadjoule::OutputTree tree(dir.path / "t1" / "t2"); }
  EXPECT_FALSE(std::filesystem::exists(dir.path / "t1"));
  {
    quadjoule::OutputSet set(dir.path / "s1" / "s2");
    set.add("x.txt", "1\n");
    set.commit();
  }
  EXPECT_TRUE(std::filesystem::exists(dir.path / "s1" / "s2" / "x.txt"));
}

TEST(Cli, APlanShortOfTheMeshToleranceSaysSoInOneStderrLineWithJsonToo) {
  // The note went to stdout, and with --json there was none.
  ScratchDir dir("plan-note");
  const auto out = dir.path / "out.json", err = dir.path / "err.txt";
  const std::string cmd = std::string(QUADJOULE_EXE) + " plan --max-mesh-iterations 1 --json --out " + (dir.path / "p").string() + " > " +
                          out.string() + " 2> " + err.string();
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  const nlohmann::json j = qjtest::read_json(out);
  ASSERT_FALSE(j.is_null()) << "stdout is the summary JSON alone";
  EXPECT_EQ(j.value("status", ""), "mesh_tolerance_not_met");
  std::ifstream in(err);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.rfind("quadjoule plan: note: mesh error ", 0), 0u) << text;
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << text;
}

TEST(Cli, AReportDirectoryWithASymbolicLinkLoopIsBadInputNamingTheLink) {
  // It was exit 1, "internal error: filesystem error: status: Too many levels of symbolic links".
  ScratchDir dir("report-link-loop");
  ASSERT_EQ(run_quadjoule("plan --tolerance 1e-2 --out " + (dir.path / "plan").string()).exit_code, 0);
  std::filesystem::create_symlink("b", dir.path / "a");
  std::filesystem::create_symlink("a", dir.path / "b");
  const auto r = run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_EQ(r.output.rfind("quadjoule: error: " + dir.path.string() + "/", 0), 0u) << r.output;
  EXPECT_NE(r.output.find(": Too many levels of symbolic links\n"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "report"));
}
