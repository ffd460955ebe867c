// Reports: the figures exist, are valid PNG and SVG of the promised size, and the page shows each one.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>
#include <vector>
#include <algorithm>
#include <nlohmann/json.hpp>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/report/report.hpp"
#include "test_util.hpp"

namespace {
std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
unsigned be32(const std::string& s, std::size_t at) {
  return (static_cast<unsigned char>(s[at]) << 24) | (static_cast<unsigned char>(s[at + 1]) << 16) |
         (static_cast<unsigned char>(s[at + 2]) << 8) | static_cast<unsigned char>(s[at + 3]);
}
/// A coarse default plan and an 8-run Monte Carlo of it in a 2 m/s wind, under ROOT; the mc directory.
void fly_monte_carlo(const std::filesystem::path& root, std::filesystem::path& mc) {
  const auto plan = root / "plan";
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-4 --out " + plan.string()).exit_code, 0);
  mc = root / "mc";
  ASSERT_EQ(qjtest::run_quadjoule("mc -n 8 --wind 2 --plan " + plan.string() + " --out " + mc.string()).exit_code, 0);
}
}  // namespace

TEST(Report, RunWritesEveryFigureAsPngAndSvgAndThePageShowsThem) {
  qjtest::ScratchDir dir("report");
  const auto out = dir.path / "run";
  const auto r = qjtest::run_quadjoule("run --tolerance 1e-4 --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto rep = qjtest::run_quadjoule("report --json " + out.string());
  ASSERT_EQ(rep.exit_code, 0) << rep.output;
  const auto j = nlohmann::json::parse(rep.output);
  const auto figures = j["figures"].get<std::vector<std::string>>();
  for (const char* expected : {"path3d", "position", "velocity", "attitude", "wrench", "rotor_speeds", "power_energy"})
    EXPECT_NE(std::find(figures.begin(), figures.end(), expected), figures.end()) << expected;
  const std::string html = slurp(out / "report" / "index.html");
  for (const auto& f : figures) {
    const std::string png = slurp(out / "report" / (f + ".png"));
    ASSERT_GT(png.size(), 1000u) << f;
    EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << f;
    EXPECT_EQ(png.substr(12, 4), "IHDR") << f;
    EXPECT_EQ(be32(png, 16), static_cast<unsigned>(quadjoule::kFigureWidth)) << f;
    EXPECT_EQ(be32(png, 20), static_cast<unsigned>(quadjoule::kFigureHeight)) << f;
    const std::string svg = slurp(out / "report" / (f + ".svg"));
    EXPECT_NE(svg.find("<svg"), std::string::npos) << f;
    EXPECT_NE(svg.find("width=\"1200\""), std::string::npos) << f;
    EXPECT_NE(svg.find("</svg>"), std::string::npos) << f;
    EXPECT_NE(html.find("src='" + f + ".png'"), std::string::npos) << f;
    EXPECT_NE(html.find("href='" + f + ".svg'"), std::string::npos) << f;
    EXPECT_FALSE(std::filesystem::exists(out / "report" / (f + ".png.tmp")));
  }
  EXPECT_NE(html.find("rms_pos_err_m"), std::string::npos);  // in the details
  // The summary a person reads first: the plan with units, one row per flight against it in plain names.
  const std::size_t summary = html.find("<h2>Flights against the plan</h2>"), details = html.find("<h2>Details</h2>");
  ASSERT_NE(summary, std::string::npos);
  ASSERT_NE(details, std::string::npos);
  EXPECT_LT(summary, html.find("<h2>Figures</h2>"));
  EXPECT_LT(html.find("<h2>Plan</h2>"), summary);
  EXPECT_NE(html.find("to (10, 25, 15) m"), std::string::npos);
  for (const char* flight : {"<td>default</td><td><span class='good'>completed</span>", "<td>seed</td><td><span class='bad'>",
                             "<td>sensors</td><td><span class='good'>completed</span>"})
    EXPECT_NE(html.find(flight), std::string::npos) << flight;
  EXPECT_EQ(html.substr(0, details).find("rms_pos_err_m"), std::string::npos) << "a JSON key in the summary";
  EXPECT_NE(html.find("name='viewport'"), std::string::npos);
  EXPECT_EQ(html.find(dir.path.string()), std::string::npos) << "the page shows an absolute path";
  // run made its own report in a staging directory: what it published names the published files (its
  // figures.gp runs again where it is), and nothing of the staging is left.
  const std::string script = slurp(out / "report" / "figures.gp");
  EXPECT_EQ(script.find(".staging."), std::string::npos);
  EXPECT_NE(script.find((out / "plan" / "plan.csv").string()), std::string::npos);
  for (const auto& e : std::filesystem::recursive_directory_iterator(out)) EXPECT_EQ(e.path().string().find(".staging."), std::string::npos) << e.path();
  // A run stopped by Ctrl-C (here in its comparison) leaves the earlier run's outputs as they were.
  const std::string before = slurp(out / "run.json");
  const std::string cmd = "(" + std::string(QUADJOULE_EXE) + " run --tolerance 1e-4 --out " + out.string() + " > " + (dir.path / "log.txt").string() +
                          " 2>&1 & pid=$!; sleep 3; kill -INT $pid; wait $pid; echo $? > " + (dir.path / "rc").string() + ")";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string log = slurp(dir.path / "log.txt");
  EXPECT_EQ(std::stoi(slurp(dir.path / "rc")), 130) << log;
  EXPECT_NE(log.find("quadjoule run: interrupted; nothing written"), std::string::npos) << log;
  EXPECT_EQ(slurp(out / "run.json"), before);
  for (const auto& e : std::filesystem::directory_iterator(out)) EXPECT_EQ(e.path().string().find(".staging."), std::string::npos) << e.path();
  // A run killed while it published its tree, before its plan/ was in place: its manifest lists a plan
  // that is not there, and the report says so rather than draw the flights without it.
  std::filesystem::rename(out / "plan", dir.path / "plan-aside");
  const auto cut = qjtest::run_quadjoule("report " + out.string());
  EXPECT_EQ(cut.exit_code, 2) << cut.output;
  EXPECT_NE(cut.output.find("plan: missing, and the tree's manifest lists it"), std::string::npos) << cut.output;
}

// A report that fails leaves the earlier report as it was (it used to be written figure by figure).
TEST(Report, AFailedReportLeavesTheEarlierOneAsItWas) {
  qjtest::ScratchDir dir("report-failed");
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-3 --out " + dir.path.string()).exit_code, 0);
  ASSERT_EQ(qjtest::run_quadjoule("report " + dir.path.string()).exit_code, 0);
  const std::string index = slurp(dir.path / "report" / "index.html");
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path / "report")) ++files;
  (void)dir.file("track.csv", "t_s,speed\n0,1\n0.1,2\n");  // a flight the figures cannot plot
  (void)dir.file("track.json", "{}\n");
  const auto rep = qjtest::run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(rep.exit_code, 2) << rep.output;
  EXPECT_EQ(slurp(dir.path / "report" / "index.html"), index);
  std::size_t after = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path / "report")) ++after;
  EXPECT_EQ(after, files) << "no file added or left behind";
}

