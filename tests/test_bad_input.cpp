// Issue 9, item 3: every bad input of the list gives exit status 2, a message
// naming the key or flag (and the line, for YAML), and writes nothing. One
// case per entry of the list, run through the real programs.
#include <gtest/gtest.h>

#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "cas/config.hpp"
#include "cas/grid.hpp"
#include "channel_emulator.hpp"
#include "robot_agent.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

using test::kChannel;
using test::kPaper;
using test::kSim;
using test::run_command;

class BadInput : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = test::temp_dir("bad_input"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string file(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name, std::ios::binary) << text;
    return (dir_ / name).string();
  }
  // Runs `program args --out DIR`; expects exit 2, every `needles` in the
  // message, and no DIR (nor any other new file) afterwards.
  void expect_refused(const std::string& program, const std::string& args, const std::vector<std::string>& needles,
                      bool with_out = true) {
    const auto out = dir_ / "out";
    const std::size_t before = count_files();
    const auto r = run_command(program + " " + args + (with_out ? " --out " + out.string() : ""));
    EXPECT_EQ(r.status, 2) << args << "\n" << r.output;
    for (const auto& n : needles) EXPECT_NE(r.output.find(n), std::string::npos) << args << ": no '" << n << "' in\n" << r.output;
    EXPECT_FALSE(std::filesystem::exists(out)) << args;
    EXPECT_EQ(count_files(), before) << args << ": something was written";
  }
  void sim(const std::string& args, const std::vector<std::string>& needles) {
    expect_refused(kSim, "--quiet " + args, needles);
  }
  std::size_t count_files() const {
    std::size_t n = 0;
    for (auto it = std::filesystem::recursive_directory_iterator(dir_); it != std::filesystem::end(it); ++it) ++n;
    return n;
  }
  std::filesystem::path dir_;
};

// --- abort (exit 134) in the issue ---------------------------------------

TEST_F(BadInput, KeyThatIsAListOrAMap) {
  sim("--scenario " + file("k.yaml", "seed: 1\n? [a, b]\n: 1\n"), {"k.yaml:2", "plain name"});
  sim("--scenario " + file("m.yaml", "seed: 1\nsensing:\n  ? {a: 1}\n  : 2\n"), {"m.yaml:3", "'sensing'", "plain name"});
  sim("--scenario " + kPaper + " --set \"robots=[{? [a]: 1}]\"", {"--set robots", "plain name"});
}

TEST_F(BadInput, SetIntoAScalar) {
  sim("--scenario " + kPaper + " --set seed.x=1", {"--set seed.x", "'seed' is a value"});
  sim("--scenario " + kPaper + " --set workspace.cell_m.foo=1", {"--set workspace.cell_m.foo", "'workspace.cell_m'"});
}

// A flag that stands for scenario keys is named in their messages, not as
// the --set it becomes (issue 20, part 5).
TEST_F(BadInput, FlagsThatSetKeysAreNamed) {
  sim("--scenario " + kPaper + " --strategy lawnmover", {"--strategy lawnmover: key 'planner.strategy'", "unknown strategy"});
  sim("--scenario " + kPaper + " --strategy horizon:nosuchkey=1", {"--strategy horizon:nosuchkey=1: key 'planner.horizon.nosuchkey'"});
  sim("--scenario " + kPaper + " --strategy comm_aware,lawnmovr --runs 2", {"--strategy lawnmovr: key 'planner.strategy'"});
  sim("--scenario " + kPaper + " --steps 0", {"--steps 0: key 'steps'"});
  sim("--scenario " + kPaper + " --set planner.strategy=lawnmover", {"--set planner.strategy: key 'planner.strategy'"});
}

