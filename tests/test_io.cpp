// Parameter files, CSV reading/writing and atomic output; regressions found by fuzzing the readers.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/mission.hpp"
#include "test_util.hpp"

using namespace quadjoule;

namespace {
std::string message_of(const std::string& yaml) {
  try {
    parse_params(yaml, "p.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}
}  // namespace

TEST(ParamsYaml, OverridesASubsetAndKeepsTheRest) {
  const Params p = parse_params("vehicle:\n  mass: 0.8\nmotor:\n  kv: 1000\nactuator:\n  model: ideal\n", "p.yaml");
  EXPECT_DOUBLE_EQ(p.vehicle.mass, 0.8);
  EXPECT_DOUBLE_EQ(p.motor.kv, 1000.0);
  EXPECT_EQ(p.actuator.model, ActuatorModel::Ideal);
  EXPECT_DOUBLE_EQ(p.vehicle.Ix, VehicleParams{}.Ix);
}

TEST(ParamsYaml, EmptyFileGivesDefaults) {
  const Params p = parse_params("", "p.yaml");
  EXPECT_DOUBLE_EQ(p.hover_power(), Params{}.hover_power());
}

TEST(ParamsYaml, RoundTripsThroughPrintedYaml) {
  Params p;
  p.vehicle.mass = 0.75;
  p.motor.load_torque_coeff = 3e-7;
  const Params q = parse_params(params_to_yaml(p), "printed");
  EXPECT_NEAR(q.vehicle.mass, 0.75, 1e-12);
  EXPECT_NEAR(q.load_torque_coeff(), 3e-7, 1e-16);
  EXPECT_NEAR(q.hover_power(), p.hover_power(), 1e-6);
}

TEST(ParamsYaml, RejectionsNameFileLineKeyAndValue) {
  EXPECT_EQ(message_of("vehicle:\n  mass: -1\n"), "p.yaml:2: vehicle.mass: value -1 must be > 0");
  EXPECT_EQ(message_of("vehicle:\n  masss: 1\n"), "p.yaml:2: vehicle.masss: unknown key");
  EXPECT_EQ(message_of("wheels: 4\n"), "p.yaml:1: wheels: unknown key");
  EXPECT_EQ(message_of("vehicle:\n  Ix: abc\n"), "p.yaml:2: vehicle.Ix: expected a number, got 'abc'");
  EXPECT_EQ(message_of("vehicle:\n  Iz: -0.006\n"), "p.yaml:2: vehicle.Iz: value -0.006 must be > 0");
  EXPECT_EQ(message_of("vehicle:\n  cT: .nan\n"), "p.yaml:2: vehicle.cT: value .nan is not finite");
  EXPECT_EQ(message_of("motor:\n  resistance: .inf\n"), "p.yaml:2: motor.resistance: value .inf is not finite");
  EXPECT_EQ(message_of("vehicle:\n  rotor_speed_min: 900\n  rotor_speed_max: 800\n"),
            "p.yaml:2: vehicle.rotor_speed_min: rotor_speed_min 900 must be below rotor_speed_max 800");
  EXPECT_EQ(message_of("vehicle: 3\n"), "p.yaml:1: vehicle: expected a map");
  EXPECT_EQ(message_of("actuator:\n  model: magic\n"), "p.yaml:2: actuator.model: value 'magic' is not one of: lag, ideal");
  EXPECT_EQ(message_of("vehicle:\n  mass: [1, 2]\n"), "p.yaml:2: vehicle.mass: expected a number");
  EXPECT_NE(message_of("vehicle:\n  mass: 40\n").find("hover speed"), std::string::npos);
  EXPECT_NE(message_of("vehicle: [\n").find("YAML syntax error"), std::string::npos);
}

TEST(ParamsYaml, BatteryNumbersNoPackHasAreRefusedWithKeyAndValue) {
  // A capacity of 1e-300 mAh was taken, and the battery line printed a 390-character percentage.
  EXPECT_EQ(message_of("battery: {capacity: 1e-300}\n"), "p.yaml:1: battery.capacity: value 1e-300 must be in [10, 1000000] mAh");
  EXPECT_EQ(message_of("battery:\n  capacity: 2e6\n"), "p.yaml:2: battery.capacity: value 2e6 must be in [10, 1000000] mAh");
  EXPECT_EQ(message_of("battery:\n  internal_resistance: 1e300\n"),
            "p.yaml:2: battery.internal_resistance: value 1e300 must be in [0, 10] ohm");
  EXPECT_EQ(message_of("battery:\n  cutoff_voltage: 1e-300\n"), "p.yaml:2: battery.cutoff_voltage: value 1e-300 must be in [0.5, 100] V");
  EXPECT_EQ(message_of("battery:\n  ocv_curve: [1e-300, 2e-300, 3e-300, 4e-300, 5e-300, 6e-300, 7e-300, 8e-300, 9e-300, 1e-299, 2e-299]\n"),
            "p.yaml:2: battery.ocv_curve: value 1e-300 at 0 %: the voltages must be in [0.5, 100] V and increasing");
  EXPECT_EQ(message_of("battery:\n  ocv_curve: [3, 3.1, 3.2, 3.3, 3.4, 3.5, 3.6, 3.7, 3.8, 3.9, 1e300]\n"),
            "p.yaml:2: battery.ocv_curve: value 1e+300 at 100 %: the voltages must be in [0.5, 100] V and increasing");
  EXPECT_EQ(message_of("battery:\n  cells: 25\n"), "p.yaml:2: battery.cells: value 25 must be in [1, 24]");
  // The ends of each range are packs.
  EXPECT_EQ(message_of("battery: {capacity: 10, internal_resistance: 10, cutoff_voltage: 0.5}\n"), "(no error)");
  EXPECT_EQ(message_of("battery: {capacity: 1000000, internal_resistance: 0, cells: 24}\n"), "(no error)");
  // Parameters built in code are held to the same ranges.
  Params p;
  p.battery.capacity = 1e-300;
  try {
    validate_params(p, "code");
    ADD_FAILURE() << "capacity 1e-300 accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "code: battery.capacity: value 1e-300 must be in [10, 1000000] mAh");
  }
}

TEST(Output, AtomicWriteLeavesNoTemporary) {
  qjtest::ScratchDir dir("atomic");
  const auto target = dir.path / "a.csv";
  write_file_atomic(target, "x\n1\n");
  write_file_atomic(target, "x\n2\n");
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path)) ++n;
  EXPECT_EQ(n, 1u);
  EXPECT_THROW(write_file_atomic(dir.path / "missing" / "a.csv", "x"), IoError);
}

TEST(Output, AFullDiskIsReportedWithItsErrnoAndLeavesNothing) {
  // The temporary name made a link to /dev/full: every write fails with ENOSPC, as on a full disk.
  if (!std::filesystem::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  qjtest::ScratchDir dir("full-disk");
  const auto target = dir.path / "plan.csv";
  const auto tmp = std::filesystem::path(target.string() + ".tmp." + std::to_string(::getpid()));
  std::filesystem::create_symlink("/dev/full", tmp);
  try {
    write_file_atomic(target, std::string(100000, 'x'));
    FAIL() << "a write to a full disk succeeded";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("write failed: No space left on device"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(target));
  EXPECT_FALSE(std::filesystem::is_symlink(tmp)) << "the temporary is removed";
}

TEST(Output, AStreamedFileIsPublishedWithTheSetOrNotAtAll) {
  qjtest::ScratchDir dir("output-stream");
  const auto d = dir.path / "out";
  const std::string row(1000, 'r');
  {
    OutputSet set(d);
    const std::size_t f = set.open("rows.csv");
    set.append(f, "header\n");
    for (int i = 0; i < 200; ++i) set.append(f, row + "\n");  // past the 64 kB buffer, so part is on disk
    EXPECT_FALSE(std::filesystem::exists(d / "rows.csv")) << "not before the commit";
    set.add("summary.json", "{}");
    set.commit();
  }
  const std::string text = read_text_file((d / "rows.csv").string());
  EXPECT_EQ(text.size(), 7u + 200u * 1001u);
  EXPECT_EQ(text.substr(0, 7), "header\n");
  {
    // Abandoned half way (the command failed): the published file stays as it was, no temporary left.
    OutputSet set(d);
    const std::size_t f = set.open("rows.csv");
    for (int i = 0; i < 100; ++i) set.append(f, "other\n" + row);
  }
  EXPECT_EQ(read_text_file((d / "rows.csv").string()), text);
  for (const auto& e : std::filesystem::directory_iterator(d))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
  // A full disk under a streamed file: the error names it and errno, and nothing is published.
  if (std::filesystem::exists("/dev/full")) {
    // The temporary name made a link to /dev/full first: every write fails with ENOSPC.
    const auto tmp = std::filesystem::path((d / "full.csv").string() + ".tmp." + std::to_string(::getpid()));
    std::filesystem::create_symlink("/dev/full", tmp);
    OutputSet set(d);
    const std::size_t f = set.open("full.csv");
    try {
      for (int i = 0; i < 100; ++i) set.append(f, row);
      set.commit();
      FAIL() << "a streamed write to a full disk succeeded";
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find("No space left on device"), std::string::npos) << e.what();
    }
  }
  EXPECT_FALSE(std::filesystem::exists(d / "full.csv"));
  for (const auto& e : std::filesystem::directory_iterator(d))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << "the temporary is removed: " << e.path();
}

TEST(Output, AnOutputSetSweepsTheTemporariesADeadWriterLeft) {
  qjtest::ScratchDir dir("output-sweep");
  const auto d = dir.path / "out";
  std::filesystem::create_directories(d);
  // A writer killed between its writes and its renames: its process id above any pid_max, so it
  // cannot run. Beside it, a temporary of this (live) process, a file merely named alike, and a set file.
  write_file_atomic(d / "plan.csv", "t_s\n0\n");
  write_file_atomic(d / "plan.csv.tmp.4194305", "t_s\n0\n0.01\n");
  const std::string own = fmt::format("plan.json.tmp.{}", static_cast<long>(::getpid()));
  write_file_atomic(d / own, "{}");
  write_file_atomic(d / "notes.tmp.txt", "kept");
  {
    OutputSet set(d);
    EXPECT_FALSE(std::filesystem::exists(d / "plan.csv.tmp.4194305")) << "the dead writer's temporary is swept";
    EXPECT_TRUE(std::filesystem::exists(d / own)) << "a live process's temporary is left alone";
    EXPECT_TRUE(std::filesystem::exists(d / "notes.tmp.txt"));
    EXPECT_TRUE(std::filesystem::exists(d / "plan.csv"));
  }
}

TEST(Output, AnOutputSetIsPublishedWholeOrNotAtAll) {
  qjtest::ScratchDir dir("output-set");
  const auto d = dir.path / "out";
  const auto read = [](const std::filesystem::path& p) { return read_text_file(p.string()); };
  {
    OutputSet first(d);
    first.add("a.txt", "a1");
    first.add("b.txt", "b1");
    first.commit();
  }
  EXPECT_EQ(read(d / "a.txt"), "a1");
  {
    // Staged but not committed (the command failed or stopped after its first file): the old set stays,
    // and no temporary is left.
    OutputSet second(d);
    second.add("a.txt", "a2");
  }
  EXPECT_EQ(read(d / "a.txt"), "a1");
  EXPECT_EQ(read(d / "b.txt"), "b1");
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(d), std::filesystem::directory_iterator()), 3) << "a.txt, b.txt, manifest.json";
  {
    OutputSet third(d);
    third.add("a.txt", "a3");
    third.remove("b.txt");
    third.commit();
  }
  EXPECT_EQ(read(d / "a.txt"), "a3");
  EXPECT_FALSE(std::filesystem::exists(d / "b.txt"));
  // A set that wrote nothing into a directory it created leaves no empty directory behind.
  { OutputSet abandoned(dir.path / "never"); }
  EXPECT_FALSE(std::filesystem::exists(dir.path / "never"));
}