TEST(Report, SweepGetsItsFigure) {
  qjtest::ScratchDir dir("report-sweep");
  ASSERT_EQ(qjtest::run_quadjoule("plan --sweep-tf 3:5:3 --tolerance 1e-3 --out " + dir.path.string()).exit_code, 0);
  const auto rep = qjtest::run_quadjoule("report " + dir.path.string());
  ASSERT_EQ(rep.exit_code, 0) << rep.output;
  EXPECT_TRUE(std::filesystem::exists(dir.path / "report" / "sweep.png"));
  EXPECT_TRUE(std::filesystem::exists(dir.path / "report" / "energy_per_metre.png"));
}

TEST(Report, ACsvWithoutTheColumnsAFigurePlotsIsBadInputNamingFileAndColumn) {
  // Once: a gnuplot error about line 13 of the generated figures.gp, which was left behind.
  qjtest::ScratchDir dir("report-columns");
  (void)dir.file("track.csv", "t_s,speed\n0,1\n0.1,2\n");
  (void)dir.file("track.json", "{}\n");
  const auto rep = qjtest::run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(rep.exit_code, 2) << rep.output;
  EXPECT_NE(rep.output.find("track.csv: no column "), std::string::npos) << rep.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "report")) << "nothing written";
}

TEST(Report, ACsvCutShortIsBadInputNamingFileAndLine) {
  // A real plan.csv cut inside its last row (its writer killed, a full disk): gnuplot drew it as it was.
  qjtest::ScratchDir dir("report-cut");
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-3 --out " + dir.path.string()).exit_code, 0);
  std::string text = slurp(dir.path / "plan.csv");
  const std::size_t lines = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
  text.resize(text.size() - 7);  // into the last row's last field
  (void)dir.file("plan.csv", text);
  const auto rep = qjtest::run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(rep.exit_code, 2) << rep.output;
  EXPECT_NE(rep.output.find("plan.csv:" + std::to_string(lines) + ": the last row does not end"), std::string::npos) << rep.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "report")) << "nothing written";
  // Cut at a row's end, the table is whole, but it is not the plan.csv of the set manifest.json lists
  // (what a kill -9 between two renames leaves, or an edit): refused, naming it.
  text.resize(text.rfind('\n') + 1);
  (void)dir.file("plan.csv", text);
  const auto mixed = qjtest::run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(mixed.exit_code, 2) << mixed.output;
  EXPECT_NE(mixed.output.find("plan.csv: its checksum"), std::string::npos) << mixed.output;
  EXPECT_NE(mixed.output.find("files of two runs are mixed"), std::string::npos) << mixed.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "report")) << "nothing written";
  // Without the manifest (files from before it, or put together by hand) the whole table is drawn.
  std::filesystem::remove(dir.path / "manifest.json");
  const auto whole = qjtest::run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(whole.exit_code, 0) << whole.output;
}