TEST_F(BadInput, ScenarioThatIsNotARegularTextFile) {
  sim("--scenario /dev/zero", {"/dev/zero", "MiB"});  // bounded read: refused at 4 MiB
  sim("--scenario " + dir_.string(), {dir_.string(), "folder"});
  sim("--scenario " + file("empty.yaml", ""), {"empty.yaml", "empty"});
  sim("--scenario " + file("comments.yaml", "# nothing here\n"), {"comments.yaml", "no scenario keys"});
  sim("--scenario " + file("nul.yaml", std::string("seed: 1\n\0\n", 10)), {"nul.yaml", "NUL"});
}

TEST_F(BadInput, TooManyJobs) {
  sim("--scenario " + kPaper + " --runs 1 --jobs 100000", {"--jobs 100000", "1024"});
}

// --- accepted silently in the issue ----------------------------------------

TEST_F(BadInput, DuplicateKeys) {
  sim("--scenario " + file("d.yaml", "seed: 1\nsteps: 4\nseed: 2\n"), {"d.yaml:3", "'seed'", "duplicate", "line 1"});
  sim("--scenario " + file("d2.yaml", "channel:\n  K_db: -40\n  K_db: -41\n"), {"d2.yaml:3", "'channel.K_db'"});
}

TEST_F(BadInput, SecondDocument) {
  sim("--scenario " + file("two.yaml", "seed: 1\n---\nseed: 2\n"), {"two.yaml:2", "second YAML document"});
  // yaml-cpp's LoadAll never returns on a stray ',' (found by fuzz_scenario_set).
  sim("--scenario " + file("comma.yaml", ",\n"), {"comma.yaml:1", "stray ','"});
  sim("--scenario " + kPaper + " --set x=,d=", {"--set x", "stray ','"});
  // An anchor that holds its own alias is a cycle (found by fuzz_scenario_yaml).
  sim("--scenario " + file("cycle.yaml", "base_station: &b\n  position_m: *b\n"), {"cycle.yaml", "alias of itself"});
  sim("--scenario " + kPaper + " --set \"$(printf 'seed=1\\n---\\n2')\"", {"--set seed", "second YAML document"});
}

TEST_F(BadInput, UnknownTags) {
  sim("--scenario " + file("tag.yaml", "seed: 1\nsteps: !big 5\n"), {"tag.yaml:2", "'steps'", "!big"});
  sim("--scenario " + file("tag2.yaml", "!!map\nseed: 1\n"), {"tag2.yaml:1", "tag"});
}

TEST_F(BadInput, SeedOutOfRange) {
  sim("--scenario " + kPaper + " --seed -1", {"--seed -1"});
  sim("--scenario " + kPaper + " --seed 18446744073709551616", {"--seed 18446744073709551616"});
  sim("--scenario " + kPaper + " --seed 7x", {"--seed 7x"});
  sim("--scenario " + file("s.yaml", "seed: 18446744073709551616\n"), {"s.yaml:1", "'seed'"});
  sim("--scenario " + file("s2.yaml", "seed: 0x10\n"), {"s2.yaml:1", "'seed'"});
  expect_refused(kChannel, "field --scenario " + kPaper + " --seed -1", {"--seed -1"});
}

TEST_F(BadInput, ListIndexWithTrailingCharacters) {
  sim("--scenario " + kPaper + " --set robots.1x.start_m=[1,1]", {"--set robots.1x", "'1x'", "list index"});
  sim("--scenario " + kPaper + " --set robots.+1.start_m=[1,1]", {"'+1'"});
}

TEST_F(BadInput, DumpObjectiveNotTwoNumbers) {
  sim("--scenario " + kPaper + " --dump-objective 0:40x", {"--dump-objective 0:40x"});
  sim("--scenario " + kPaper + " --dump-objective 4294967296:1", {"--dump-objective 4294967296:1", "does not exist"});
  sim("--scenario " + kPaper + " --dump-objective 0:4294967337", {"--dump-objective 0:4294967337", "step"});
}

// --- undefined behaviour in the issue ----------------------------------------