// run and report publish whole directories (plan/, track-*/, gnuplot's figures): an OutputTree replaces
// each entry it made, deletes the earlier run's entries it did not make, and an abandoned tree leaves
// everything as it was (report and run once wrote file by file, and a failure left a mixed directory).
TEST(Output, AnOutputTreeIsPublishedWholeOrNotAtAll) {
  qjtest::ScratchDir dir("output-tree");
  const auto d = dir.path / "out";
  const auto read = [](const std::filesystem::path& p) { return read_text_file(p.string()); };
  const auto entries = [](const std::filesystem::path& p) {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(p)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  };
  {
    OutputTree first(d);
    OutputSet plan(first.staging() / "plan");
    plan.add("plan.json", "p1");
    plan.commit();
    write_file_atomic(first.staging() / "run.json", "r1");
    write_file_atomic(first.staging() / "extra.txt", "e1");
    first.commit();
  }
  EXPECT_EQ(entries(d), (std::vector<std::string>{"extra.txt", "manifest.json", "plan", "run.json"}));
  EXPECT_EQ(read(d / "plan" / "plan.json"), "p1");
  {
    // Abandoned after writing (the command failed or was stopped): nothing of it shows.
    OutputTree second(d);
    write_file_atomic(second.staging() / "run.json", "r2");
  }
  EXPECT_EQ(entries(d), (std::vector<std::string>{"extra.txt", "manifest.json", "plan", "run.json"}));
  EXPECT_EQ(read(d / "run.json"), "r1");
  // What a kill -9 leaves (a staging directory, an entry set aside) goes with the next run that holds the lock.
  std::filesystem::create_directories(d / ".staging.99999999" / "plan");
  write_file_atomic(d / ".old.99999999.run.json", "old");
  {
    OutputTree third(d);
    ensure_directory(third.staging() / "plan");
    write_file_atomic(third.staging() / "plan" / "other.json", "p3");
    write_file_atomic(third.staging() / "run.json", "r3");
    third.remove("extra.txt");
    third.remove("never-there.txt");
    EXPECT_THROW(OutputTree fourth(d), IoError);  // locked while the third one writes
    third.commit();
  }
  EXPECT_EQ(entries(d), (std::vector<std::string>{"manifest.json", "plan", "run.json"}));
  EXPECT_EQ(entries(d / "plan"), (std::vector<std::string>{"other.json"})) << "an entry is replaced whole";
  EXPECT_EQ(read(d / "run.json"), "r3");
  { OutputTree abandoned(dir.path / "never"); }
  EXPECT_FALSE(std::filesystem::exists(dir.path / "never"));
}