TEST(Report, AGnuplotFailureNamesTheInputDirectoryNotTheRemovedStagedScript) {
  // gnuplot failing on inputs that pass every check (here a stand-in gnuplot first on PATH that fails the
  // way gnuplot does, naming its script and a line): the message used to name the staged figures.gp,
  // which the failed report removes.
  qjtest::ScratchDir dir("report-gnuplot-fails");
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-3 --out " + (dir.path / "in").string()).exit_code, 0);
  std::filesystem::create_directories(dir.path / "bin");
  const std::string fake = dir.file("bin/gnuplot", "#!/bin/sh\necho \"\\\"$1\\\" line 3: undefined variable: x\"\nexit 1\n");
  std::filesystem::permissions(fake, std::filesystem::perms::owner_all);
  const std::string cmd = "PATH=" + (dir.path / "bin").string() + ":$PATH " + std::string(QUADJOULE_EXE) + " report " + (dir.path / "in").string() + " 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, pipe)) out += buf;
  const int status = ::pclose(pipe);
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 2) << out;
  EXPECT_NE(out.find("report " + (dir.path / "in").string() + ": gnuplot failed on the figures of its inputs: \"figures.gp\" line 3: undefined variable: x"),
            std::string::npos) << out;
  EXPECT_EQ(out.find(".staging"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "in" / "report")) << "nothing written";
}

TEST(Report, NothingToReportIsBadInput) {
  qjtest::ScratchDir dir("report-empty");
  const auto rep = qjtest::run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(rep.exit_code, 2);
  EXPECT_NE(rep.output.find("no plan.csv, track.csv, sweep.csv, convergence.csv, mc.csv, mc_sweep.csv or compare.json"), std::string::npos) << rep.output;
}