TEST_F(BadInput, SensingAmplitudeThatOverflows) {
  sim("--scenario " + kPaper + " --set sensing.A=1e200", {"--set sensing.A", "1e+200"});
}

TEST_F(BadInput, MotionDiskOfTinyCells) {
  sim("--scenario " + kPaper + " --set motion.d_max_m=1e308 --set workspace.cell_m=0.001",
      {"'motion.d_max_m'", "memory", "4 GiB", "--allow-large"});
}

// A sensing radius beyond the grid is no longer undefined: the disk is the
// whole grid (Grid::disk stops at nx + ny cells), so one look senses every cell.
TEST(GridDisk, RadiusBeyondTheGridIsTheWholeGrid) {
  Scenario s = test::paper_scenario();
  s.sensing.range_m = 1e308;
  RobotAgent r(s, 0);
  r.on_survey(ChannelEmulator(s).survey());
  r.act(1);
  for (double S : r.information_sums()) ASSERT_GT(S, 0.0);
  const Grid g(s.workspace);
  for (double radius : {1e308, std::numeric_limits<double>::infinity()}) {
    const auto d = g.disk(radius, false);
    EXPECT_EQ(d.size(), std::size_t(2 * 120 + 3) * (2 * 120 + 3)) << radius;  // the scan's whole square
  }
  EXPECT_TRUE(g.disk(std::numeric_limits<double>::quiet_NaN(), true).empty());
  EXPECT_FALSE(g.cell_at({1e308, 1}).has_value());
  EXPECT_FALSE(g.cell_at({-1e308, 1}).has_value());
  EXPECT_FALSE(g.cell_at({std::numeric_limits<double>::quiet_NaN(), 1}).has_value());
  EXPECT_EQ(*g.cell_at({29.99, 29.99}), 3599u);
}

// --- runtime failures after output was written, in the issue: now refused up front

TEST_F(BadInput, ValuesThatFailMidRun) {
  sim("--scenario " + kPaper + " --set sensing.A=4.9e-324", {"'sensing.", "nothing would be learned"});
  sim("--scenario " + kPaper + " --set sensing.nu=1e308", {"--set sensing.nu", "nothing would be learned"});
  sim("--scenario " + kPaper + " --set channel.K_db=1e308", {"--set channel.K_db", "500 dB"});
  sim("--scenario " + kPaper + " --set channel.xi_db=1e200", {"--set channel.xi_db", "500 dB"});
  sim("--scenario " + kPaper + " --set workspace.cell_m=1e300", {"--set workspace.cell_m", "1e+300"});
  sim("--scenario " + kPaper + " --set sensing.epsilon=1e-300", {"--set sensing.epsilon", "information per look"});
  sim("--scenario " + kPaper + " --set channel.noise_db=1e300", {"--set channel.noise_db"});
  sim("--scenario " + kPaper + " --set base_station.position_m=[1e300,0]", {"--set base_station.position_m"});
  sim("--scenario " + file("w.yaml", "workspace: {width_m: 30, height_m: 30, cell_m: 100}\n"),
      {"w.yaml:1", "'workspace.width_m'", "at least one cell"});
}

// --- unbounded work in the issue: the resource ceiling --------------------------

TEST_F(BadInput, ResourceCeilingNamesTheKeyAndTheLimit) {
  sim("--scenario " + kPaper + " --set steps=1000000000", {"--set steps", "operations", "2e+12", "--allow-large"});
  sim("--scenario " + kPaper + " --set workspace.cell_m=0.001", {"--set workspace.cell_m", "memory", "4 GiB"});
  sim("--scenario " + file("big.yaml", "workspace:\n  width_m: 65535\n  height_m: 65535\n  cell_m: 1\n"),
      {"big.yaml:4", "'workspace.cell_m'", "memory"});
  sim("--scenario " + kPaper + " --set workspace.cell_m=0.001 --set sensing.range_m=1e4",
      {"'sensing.range_m'", "memory"});
  sim("--scenario " + kPaper + " --set planner.strategy=lawnmower --set planner.lane_spacing_m=1e-300",
      {"--set planner.lane_spacing_m", "one cell"});
  sim("--scenario " + kPaper + " --strategy comm_aware,lawnmower --runs 2 --set planner.lane_spacing_m=1e-300",
      {"'planner.lane_spacing_m'"});
  sim("--scenario " + kPaper + " --runs 100000000", {"--runs", "operations"});
}