TEST(Output, ASecondRunOnTheSameDirectoryIsRefusedWhileTheFirstHoldsIt) {
  qjtest::ScratchDir dir("output-lock");
  OutputSet first(dir.path / "out");
  try {
    OutputSet second(dir.path / "out");
    FAIL() << "two output sets on one directory";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("another quadjoule run is writing to this directory"), std::string::npos) << e.what();
  }
  first.add("x.txt", "x");
  first.commit();
  EXPECT_TRUE(std::filesystem::exists(dir.path / "out" / "x.txt"));
}

/// What opening an output set (tree: an output tree) on `dir` throws, "" when it opens.
std::string output_refusal(const std::filesystem::path& dir, bool tree = false) {
  try {
    if (tree) {
      OutputTree t(dir);
    } else {
      OutputSet s(dir);
    }
  } catch (const IoError& e) {
    return e.what();
  }
  return "";
}

TEST(Output, AFileOfAnotherRunBesideASetsManifestIsRefusedAndOneItDoesNotListPasses) {
  qjtest::ScratchDir dir("output-manifest");
  const auto d = dir.path / "out";
  {
    OutputSet set(d);
    set.add("a.csv", "t_s\n1\n");
    const std::size_t s = set.open("b.csv");
    set.append(s, "t_s\n");
    set.append(s, "2\n");
    set.commit();
  }
  const nlohmann::json m = nlohmann::json::parse(read_text_file((d / "manifest.json").string()));
  EXPECT_EQ(m["files"]["a.csv"], fnv1a64_hex("t_s\n1\n"));
  EXPECT_EQ(m["files"]["b.csv"], fnv1a64_hex("t_s\n2\n")) << "a streamed file's checksum is that of all it appended";
  EXPECT_EQ(m["set_id"].get<std::string>().size(), 16u);
  EXPECT_NO_THROW(check_in_set(d / "a.csv", "t_s\n1\n"));
  // What a kill -9 between the renames leaves: a new a.csv beside the old manifest.
  try {
    check_in_set(d / "a.csv", "t_s\n3\n");
    FAIL() << "a file of another run accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("a.csv: its checksum"), std::string::npos) << what;
    EXPECT_NE(what.find("files of two runs are mixed"), std::string::npos) << what;
  }
  EXPECT_NO_THROW(check_in_set(d / "notes.txt", "anything")) << "a file the manifest does not list";
  EXPECT_NO_THROW(check_in_set(dir.path / "loose.csv", "x")) << "a directory without a manifest";
  {  // a second set in the same directory keeps the entries of the files it leaves alone
    OutputSet set(d);
    set.add("c.csv", "t_s\n4\n");
    set.remove("b.csv");
    set.commit();
  }
  const nlohmann::json m2 = nlohmann::json::parse(read_text_file((d / "manifest.json").string()));
  EXPECT_EQ(m2["files"].size(), 2u);
  EXPECT_EQ(m2["files"]["a.csv"], fnv1a64_hex("t_s\n1\n"));
  EXPECT_TRUE(m2["files"].contains("c.csv"));
  EXPECT_NE(m2["set_id"], m["set_id"]);
}

