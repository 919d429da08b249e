// Issue 9, item 2: every field of every plain message is checked before a role
// uses it (cas/validate.hpp), each rejection tested; the roles drop and count
// what fails and never crash on it. And the one atomic-write helper.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "base_station.hpp"
#include "cas/atomic_file.hpp"
#include "cas/validate.hpp"
#include "channel_emulator.hpp"
#include "robot_agent.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

template <class M>
void expect_invalid(const M& m, const MessageBounds& b, const std::string& needle) {
  try {
    validate(m, b);
    ADD_FAILURE() << "accepted; expected a rejection naming '" << needle << "'";
  } catch (const InvalidMessage& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

// Real messages of step 1 of the paper scenario, robot 0 starting next to the
// base station (so its outcome is kept).
Scenario near_base() {
  Scenario s = test::paper_scenario();
  s.robots[0].start_m = {15.2, 15.2};
  return s;
}

struct Fixture {
  Scenario s = near_base();
  MessageBounds b = MessageBounds::of(s);
  ChannelEmulator em{s};
  DecisionMap map;
  ChannelEmulator::Outcome out;
  Fixture() {
    RobotAgent r(s, 0);
    map = r.act(1);
    out = em.transmit(map);
  }
};

TEST(Validate, BoundsOfTheScenario) {
  const Fixture f;
  EXPECT_EQ(f.b.robots, 3u);
  EXPECT_EQ(f.b.steps, 150u);
  EXPECT_EQ(f.b.cells, 3600u);
}

TEST(Validate, RealMessagesPass) {
  const Fixture f;
  ASSERT_TRUE(f.out.delivered);
  EXPECT_EQ(validate(f.map, f.b), f.out.delivered->soft.size());
  EXPECT_EQ(validate(*f.out.delivered, f.b), f.out.delivered->soft.size());
  EXPECT_NO_THROW(validate(f.out.report, f.b));
  EXPECT_NO_THROW(validate(f.em.survey(), f.b));
  EXPECT_NO_THROW(validate(StepCommand{1, {}, false, {}}, f.b));
  EXPECT_NO_THROW(validate(StepCommand{151, {0, 1, 2}, true, {}}, f.b));
  EXPECT_NO_THROW(validate(StepStatus{150, 0.3, 0.04, 3, {1}}, f.b));
}

TEST(Validate, CellRuns) {
  EXPECT_EQ(validate_runs({{0, 3}, {4, 2}}, 10), 5u);
  EXPECT_THROW(validate_runs({{0, 0}}, 10), InvalidMessage);                // empty run
  EXPECT_THROW(validate_runs({{8, 3}}, 10), InvalidMessage);                // past the grid
  EXPECT_THROW(validate_runs({{0xFFFFFFFFu, 2}}, 10), InvalidMessage);      // no 32-bit wrap
  EXPECT_THROW(validate_runs({{4, 2}, {0, 2}}, 10), InvalidMessage);        // not sorted
  EXPECT_THROW(validate_runs({{0, 3}, {3, 2}}, 10), InvalidMessage);        // touching: not separated
  EXPECT_THROW(validate_runs({{0, 3}, {2, 2}}, 10), InvalidMessage);        // overlapping
}

TEST(Validate, StepCommandRejections) {
  const Fixture f;
  expect_invalid(StepCommand{0, {}, false, {}}, f.b, "step 0");
  expect_invalid(StepCommand{151, {}, false, {}}, f.b, "step 151");
  expect_invalid(StepCommand{21, {}, true, {}}, f.b, "final command for step 21");  // the forged end
  expect_invalid(StepCommand{2, {3}, false, {}}, f.b, "robot 3");
  expect_invalid(StepCommand{2, {1, 0}, false, {}}, f.b, "strictly increasing");
  expect_invalid(StepCommand{2, {1, 1}, false, {}}, f.b, "strictly increasing");
}

TEST(Validate, DecisionMapRejections) {
  const Fixture f;
  auto m = f.map;
  m.robot = 3;
  expect_invalid(m, f.b, "robot 3");
  m = f.map, m.step = 0;
  expect_invalid(m, f.b, "step 0");
  m = f.map, m.step = 151;
  expect_invalid(m, f.b, "step 151");
  m = f.map, m.poses.clear();
  expect_invalid(m, f.b, "no pose");
  m = f.map, m.poses = {1, 2};  // two poses at step 1
  expect_invalid(m, f.b, "2 poses for step 1");
  m = f.map, m.poses = {3600};
  expect_invalid(m, f.b, "pose cell 3600");
  m = f.map, m.cells.push_back({3599, 5});
  expect_invalid(m, f.b, "outside the grid");
  m = f.map, m.bits.push_back(0);
  expect_invalid(m, f.b, "bytes of bits");
  m = f.map;
  std::size_t n = 0;
  for (const auto& r : m.cells) n += r.length;
  ASSERT_NE(n % 8, 0u) << "the fixture needs a partly filled last byte";
  m.bits.back() |= 0x80;
  expect_invalid(m, f.b, "past the last cell");
}

TEST(Validate, DeliveredMapRejections) {
  const Fixture f;
  const DeliveredMap& good = *f.out.delivered;
  auto m = good;
  m.robot = 7;
  expect_invalid(m, f.b, "robot 7");
  m = good, m.step = 200;
  expect_invalid(m, f.b, "step 200");
  for (double a : {0.0, -1.0, kNaN, kInf, 1e40}) {
    m = good, m.amplitude = a;
    expect_invalid(m, f.b, "amplitude");
  }
  m = good, m.poses.clear();
  expect_invalid(m, f.b, "no pose");
  m = good, m.soft.pop_back();
  expect_invalid(m, f.b, "soft values for");
  m = good, m.soft[0] = std::numeric_limits<float>::quiet_NaN();
  expect_invalid(m, f.b, "non-finite soft");
  m = good, m.soft[0] = std::numeric_limits<float>::infinity();
  expect_invalid(m, f.b, "non-finite soft");
  m = good, m.cells = {{5, 2}, {1, 1}};
  expect_invalid(m, f.b, "not sorted");
}

TEST(Validate, LinkReportRejections) {
  const Fixture f;
  const LinkReport good = f.out.report;
  for (double p : {kNaN, kInf, -kInf, 1e308, -701.0, 701.0}) {
    auto m = good;
    m.power_db = p;
    expect_invalid(m, f.b, "power");
  }
  auto m = good;
  m.robot = 3;
  expect_invalid(m, f.b, "robot 3");
  m = good, m.step = 0;
  expect_invalid(m, f.b, "step 0");
  m = good, m.cell = 3600;
  expect_invalid(m, f.b, "cell 3600");
  m = good, m.power_db = -700;  // the bound itself is a power
  EXPECT_NO_THROW(validate(m, f.b));
}

TEST(Validate, TransmissionRejections) {
  const Fixture f;
  ASSERT_TRUE(f.out.report.kept && f.out.delivered);
  EXPECT_EQ(validate(f.out, f.b), f.out.delivered->soft.size());
  Transmission dropped{f.out.report, std::nullopt};
  dropped.report.kept = false;
  EXPECT_EQ(validate(dropped, f.b), 0u);
  auto m = f.out;
  m.delivered.reset();
  expect_invalid(m, f.b, "kept transmission without its map");
  m = dropped, m.delivered = f.out.delivered;
  expect_invalid(m, f.b, "not kept");
  m = f.out, m.delivered->robot = 1;
  expect_invalid(m, f.b, "the map of robot 1, step 1 with the report of robot 0, step 1");
  m = f.out, m.delivered->step = 2;
  expect_invalid(m, f.b, "step 2 with the report");
  m = f.out, m.report.robot = 9, m.delivered->robot = 9;
  expect_invalid(m, f.b, "robot 9");  // each part is validated too
  m = f.out, m.delivered->soft.pop_back();
  expect_invalid(m, f.b, "soft values for");
}

TEST(Validate, ChannelSurveyRejections) {
  const Fixture f;
  const ChannelSurvey good = f.em.survey();
  ASSERT_GE(good.cells.size(), 2u);
  auto m = good;
  m.power_db[1] = kNaN;  // the survey that killed robots 0 and 1
  expect_invalid(m, f.b, "power");
  m = good, m.power_db.pop_back();
  expect_invalid(m, f.b, "powers");
  m = good, m.cells[0] = 3600;
  expect_invalid(m, f.b, "cell 3600");
  m = good, m.cells[1] = m.cells[0];
  expect_invalid(m, f.b, "twice");
  m.cells.assign(3601, 0), m.power_db.assign(3601, -50);
  expect_invalid(m, f.b, "more cells than the grid");
}

TEST(Validate, StepStatusRejections) {
  const Fixture f;
  const StepStatus good{10, 0.3, 0.04, 2, {}};
  auto m = good;
  m.step = 0;
  expect_invalid(m, f.b, "step 0");
  for (double v : {kNaN, -0.1, 1.5}) {
    m = good, m.error_bound = v;
    expect_invalid(m, f.b, "error_bound");
    m = good, m.empirical_error = v;
    expect_invalid(m, f.b, "empirical_error");
  }
  m = good, m.robots_connected = 4;
  expect_invalid(m, f.b, "4 robots connected");
  m = good, m.lost_robots = {2, 2};
  expect_invalid(m, f.b, "lost_robots");
  m = good, m.lost_robots = {5};
  expect_invalid(m, f.b, "robot 5");
}

// The robot drops a survey with a NaN power (it used to throw and kill the
// process), keeps waiting, and takes the real one after it.
TEST(RobotAcceptance, SurveyWithNaNIsDroppedNotFatal) {
  const Fixture f;
  RobotAgent r(f.s, 0);
  ChannelSurvey bad = f.em.survey();
  bad.power_db[0] = kNaN;
  EXPECT_FALSE(r.on_survey(bad));
  EXPECT_FALSE(r.has_survey());
  EXPECT_EQ(r.rejected_messages(), 1u);
  EXPECT_NE(r.last_rejection().find("power"), std::string::npos) << r.last_rejection();
  EXPECT_EQ(r.predictor().size(), 0u);  // nothing of the bad survey was kept
  EXPECT_TRUE(r.on_survey(f.em.survey()));
  EXPECT_TRUE(r.has_survey());
  EXPECT_EQ(r.predictor().size(), f.em.survey().cells.size());
  EXPECT_NO_THROW(r.act(1));
}

TEST(RobotAcceptance, BadLinkReportsAreDroppedAndCounted) {
  const Fixture f;
  RobotAgent r(f.s, 0);
  ASSERT_TRUE(r.on_survey(f.em.survey()));
  r.act(1);
  const LinkReport good{0, 1, r.position(), -50.0, true};
  std::vector<LinkReport> bad(5, good);
  bad[0].power_db = kNaN;
  bad[1].power_db = 1e308;
  bad[2].cell = 3600;
  bad[3].robot = 9;
  bad[4].step = 151;
  for (const auto& m : bad) EXPECT_FALSE(r.on_link_report(m));
  EXPECT_EQ(r.rejected_messages(), bad.size());
  EXPECT_FALSE(r.has_reports(1, {}));  // none of them counts as the report of step 1
  EXPECT_TRUE(r.on_link_report(good));
  EXPECT_TRUE(r.has_reports(1, {}));
  EXPECT_NO_THROW(r.act(2));
}

// A delivered map whose amplitude is not the one of its outcome's power (the
// issue's forged map of amplitude 1e6) is dropped when the step closes and
// changes nothing.
TEST(BaseStationAcceptance, ForgedAmplitudeIsDroppedAndChangesNothing) {
  const Fixture f;
  ASSERT_TRUE(f.out.delivered && f.out.report.kept);
  BaseStation honest(f.s), attacked(f.s);
  for (BaseStation* bs : {&honest, &attacked}) {
    bs->on_outcome(f.out.report);
    DeliveredMap d = *f.out.delivered;
    if (bs == &attacked) d.amplitude = 1e6;
    bs->on_delivered(d);
    bs->close_step();
  }
  EXPECT_EQ(honest.rejected_messages(), 0u);
  EXPECT_EQ(attacked.rejected_messages(), 1u);
  // The honest station fused the map; the attacked one kept the prior decisions.
  const BaseStation untouched(f.s);
  EXPECT_NE(honest.fused_decisions(), untouched.fused_decisions());
  EXPECT_EQ(attacked.fused_decisions(), untouched.fused_decisions());
  EXPECT_EQ(attacked.error_bound_map(), untouched.error_bound_map());
}

// One Transmission is exactly its outcome and its map, and a malformed one
// changes nothing (neither part is used).
TEST(BaseStationAcceptance, TransmissionIsItsOutcomeAndItsMap) {
  const Fixture f;
  BaseStation parts(f.s), whole(f.s), bad(f.s);
  parts.on_outcome(f.out.report);
  parts.on_delivered(*f.out.delivered);
  whole.on_transmission(f.out);
  auto m = f.out;
  m.delivered->step = 2;
  EXPECT_THROW(bad.on_transmission(m), InvalidMessage);
  m = f.out, m.delivered.reset();
  EXPECT_THROW(bad.on_transmission(m), InvalidMessage);
  EXPECT_TRUE(bad.reported().empty());
  EXPECT_EQ(whole.reported(), parts.reported());
  EXPECT_TRUE(whole.ready_to_close({0}));
  parts.close_step(), whole.close_step(), bad.close_step();
  EXPECT_EQ(whole.fused_decisions(), parts.fused_decisions());
  EXPECT_EQ(whole.error_bound_map(), parts.error_bound_map());
  EXPECT_EQ(bad.fused_decisions(), BaseStation(f.s).fused_decisions());
  // A copy of a closed step's transmission is late: counted, not fused again.
  whole.on_transmission(f.out);
  EXPECT_EQ(whole.rejected_messages(), 0u);
}

TEST(BaseStationAcceptance, MalformedOutcomesThrowInvalidMessage) {
  const Fixture f;
  BaseStation bs(f.s);
  LinkReport r = f.out.report;
  r.power_db = 1e308;
  EXPECT_THROW(bs.on_outcome(r), InvalidMessage);
  r = f.out.report, r.step = 2;  // valid, but not the open step
  EXPECT_THROW(bs.on_outcome(r), InvalidMessage);
  EXPECT_TRUE(bs.reported().empty());
}

TEST(AtomicFile, WritesReplacesAndLeavesNoTemporary) {
  const auto dir = test::temp_dir("atomic");
  const auto p = dir / "a.txt";
  write_file_atomically(p, "first\n");
  EXPECT_EQ(test::read_file(p), "first\n");
  write_file_atomically(p, std::string(1 << 20, 'x'));
  EXPECT_EQ(test::read_file(p).size(), std::size_t{1} << 20);
  std::size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) n += e.path() != p;
  EXPECT_EQ(n, 0u) << "a temporary file is left";
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, RefusesAFolderAndAMissingParentWritingNothing) {
  const auto dir = test::temp_dir("atomic_bad");
  std::filesystem::create_directories(dir / "sub");
  EXPECT_THROW(write_file_atomically(dir / "sub", "x"), std::runtime_error);
  EXPECT_THROW(write_file_atomically(dir / "missing" / "f", "x"), std::runtime_error);
  std::size_t n = 0;
  for (auto it = std::filesystem::recursive_directory_iterator(dir); it != std::filesystem::end(it); ++it) ++n;
  EXPECT_EQ(n, 1u);  // just sub/
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, ABatchWritesEveryFileWholeAndLeavesNoTemporary) {
  const auto dir = test::temp_dir("atomic_batch");
  std::filesystem::create_directories(dir / "sub");
  write_file_atomically(dir / "b.csv", "old\n");
  const std::vector<FileText> files{
      {dir / "a.yaml", "a\n"}, {dir / "b.csv", std::string(300000, 'b')}, {dir / "sub" / "c", ""}, {dir / "d.json", "{}\n"}};
  for (const auto d : {Durability::kPowerLoss, Durability::kProcessCrash}) {
    write_files_atomically(files, d);
    for (const auto& f : files) EXPECT_EQ(test::read_file(f.path), f.text) << f.path;
  }
  write_files_atomically({});  // nothing to do
  std::size_t n = 0;
  for (auto it = std::filesystem::recursive_directory_iterator(dir); it != std::filesystem::end(it); ++it) ++n;
  EXPECT_EQ(n, 5u) << "a temporary file is left";  // sub/ and the four files
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, AFailedBatchKeepsWhatWasRenamedAndLeavesTheRestUntouched) {
  const auto dir = test::temp_dir("atomic_batch_bad");
  std::filesystem::create_directories(dir / "folder");
  write_file_atomically(dir / "b", "old b\n");
  // A folder as a target is refused before anything is written.
  EXPECT_THROW(write_files_atomically({{dir / "a", "new a\n"}, {dir / "folder", "x"}}), std::runtime_error);
  EXPECT_FALSE(std::filesystem::exists(dir / "a"));
  // A missing folder fails at its temporary file: nothing renamed, the
  // temporary files of the files before it removed.
  EXPECT_THROW(write_files_atomically({{dir / "b", "new b\n"}, {dir / "missing" / "c", "c"}}), std::runtime_error);
  EXPECT_EQ(test::read_file(dir / "b"), "old b\n");
  std::size_t n = 0;
  for (auto it = std::filesystem::recursive_directory_iterator(dir); it != std::filesystem::end(it); ++it) ++n;
  EXPECT_EQ(n, 2u);  // folder/ and b
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cas