TEST(Report, TheComparisonGetsItsFigures) {
  qjtest::ScratchDir dir("report-compare");
  const auto cmp = qjtest::run_quadjoule("compare --runs 0 --front 2 --tolerance 1e-4 --min-time-tolerance 1e-3 --quiet --out " + dir.path.string());
  ASSERT_EQ(cmp.exit_code, 0) << cmp.output;
  const auto rep = qjtest::run_quadjoule("report " + dir.path.string());
  ASSERT_EQ(rep.exit_code, 0) << rep.output;
  for (const char* fig : {"compare_front", "compare_power", "compare_paths"})
    EXPECT_TRUE(std::filesystem::exists(dir.path / "report" / (std::string(fig) + ".png"))) << fig;
  std::ifstream in(dir.path / "report" / "index.html");
  const std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(html.find("Least energy against the baselines"), std::string::npos);
  // The savings are labelled by the table's row names, as compare prints them.
  EXPECT_NE(html.find("<th>least_energy vs min_snap</th>"), std::string::npos);
  EXPECT_NE(html.find("<th>least_energy_at_T_min_snap vs min_snap</th>"), std::string::npos);
  EXPECT_EQ(html.find("saving vs"), std::string::npos);
}

TEST(Report, TunerConvergenceGetsItsFigure) {
  qjtest::ScratchDir dir("report-tune");
  ASSERT_EQ(qjtest::run_quadjoule("tune --evaluations 32 --random-missions 0 --time-limit 0 --out " + dir.path.string()).exit_code, 0);
  const auto rep = qjtest::run_quadjoule("report " + dir.path.string());
  ASSERT_EQ(rep.exit_code, 0) << rep.output;
  EXPECT_TRUE(std::filesystem::exists(dir.path / "report" / "tune_convergence.png"));
  EXPECT_NE(slurp(dir.path / "report" / "index.html").find("best_objective"), std::string::npos);
}

TEST(Report, MonteCarloGetsItsHistogramsAndTheDeviationAgainstTheWind) {
  qjtest::ScratchDir dir("report-mc");
  std::filesystem::path mc;
  ASSERT_NO_FATAL_FAILURE(fly_monte_carlo(dir.path, mc));
  const auto rep = qjtest::run_quadjoule("report " + mc.string());
  ASSERT_EQ(rep.exit_code, 0) << rep.output;
  for (const char* fig : {"mc_histograms", "mc_deviation_wind"}) {
    const std::string png = slurp(mc / "report" / (std::string(fig) + ".png"));
    ASSERT_GT(png.size(), 1000u) << fig;
    EXPECT_EQ(be32(png, 16), static_cast<unsigned>(quadjoule::kFigureWidth)) << fig;
    EXPECT_NE(slurp(mc / "report" / "index.html").find("src='" + std::string(fig) + ".png'"), std::string::npos) << fig;
  }
}

TEST(Report, TheCompletionHistogramCountsEveryCompletedRunOnce) {
  // Runs that never completed (completion_time_s -1) used to enter the histogram as NaN, which splits the
  // data for gnuplot: `smooth frequency` then summed each piece apart, drawing overlaid bars with a tenth
  // of the counts. The binned table gnuplot computes from the report's own plot line must hold each bin
  // once and count exactly the completed runs.
  qjtest::ScratchDir dir("report-mc-hist");
  std::filesystem::path mc;
  ASSERT_NO_FATAL_FAILURE(fly_monte_carlo(dir.path, mc));
  // Mark runs 1, 2 and 5 as never completed, between completed ones that fall in the same two bins.
  std::ifstream in(mc / "mc.csv");
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  in.close();
  ASSERT_EQ(lines.size(), 9u);
  auto split = [](const std::string& line) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    return f;
  };
  const std::vector<std::string> head = split(lines[0]);
  const auto col = static_cast<std::size_t>(std::find(head.begin(), head.end(), "completion_time_s") - head.begin());
  ASSERT_LT(col, head.size());
  for (const auto& [r, value] : std::vector<std::pair<int, std::string>>{{0, "3.8"}, {1, "-1"}, {2, "-1"}, {3, "3.8"},
                                                                          {4, "4.8"}, {5, "-1"}, {6, "3.8"}, {7, "4.8"}}) {
    std::vector<std::string> f = split(lines[static_cast<std::size_t>(r) + 1]);
    f[col] = value;
    std::string joined;
    for (std::size_t i = 0; i < f.size(); ++i) joined += (i ? "," : "") + f[i];
    lines[static_cast<std::size_t>(r) + 1] = joined;
  }
  {
    std::ofstream out(mc / "mc.csv");
    for (const auto& l : lines) out << l << "\n";
  }
  std::filesystem::remove(mc / "manifest.json");  // an edited table: not the set the manifest lists
  ASSERT_EQ(qjtest::run_quadjoule("report " + mc.string()).exit_code, 0);
  std::ifstream gp(mc / "report" / "figures.gp");
  std::string plot;
  for (std::string line; std::getline(gp, line);)
    if (line.rfind("plot ", 0) == 0 && line.find("completion_time_s") != std::string::npos) {
      plot = line;
      break;
    }
  ASSERT_FALSE(plot.empty());
  const auto table = dir.path / "bins.dat";
  const auto script = dir.path / "bins.gp";
  {
    std::ofstream out(script);
    out << "set datafile separator ','\nset key autotitle columnhead\nset table '" << table.string() << "'\n" << plot << "\nunset table\n";
  }
  ASSERT_EQ(std::system(("gnuplot " + script.string() + " 2>/dev/null").c_str()), 0);
  std::ifstream bins(table);
  double count = 0.0;
  std::set<std::string> seen;
  for (std::string line; std::getline(bins, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    std::string x;
    double y = 0.0;
    ss >> x >> y;
    EXPECT_TRUE(seen.insert(x).second) << "bin " << x << " drawn twice";
    count += y;
  }
  EXPECT_EQ(count, 5.0);
}