TEST(Output, ATreeWhoseEntriesAreMissingOrAnotherRunsIsRefusedForTheEntriesTheReaderReads) {
  qjtest::ScratchDir dir("output-tree-manifest");
  const auto d = dir.path / "run";
  const auto set_in = [](const std::filesystem::path& p, const std::string& text) {
    OutputSet set(p);
    set.add("track.csv", text);
    set.commit();
  };
  {
    OutputTree tree(d);
    set_in(tree.staging() / "plan", "p1");
    set_in(tree.staging() / "track-default", "t1");
    ensure_directory(tree.staging() / "notes");  // a directory without a manifest of its own
    write_file_atomic(tree.staging() / "run.json", "r1");
    tree.commit();
  }
  const nlohmann::json m = nlohmann::json::parse(read_text_file((d / "manifest.json").string()));
  EXPECT_EQ(m["sets"]["plan"], nlohmann::json::parse(read_text_file((d / "plan" / "manifest.json").string()))["set_id"]);
  EXPECT_EQ(m["sets"]["notes"], "");
  EXPECT_EQ(m["files"]["run.json"], fnv1a64_hex("r1"));
  EXPECT_NO_THROW(check_in_set(d / "run.json", "r1")) << "the tree's files are checked as a set's are";
  const auto tracks = [](const std::string& name) { return name == "plan" || name.rfind("track", 0) == 0; };
  EXPECT_NO_THROW(check_tree(d, tracks));
  const auto refusal = [&] {
    try {
      check_tree(d, tracks);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  // What a kill -9 during a later run's commit leaves: its track beside this run's manifest...
  std::filesystem::rename(d / "track-default", dir.path / "kept");
  set_in(d / "track-default", "t2");
  EXPECT_NE(refusal().find("track-default: holds set"), std::string::npos) << refusal();
  EXPECT_NE(refusal().find("the outputs of two runs are mixed"), std::string::npos) << refusal();
  std::filesystem::remove_all(d / "track-default");
  // ... an entry not yet in place, and one the earlier run left that the manifest does not list.
  EXPECT_NE(refusal().find("track-default: missing, and the tree's manifest lists it"), std::string::npos) << refusal();
  std::filesystem::rename(dir.path / "kept", d / "track-default");
  EXPECT_NO_THROW(check_tree(d, tracks));
  set_in(d / "track-seed", "t0");
  EXPECT_NE(refusal().find("track-seed: not in the tree's manifest"), std::string::npos) << refusal();
  EXPECT_NO_THROW(check_tree(d, [](const std::string& name) { return name == "plan"; })) << "only what the reader reads";
  EXPECT_NO_THROW(check_tree(d / "plan", tracks)) << "an output set's manifest is not a tree's";
  EXPECT_NO_THROW(check_tree(dir.path, tracks)) << "no manifest";
}

TEST(Output, WhileAnotherProcessWritesADirectoryARunInsideOrAboveItIsRefusedAndASiblingIsNot) {
  qjtest::ScratchDir dir("output-tree-lock");
  const std::filesystem::path held = dir.path / "run";
  int ready[2], done[2];
  ASSERT_EQ(::pipe(ready), 0);
  ASSERT_EQ(::pipe(done), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {  // another run: holds `held` until told to stop
    int rc = 1;
    try {
      OutputSet other(held);
      char c = 'r';
      if (::write(ready[1], &c, 1) == 1 && ::read(done[0], &c, 1) == 1) rc = 0;
    } catch (...) {
    }
    ::_exit(rc);
  }
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1);
  const std::string inside = output_refusal(held / "plan");
  EXPECT_NE(inside.find("another quadjoule run is writing to " + std::filesystem::canonical(held).string() + ", which holds this directory"),
            std::string::npos)
      << inside;
  EXPECT_NE(output_refusal(held / "a" / "b", true).find("which holds this directory"), std::string::npos);
  const std::string above = output_refusal(dir.path, true);
  EXPECT_NE(above.find("another quadjoule run is writing to this directory or inside it"), std::string::npos) << above;
  EXPECT_EQ(output_refusal(dir.path / "sibling"), "");
  EXPECT_FALSE(std::filesystem::exists(held / "plan")) << "a refused set removes the directory it created";
  ASSERT_EQ(::write(done[1], &c, 1), 1);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  EXPECT_EQ(output_refusal(held / "plan"), "") << "free once the other run has ended";
  EXPECT_EQ(output_refusal(dir.path, true), "");
  // In one process a set below a tree it holds is its own nesting (`run`'s stages), not a conflict.
  OutputTree tree(dir.path / "mine");
  EXPECT_EQ(output_refusal(tree.staging() / "plan"), "");
  for (const int fd : {ready[0], ready[1], done[0], done[1]}) ::close(fd);
}

TEST(Output, AWriteThatFailsInASetLeavesTheEarlierFilesAsTheyWere) {
  if (!std::filesystem::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  qjtest::ScratchDir dir("output-set-full");
  write_file_atomic(dir.path / "plan.json", "old");
  const auto tmp = std::filesystem::path((dir.path / "plan.csv").string() + ".tmp." + std::to_string(::getpid()));
  {
    OutputSet set(dir.path);
    set.add("plan.json", "new");
    std::filesystem::create_symlink("/dev/full", tmp);
    EXPECT_THROW(set.add("plan.csv", std::string(100000, 'x')), IoError);
  }
  EXPECT_EQ(read_text_file((dir.path / "plan.json").string()), "old");
  EXPECT_FALSE(std::filesystem::exists(dir.path / "plan.csv"));
  EXPECT_FALSE(std::filesystem::is_symlink(tmp));
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path), std::filesystem::directory_iterator()), 1);
}