TEST_F(BadInput, RobotsAboveTheDocumentedMaximum) {
  // The documented maximum (README: 64, what the distributed system is
  // tested at) and one more.
  ASSERT_EQ(kMaxRobots, 64u);
  std::string many = "robots:\n";
  for (std::size_t i = 0; i <= kMaxRobots; ++i) many += "  - start_m: [1, 1]\n";
  sim("--scenario " + file("many.yaml", many), {"many.yaml:2", "'robots'", "at most 64"});
  std::string ok = "steps: 2\nrobots:\n";
  for (std::size_t i = 0; i < kMaxRobots; ++i) ok += "  - start_m: [1, 1]\n";
  const auto r = run_command(kSim + " --quiet --steps 1 --scenario " + file("ok.yaml", ok) + " --describe-json");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("\"robots\": 64"), std::string::npos) << r.output;
}

TEST_F(BadInput, AllowLargeRaisesTheCeiling) {
  // 2e7 steps: about 1.1e13 operations and 4.5 GiB of output, over the
  // default ceiling and under 64 times it.
  const std::string args = "--scenario " + kPaper + " --set steps=20000000 --describe";
  EXPECT_EQ(run_command(kSim + " " + args).status, 2);
  const auto r = run_command(kSim + " --allow-large " + args);
  EXPECT_EQ(r.status, 0) << r.output;
}

// --- cas_channel --------------------------------------------------------------------

TEST_F(BadInput, ChannelSamplesWithAbsurdPowers) {
  for (const char* p : {"1e308", "-1e308"}) {
    const auto s = file("s.csv", std::string("x_m,y_m,power_db\n1,1,-50\n2,2,") + p + "\n3,3,-60\n");
    expect_refused(kChannel, "fit --scenario " + kPaper + " --samples " + s, {"s.csv:3", "power_db"}, false);
  }
}

TEST_F(BadInput, ChannelQueriesOutsideTheWorkspace) {
  const auto s = file("s.csv", "x_m,y_m,power_db\n1,1,-50\n2,2,-55\n3,3,-60\n5,5,-62\n7,5,-63\n");
  const auto q = file("q.csv", "x_m,y_m\n1,1\n100,1\n");
  expect_refused(kChannel, "predict --scenario " + kPaper + " --samples " + s + " --query " + q,
                 {"q.csv:3", "outside the workspace"}, false);
}

TEST_F(BadInput, ChannelFieldWithAbsurdChannel) {
  const auto sc = file("absurd.yaml", "seed: 1\nchannel:\n  K_db: 1e308\n");
  expect_refused(kChannel, "field --scenario " + sc, {"absurd.yaml:3", "'channel.K_db'"});
}

TEST_F(BadInput, ChannelFieldOutIsAFolder) {
  std::filesystem::create_directories(dir_ / "folder");
  const std::size_t before = count_files();
  const auto r = run_command(kChannel + " field --scenario " + kPaper + " --out " + (dir_ / "folder").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--out"), std::string::npos) << r.output;
  EXPECT_EQ(count_files(), before) << "a temporary file was left behind";
}

TEST_F(BadInput, ChannelCsvThatIsNotText) {
  expect_refused(kChannel, "fit --scenario " + kPaper + " --samples /dev/zero", {"/dev/zero", "line longer"}, false);
  expect_refused(kChannel, "fit --scenario " + kPaper + " --samples " + dir_.string(), {"folder"}, false);
}

}  // namespace
}  // namespace cas