TEST(Report, TheRobustnessEnvelopeGetsItsFigure) {
  qjtest::ScratchDir dir("report-envelope");
  const auto plan = dir.path / "plan";
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-4 --out " + plan.string()).exit_code, 0);
  const auto env = dir.path / "env";
  const auto mc = qjtest::run_quadjoule("mc -n 4 --sweep wind=0:6:2 --turbulence light --plan " + plan.string() + " --out " + env.string());
  ASSERT_EQ(mc.exit_code, 0) << mc.output;
  EXPECT_NE(mc.output.find("rate (95 % CI)"), std::string::npos) << mc.output;
  const quadjoule::Table t = quadjoule::read_csv((env / "mc_sweep.csv").string());
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.columns()[0], "wind_mps");
  EXPECT_EQ(t.at(0, 0), 0.0);
  EXPECT_EQ(t.at(1, 0), 6.0);
  EXPECT_EQ(t.at(1, 1), 4.0) << "runs per value";
  const auto rep = qjtest::run_quadjoule("report " + env.string());
  ASSERT_EQ(rep.exit_code, 0) << rep.output;
  const std::string png = slurp(env / "report" / "robustness_envelope.png");
  ASSERT_GT(png.size(), 1000u);
  EXPECT_NE(slurp(env / "report" / "index.html").find("mc_sweep.json"), std::string::npos);
  // A bad sweep is refused before anything flies, and nothing is written.
  for (const char* bad : {"wind=0:12", "speed=0:1:2", "wind=0:40:3", "wind=5:1:3", "wind=0:1:0", "wind=0:nan:3", "mass-scale=0.1:1:2"}) {
    const auto r = qjtest::run_quadjoule(std::string("mc -n 2 --sweep ") + bad + " --plan " + plan.string() + " --out " + (dir.path / "bad").string());
    EXPECT_EQ(r.exit_code, 2) << bad << ": " << r.output;
    EXPECT_NE(r.output.find("--sweep"), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(dir.path / "bad")) << bad;
  }
}