TEST(Output, ACsvReadsBackAndNonFiniteRaggedOrWordCellsAreRefused) {
  qjtest::ScratchDir dir("csv");
  Table t({"t_s", "x_m"});
  t.add_row({0.0, 1.5});
  t.add_row({0.1, -2.25e-7});
  const auto path = (dir.path / "t.csv").string();
  write_file_atomic(path, t.to_csv());
  const Table r = read_csv(path);
  ASSERT_EQ(r.rows(), 2u);
  EXPECT_EQ(r.columns()[1], "x_m");
  EXPECT_DOUBLE_EQ(r.at(1, 1), -2.25e-7);
  const auto bad = dir.file("bad.csv", "t_s,x_m\n0,1\n0.1,nan\n");
  try {
    read_csv(bad);
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), bad + ":3: column x_m: value nan is not finite");
  }
  const auto ragged = dir.file("ragged.csv", "t_s,x_m\n0,1,2\n");
  EXPECT_THROW(read_csv(ragged), InputError);
  const auto word = dir.file("word.csv", "t_s,x_m\n0,abc\n");
  EXPECT_THROW(read_csv(word), InputError);
}

// --- Regressions from fuzzing the readers (fuzz/, docs/testing.md) ---------------------------------------
// Each input below once escaped as an exception other than InputError (exit code 1 instead of 2), gave a
// message that was not one printable line, or was accepted although it was broken. The inputs are also in
// the seed corpora under fuzz/corpus/.

namespace {
template <typename Read>
std::string rejection(Read&& read) {
  try {
    read();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

// A one-interval hover plan, with `interval` spliced in as the interval's JSON (or the default one).
std::string tiny_plan(const std::string& limit = "4000", const std::string& interval = "") {
  const std::string hover = "[0,0,0,0,0,0,0,0,0,0,0,0,496.4,496.4,496.4,496.4]";
  const std::string iv = interval.empty() ? R"({"t0_s":0,"t1_s":0.5,"state_tau":[-1,1],"states":[)" + hover + "," +
                                                hover + R"(],"control_tau":[-1],"controls":[[0,0,0,0]]})"
                                          : interval;
  return R"({"format":"quadjoule-trajectory-1","control_limit_radps2":)" + limit + R"(,"intervals":[)" + iv + "]}";
}

struct PlanDir {
  qjtest::ScratchDir dir;
  explicit PlanDir(const std::string& name, const std::string& json) : dir(name) {
    (void)dir.file("plan_trajectory.json", json);
    (void)dir.file("plan.json", "{\"energy_J\": 100}\n");  // track reads the plan's energy from here
  }
  /// Runs `quadjoule track` on the plan; a broken plan must stop with exit code 2 before any flight.
  [[nodiscard]] qjtest::CommandResult track(const std::string& extra = "") const {
    return qjtest::run_quadjoule("track --plan " + dir.path.string() + " --max-extra-time 0 --out " +
                                 (dir.path / "out").string() + " " + extra);
  }
};
}  // namespace

TEST(FuzzRegressions, YamlKeysThatAreNoNamesAreInputErrors) {
  // `? {t: 10}` makes a map the key; MapReader::finish converted every key with as<std::string>() and let
  // YAML::TypedBadConversion escape (found by fuzz_params_yaml, fuzz_mission_yaml and fuzz_tune_space_yaml).
  EXPECT_EQ(message_of("? {t: 10}\n"), "p.yaml:1: (top level): a key must be a plain name, not a list, map or null");
  EXPECT_EQ(message_of("vehicle:\n  mass: 0.8\n  ? [a, b]\n  : 1\n"),
            "p.yaml:3: vehicle: a key must be a plain name, not a list, map or null");
  EXPECT_EQ(message_of("motor:\n  ~: 1\n"), "p.yaml:2: motor: a key must be a plain name, not a list, map or null");
  EXPECT_EQ(rejection([] { parse_mission("? t: 10\ntf_max: 5\n", "m.yaml"); }),
            "m.yaml:1: (top level): a key must be a plain name, not a list, map or null");
  EXPECT_EQ(rejection([] { parse_mission("spheres:\n  - {center: [1, 2, 3], radius: 1, ? [x]: 2}\n", "m.yaml"); }),
            "m.yaml:2: spheres[0]: a key must be a plain name, not a list, map or null");
}

TEST(PlanDirectory, AGarbledPlanJsonBesideTheTrajectoryIsBadInputNamingTheFile) {
  for (const char* summary : {"{garbage", "[1, 2]", "{\"energy_J\": \"x\"}", "{\"energy_J\": -5}"}) {
    PlanDir plan("plan-summary", tiny_plan());
    (void)plan.dir.file("plan.json", summary);
    const auto r = plan.track();
    EXPECT_EQ(r.exit_code, 2) << summary << ": " << r.output;
    EXPECT_NE(r.output.find((plan.dir.path / "plan.json").string() + ": "), std::string::npos) << summary << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(plan.dir.path / "out")) << summary;
  }
}

TEST(InputLimits, DeepJsonAndEndlessFilesAreBadInputNotACrash) {
  // 100,000 nested arrays overflowed the JSON parser's stack (SIGSEGV); /dev/zero was read until out of
  // memory (15-19 s, exit 1).
  PlanDir plan("plan-deep", std::string(100000, '[') + std::string(100000, ']'));
  const auto r = plan.track();
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("plan_trajectory.json: nests deeper than 64 levels"), std::string::npos) << r.output;
  // Depth counts brackets outside strings only.
  EXPECT_NO_THROW(check_json_depth("{\"a\": \"" + std::string(1000, '[') + "\"}", "x.json"));
  EXPECT_THROW(check_json_depth(std::string(65, '[') + std::string(65, ']'), "x.json"), InputError);
  if (std::filesystem::exists("/dev/zero")) {
    const auto z = qjtest::run_quadjoule("params --params /dev/zero");
    EXPECT_EQ(z.exit_code, 2) << z.output;
    EXPECT_NE(z.output.find("/dev/zero: larger than the 1 MiB an input file may have"), std::string::npos) << z.output;
  }
}

