// Parameter files, CSV reading/writing and atomic output.
#include <gtest/gtest.h>

#include <filesystem>

#include "quadjoule/io/error.hpp"
#include "quadjoule/io/output.hpp"
#include "quadjoule/io/params_yaml.hpp"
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

TEST(Output, CsvRoundTripAndRejections) {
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