// The report reads summaries other tools (or hand edits) may have written. A key of another type is
// shown as missing; text that is not an object, or a compared row whose name is no name, is bad input
// naming the file; a flight directory's name cannot reach gnuplot as commands (found with
// fuzz_report_json's seeds).
TEST(Report, HostileSummariesAreShownOrRefusedNeverRun) {
  using quadjoule::report_summary_html;
  const std::string html = report_summary_html("track.json", R"({"diverged": "yes", "completed": 1, "energy_J": "x", "replan": 3})", "t.json");
  EXPECT_NE(html.find("never settled at the goal"), std::string::npos) << html;
  EXPECT_NO_THROW(report_summary_html("plan.json", R"({"mission": {"start_m": ["a", 1, 2], "waypoints": "many"}, "nodes": 1e300})", "p.json"));
  EXPECT_NO_THROW(report_summary_html("compare.json", R"({"rows": [{"name": 5, "planned": "true", "plan": []}, 7], "savings": {"a": 1}})", "c.json"));
  EXPECT_EQ(report_summary_html("mc.json", R"({"runs": "<script>", "x<script>": 1})", "m.json").find("<script"), std::string::npos);
  try {
    report_summary_html("plan.json", "[1, 2]", "p.json");
    FAIL() << "an array accepted as plan.json";
  } catch (const quadjoule::InputError& e) {
    EXPECT_STREQ(e.what(), "p.json: not a quadjoule summary: expected a JSON object");
  }

  qjtest::ScratchDir dir("report-hostile");
  ASSERT_EQ(qjtest::run_quadjoule("plan --tolerance 1e-3 --out " + (dir.path / "plan").string()).exit_code, 0);
  ASSERT_EQ(qjtest::run_quadjoule("track --plan " + (dir.path / "plan").string() + " --out " + (dir.path / "t").string()).exit_code, 0);
  const std::string hostile = "track-a';system('touch PWNED');'";
  std::filesystem::rename(dir.path / "t", dir.path / hostile);
  const auto rep = qjtest::run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(rep.exit_code, 0) << rep.output;
  EXPECT_FALSE(std::filesystem::exists(dir.path / "report" / "PWNED"));
  EXPECT_FALSE(std::filesystem::exists("PWNED"));
  EXPECT_NE(slurp(dir.path / "report" / "index.html").find("<td>a_;system(_touch PWNED_);_</td>"), std::string::npos);
  // A newline in a name cannot be quoted for gnuplot at all: refused, naming it.
  std::filesystem::rename(dir.path / hostile, dir.path / "track-a\nsystem('touch PWNED')");
  const auto nl = qjtest::run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(nl.exit_code, 2) << nl.output;
  EXPECT_NE(nl.output.find("a name with a control character cannot go into a figure"), std::string::npos) << nl.output;
  std::filesystem::remove_all(dir.path / "track-a\nsystem('touch PWNED')");

  std::filesystem::create_directories(dir.path / "compare");
  (void)dir.file("compare/compare.csv", "name,duration_s\n");
  (void)dir.file("compare/compare.json", R"({"rows": [{"name": "../../plan/plan", "planned": true, "plan": {"duration_s": 1}}]})");
  const auto bad = qjtest::run_quadjoule("report " + dir.path.string());
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.output.find("compare.json: rows[].name: ../../plan/plan is not a compared trajectory's name"), std::string::npos) << bad.output;
}

// The seed corpora of the JSON fuzz targets (fuzz/corpus/report_json, tune_checkpoint; the crash_* inputs
// broke the readers before) keep the readers' contract in every build: accepted, or one InputError line
// naming the file.
TEST(FuzzRegressions, TheJsonSeedCorporaKeepTheReadersContract) {
  static const char* kinds[] = {"plan.json", "track.json", "mc.json", "mc_sweep.json", "tune.json", "compare.json"};
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(QUADJOULE_SOURCE_DIR) / "fuzz" / "corpus" / "report_json")) {
    const std::string text = slurp(e.path());
    ASSERT_FALSE(text.empty()) << e.path();
    const char* kind = kinds[static_cast<unsigned char>(text[0]) % 6];
    try {
      (void)quadjoule::report_summary_html(kind, std::string_view(text).substr(1), kind);
      EXPECT_EQ(e.path().filename().string().rfind("bad_", 0) == 0 || e.path().filename().string().rfind("valid_", 0) == 0, true) << e.path();
    } catch (const quadjoule::InputError& err) {
      EXPECT_EQ(std::string(err.what()).rfind(kind, 0), 0u) << err.what();
      EXPECT_EQ(std::string(err.what()).find('\n'), std::string::npos) << err.what();
      EXPECT_NE(e.path().filename().string().rfind("valid_", 0), 0u) << e.path() << ": " << err.what();
    }
    ++files;
  }
  EXPECT_GE(files, 10);
}