TEST(PlanCliFlags, TfAndSweepTogetherAreRefused) {
  const auto r = qjtest::run_quadjoule("plan --tf 5 --sweep-tf 3:6:2 --out /nonexistent/never");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--tf excludes --sweep-tf"), std::string::npos) << r.output;
}

TEST(YamlFiles, AKeyGivenTwiceIsRefusedWithBothLines) {
  EXPECT_EQ(message_of("vehicle:\n  mass: 0.8\n  mass: 0.9\n"), "p.yaml:3: vehicle.mass: given twice (first on line 2)");
  EXPECT_EQ(rejection([] { parse_mission("goal: [1, 2, 3]\ngoal: [4, 5, 6]\n", "m.yaml"); }),
            "m.yaml:2: goal: given twice (first on line 1)");
  EXPECT_EQ(rejection([] { parse_mission("bounds:\n  rotor_margin: 0.1\n  rotor_margin: 0.2\n", "m.yaml"); }),
            "m.yaml:3: bounds.rotor_margin: given twice (first on line 2)");
}

TEST(MissionFile, YawDeviationBoundIsReadAndCheckedWithItsLine) {
  EXPECT_FALSE(parse_mission("goal: [1, 2, 3]\n", "m.yaml").bounds.yaw_deviation_deg.has_value());
  EXPECT_EQ(parse_mission("bounds:\n  yaw_deviation_deg: 2.5\n", "m.yaml").bounds.yaw_deviation_deg, 2.5);
  const std::string msg = rejection([] { parse_mission("goal: [1, 2, 3]\nbounds:\n  yaw_deviation_deg: -1\n", "m.yaml"); });
  EXPECT_EQ(msg.rfind("m.yaml:3:", 0), 0u) << msg;
  EXPECT_NE(msg.find("yaw_deviation_deg"), std::string::npos) << msg;
}

TEST(FuzzRegressions, MessagesStayOnePrintableLine) {
  // Keys, values and CSV fields were echoed raw: a newline split the message, a NUL cut it short.
  EXPECT_EQ(message_of("vehicle:\n  \"ma\\nss\": 1\n"), "p.yaml:2: vehicle.ma\\nss: unknown key");
  EXPECT_EQ(message_of("actuator:\n  model: \"l\\tag\\u0001\"\n"),
            "p.yaml:2: actuator.model: value 'l\\tag\\x01' is not one of: lag, ideal");
  EXPECT_EQ(std::string(InputError("a\nb\r\x7f").what()), "a\\nb\\r\\x7f");
  // A runaway value is cut to 60 bytes.
  EXPECT_EQ(message_of("vehicle:\n  Ix: " + std::string(500, 'a') + "\n"),
            "p.yaml:2: vehicle.Ix: expected a number, got '" + std::string(60, 'a') + "...'");
  EXPECT_EQ(input_excerpt("\xc3\xa9\xc3\xa9", 3), "\xc3\xa9...");  // never inside a UTF-8 character
  const std::string nul_csv = std::string("t_s,x\0y\n0,ab\x1b", 13);
  EXPECT_EQ(rejection([&] { parse_csv(nul_csv, "d.csv"); }), "d.csv:2: column x\\x00y: 'ab\\x1b' is not a number");
}

TEST(FuzzRegressions, ParametersThatOverflowTheMotorPowerAreRejected) {
  // Finite, positive values whose power polynomial is infinite were accepted (kv 1e300: 1/KT^2 = inf).
  EXPECT_EQ(message_of("motor:\n  kv: 1e300\n").rfind("p.yaml: motor: power coefficient c1 = inf is not finite (resistance 0.2, kv 1e+300,", 0), 0u)
      << message_of("motor:\n  kv: 1e300\n");
  EXPECT_NE(message_of("motor:\n  resistance: 1e308\n").find("motor: power coefficient c1 = inf is not finite"), std::string::npos);
  EXPECT_NE(message_of("motor:\n  load_torque_coeff: 1e200\n").find("is not finite"), std::string::npos);
  EXPECT_EQ(message_of("motor:\n  kv: 2000\n  resistance: 0.5\n"), "(no error)");
}

TEST(FuzzRegressions, FromTextReadersMatchTheFileReaders) {
  qjtest::ScratchDir dir("from-text");
  const std::string csv = "# profile\nt,O1,O2,O3,O4\r\n0, 500, 500, 500, 500\r\n\r\n1, 510, 490, 510, 490\r\n";
  const Table a = read_csv(dir.file("p.csv", csv));
  const Table b = parse_csv(csv, "p.csv");
  ASSERT_EQ(a.rows(), 2u);
  ASSERT_EQ(b.rows(), 2u);
  EXPECT_EQ(a.columns(), b.columns());
  EXPECT_DOUBLE_EQ(b.at(1, 2), 490.0);
  EXPECT_EQ(rejection([] { parse_csv("", "e.csv"); }), "e.csv:0: missing CSV header row");
}

TEST(FuzzRegressions, BrokenPlanFilesStopWithExitCode2BeforeFlying) {
  // control_limit_radps2 of the wrong type let nlohmann's type_error escape (exit 1); repeated or
  // out-of-range support points (NaN samples), empty intervals (zero states) and gaps between intervals
  // were accepted and flown.
  const std::string hover = "[0,0,0,0,0,0,0,0,0,0,0,0,496.4,496.4,496.4,496.4]";
  struct Case {
    std::string name, json, expected;
  };
  const std::vector<Case> cases = {
      {"limit-type", tiny_plan("\"x\""), "control_limit_radps2: expected a number, got \"x\""},
      {"limit-sign", tiny_plan("-1"), "control_limit_radps2: value -1 must be > 0"},
      {"tau-repeated",
       tiny_plan("4000", R"({"t0_s":0,"t1_s":0.5,"state_tau":[1,1],"states":[)" + hover + "," + hover +
                             R"(],"control_tau":[-1],"controls":[[0,0,0,0]]})"),
       "intervals[0].state_tau[1]: value 1 must lie in [-1, 1] above the point before it"},
      {"tau-outside",
       tiny_plan("4000", R"({"t0_s":0,"t1_s":0.5,"state_tau":[-1,1],"states":[)" + hover + "," + hover +
                             R"(],"control_tau":[-3],"controls":[[0,0,0,0]]})"),
       "intervals[0].control_tau[0]: value -3 must lie in [-1, 1] above the point before it"},
      {"empty", tiny_plan("4000", R"({"t0_s":0,"t1_s":0.5,"state_tau":[],"states":[],"control_tau":[],"controls":[]})"),
       "intervals[0].state_tau: needs at least 2 points, has 0"},
      {"late-start",
       tiny_plan("4000", R"({"t0_s":0.2,"t1_s":0.5,"state_tau":[-1,1],"states":[)" + hover + "," + hover +
                             R"(],"control_tau":[-1],"controls":[[0,0,0,0]]})"),
       "intervals[0].t0_s: value 0.2 must be 0 (0 first, then the previous t1_s)"},
      {"time-type", tiny_plan("4000", R"({"t0_s":0,"t1_s":"0.5"})"), "intervals[0].t1_s: expected a number, got \"0.5\""},
      // A reference of 1e6 s once took 14.6 GB to sample: the planner's 3600 s cap holds here too.
      {"too-long",
       tiny_plan("4000", R"({"t0_s":0,"t1_s":1e6,"state_tau":[-1,1],"states":[)" + hover + "," + hover +
                             R"(],"control_tau":[-1],"controls":[[0,0,0,0]]})"),
       "intervals[0].t1_s: value 1000000 s is beyond the longest plan, 3600 s"},
  };
  for (const Case& c : cases) {
    const PlanDir plan("plan-" + c.name, c.json);
    const auto r = plan.track();
    EXPECT_EQ(r.exit_code, 2) << c.name << ": " << r.output;
    const std::string where = (plan.dir.path / "plan_trajectory.json").string() + ": ";
    EXPECT_NE(r.output.find("quadjoule: error: " + where + c.expected + "\n"), std::string::npos) << c.name << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(plan.dir.path / "out")) << c.name;
  }
  // Gaps between intervals: a valid two-interval plan with the second moved by 0.2 s.
  const std::string iv0 = R"({"t0_s":0,"t1_s":0.5,"state_tau":[-1,1],"states":[)" + hover + "," + hover +
                          R"(],"control_tau":[-1],"controls":[[0,0,0,0]]})";
  const std::string iv1 = R"({"t0_s":0.7,"t1_s":1.0,"state_tau":[-1,1],"states":[)" + hover + "," + hover +
                          R"(],"control_tau":[-1],"controls":[[0,0,0,0]]})";
  const PlanDir gap("plan-gap", tiny_plan("4000", iv0 + "," + iv1));
  const auto r = gap.track();
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("intervals[1].t0_s: value 0.7 must be 0.5 (0 first, then the previous t1_s)"), std::string::npos) << r.output;
}

TEST(PlanTrajectory, AStateOrControlBeyondAnyFlightIsRefusedAtLoad) {
  // A state of 1e308 is finite, so it was read, and track wrote inf and -nan into track.csv.
  const std::string hover = "[0,0,0,0,0,0,0,0,0,0,0,0,496.4,496.4,496.4,496.4]";
  const auto with = [&](const std::string& state1, const std::string& control) {
    return tiny_plan("4000", R"({"t0_s":0,"t1_s":0.5,"state_tau":[-1,1],"states":[)" + hover + "," + state1 +
                                 R"(],"control_tau":[-1],"controls":[)" + control + "]}");
  };
  struct Case {
    std::string name, json, expected;
  };
  const std::vector<Case> cases = {
      {"position", with("[1e308,0,0,0,0,0,0,0,0,0,0,0,496.4,496.4,496.4,496.4]", "[0,0,0,0]"),
       "intervals[0].states[1][0]: x = 1e+308 is beyond any flight; it must lie in [-1e6, 1e6] m"},
      {"velocity", with("[0,0,0,0,-2e4,0,0,0,0,0,0,0,496.4,496.4,496.4,496.4]", "[0,0,0,0]"),
       "intervals[0].states[1][4]: ydot = -20000 is beyond any flight; it must lie in [-1e4, 1e4] m/s"},
      {"angle", with("[0,0,0,0,0,0,0,0,3e4,0,0,0,496.4,496.4,496.4,496.4]", "[0,0,0,0]"),
       "intervals[0].states[1][8]: psi = 30000 is beyond any flight; it must lie in [-1e4, 1e4] rad"},
      {"rotor-backwards", with("[0,0,0,0,0,0,0,0,0,0,0,0,496.4,496.4,-5,496.4]", "[0,0,0,0]"),
       "intervals[0].states[1][14]: O3 = -5 is beyond any flight; it must lie in [-0.001, 1e5] rad/s"},
      {"rotor-fast", with("[0,0,0,0,0,0,0,0,0,0,0,0,496.4,496.4,496.4,2e5]", "[0,0,0,0]"),
       "intervals[0].states[1][15]: O4 = 200000 is beyond any flight; it must lie in [-0.001, 1e5] rad/s"},
      {"control", with(hover, "[0,0,0,-1e300]"),
       "intervals[0].controls[0][3]: alpha4 = -1e+300 is beyond any flight; it must lie in [-1e7, 1e7] rad/s^2"},
  };
  for (const Case& c : cases) {
    const PlanDir plan("plan-beyond-" + c.name, c.json);
    const auto r = plan.track();
    EXPECT_EQ(r.exit_code, 2) << c.name << ": " << r.output;
    const std::string where = (plan.dir.path / "plan_trajectory.json").string() + ": ";
    EXPECT_NE(r.output.find("quadjoule: error: " + where + c.expected + "\n"), std::string::npos) << c.name << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(plan.dir.path / "out")) << c.name;
  }
  // Values inside the ranges load (a rotor at the solver's relaxed zero among them); the flight itself
  // may go as it will, so only the absence of a load error is checked.
  const PlanDir inside("plan-inside", with("[0,0,0,0,0,0,0,0,0,0,0,0,496.4,496.4,496.4,-1e-8]", "[0,0,0,0]"));
  const auto r = inside.track();
  EXPECT_EQ(r.output.find("is beyond any flight"), std::string::npos) << r.output;
  EXPECT_NE(r.exit_code, 2) << r.output;
}

TEST(FuzzRegressions, WrittenControllerFileReadsBackWhateverTheName) {
  // controller_to_yaml wrote `name: a: b` unquoted: track's controller.yaml did not read back with
  // --controller (YAML syntax error), nor did names like "", "#x" or "~".
  const PlanDir plan("plan-name", tiny_plan());
  for (const std::string name : {"a: b", "", "#x", "~", "  padded ", "default"}) {
    qjtest::ScratchDir dir("controller-name");
    const std::string first = dir.file("c.yaml", "name: \"" + name + "\"\nhorizon: 6\n");
    const auto out1 = dir.path / "out1";
    const auto r1 = qjtest::run_quadjoule("track --plan " + plan.dir.path.string() + " --max-extra-time 0 --controller " +
                                          first + " --out " + out1.string());
    ASSERT_TRUE(r1.exit_code == 0 || r1.exit_code == 4) << r1.output;
    const auto out2 = dir.path / "out2";
    const auto r2 = qjtest::run_quadjoule("track --plan " + plan.dir.path.string() + " --max-extra-time 0 --controller " +
                                          (out1 / "controller.yaml").string() + " --out " + out2.string());
    ASSERT_TRUE(r2.exit_code == 0 || r2.exit_code == 4) << "name '" << name << "': " << r2.output;
    std::ifstream a(out1 / "controller.yaml"), b(out2 / "controller.yaml");
    std::stringstream sa, sb;
    sa << a.rdbuf();
    sb << b.rdbuf();
    EXPECT_EQ(sa.str(), sb.str());
    EXPECT_NE(sa.str().find("horizon: 6"), std::string::npos);
  }
  // A name holding control characters (libFuzzer: `name: \r\r` came back as one \r) is refused instead.
  qjtest::ScratchDir dir("controller-name-control");
  for (const std::string yaml : {"name: \"two\\nlines\"\n", "name: \"a\\tb\"\n", "name: \r\r\r\n"}) {
    const std::string file = dir.file("c.yaml", yaml);
    const auto r = qjtest::run_quadjoule("track --plan " + plan.dir.path.string() + " --controller " + file + " --out " +
                                         (dir.path / "out").string());
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("quadjoule: error: " + file + ":1: name: must be one line of printable text\n"), std::string::npos)
        << r.output;
  }
}

TEST(FuzzRegressions, TuneSpaceKeysThatAreNoNamesExitWith2) {
  qjtest::ScratchDir dir("space-key");
  const std::string space = dir.file("space.yaml", "? log10_Q: [-1, 5]\nhorizon: [3, 8]\n");
  const auto r = qjtest::run_quadjoule("tune --space " + space + " --evaluations 1 --out " + (dir.path / "out").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("quadjoule: error: " + space + ":1: (top level): a key must be a plain name"), std::string::npos)
      << r.output;
}
