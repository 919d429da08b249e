// Checkpoints: the file format (cas/checkpoint.hpp) refuses torn, corrupt and
// foreign files; a robot rebuilt from its journal and a base station rebuilt
// from its saved state continue bit for bit like the originals.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <memory>

#include "base_station.hpp"
#include "cas/checkpoint.hpp"
#include "channel_emulator.hpp"
#include "robot_agent.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("cas_test_checkpoint_" + std::to_string(::getpid()));
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

Checkpoint sample() { return {"robot_1", "0123456789abcdef", 42, std::string("payload\0with nul", 16)}; }

std::string refusal(const std::string& bytes) {
  try {
    decode_checkpoint(bytes, "F");
  } catch (const CheckpointError& e) {
    return e.what();
  }
  return "";
}

TEST(CheckpointFile, RoundTrips) {
  const Checkpoint c = sample();
  const Checkpoint d = decode_checkpoint(encode_checkpoint(c), "F");
  EXPECT_EQ(d.node, c.node);
  EXPECT_EQ(d.run_id, c.run_id);
  EXPECT_EQ(d.step, c.step);
  EXPECT_EQ(d.payload, c.payload);
}

TEST(CheckpointFile, TornOrCorruptIsRefused) {
  const std::string good = encode_checkpoint(sample());
  // Every truncation (what a write cut short leaves) is refused.
  for (std::size_t n = 0; n < good.size(); ++n) EXPECT_NE(refusal(good.substr(0, n)), "") << n << " bytes";
  // So is any single flipped byte.
  for (std::size_t i = 0; i < good.size(); ++i) {
    std::string bad = good;
    bad[i] = static_cast<char>(bad[i] ^ 0x20);
    EXPECT_NE(refusal(bad), "") << "byte " << i;
  }
  std::string flipped = good;
  flipped[flipped.size() - 12] ^= 1;  // inside the payload
  EXPECT_NE(refusal(flipped).find("checksum"), std::string::npos) << refusal(flipped);
  EXPECT_NE(refusal(good.substr(0, good.size() / 2)).find("checkpoint F refused"), std::string::npos);
  EXPECT_NE(refusal("hello world, not a checkpoint").find("does not start with"), std::string::npos);
}

TEST(CheckpointFile, ForeignFilesAreRefusedByName) {
  TempDir dir;
  const fs::path f = dir.path / "robot_1.ckpt";
  EXPECT_FALSE(read_checkpoint(f, "robot_1", "0123456789abcdef"));  // none yet
  write_checkpoint(f, sample());
  ASSERT_TRUE(read_checkpoint(f, "robot_1", "0123456789abcdef"));
  try {
    read_checkpoint(f, "robot_2", "0123456789abcdef");
    FAIL() << "another node's checkpoint was accepted";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find(f.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("robot_1, not of robot_2"), std::string::npos) << e.what();
  }
  try {
    read_checkpoint(f, "robot_1", "fedcba9876543210");
    FAIL() << "another run's checkpoint was accepted";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("not of this run fedcba9876543210"), std::string::npos) << e.what();
  }
  // No temporary file is left by a write; a torn one is removed, never read.
  std::ofstream(f.string() + ".tmp.99999") << "half a checkpoint";
  std::ofstream(dir.path / "robot_10.ckpt.tmp.1") << "another node's";
  const auto removed = remove_checkpoint_temporaries(f);
  ASSERT_EQ(removed.size(), 1u);
  EXPECT_EQ(removed[0].filename(), "robot_1.ckpt.tmp.99999");
  EXPECT_TRUE(fs::exists(dir.path / "robot_10.ckpt.tmp.1"));
}

// The lockstep of the distributed system without a network: every robot acts,
// the emulator decides, the base station fuses, the reports go back.
struct Team {
  const Scenario& s;
  ChannelEmulator em;
  std::vector<std::unique_ptr<RobotAgent>> robots;
  BaseStation bs;
  std::vector<std::vector<DecisionMap>> maps;  // per step, per robot
  std::vector<LinkReport> last_reports;
  explicit Team(const Scenario& sc) : s(sc), em(sc), bs(sc) {
    for (std::uint32_t i = 0; i < s.robots.size(); ++i) {
      robots.push_back(std::make_unique<RobotAgent>(s, i));
      robots.back()->on_survey(em.survey());
    }
  }
  StepStatus step(std::uint32_t k) {
    std::vector<DecisionMap> ms;
    last_reports.clear();
    for (auto& r : robots) {
      ms.push_back(r->act(k));
      const auto out = em.transmit(ms.back());
      if (out.delivered) bs.on_delivered(*out.delivered);
      bs.on_outcome(out.report);
      last_reports.push_back(out.report);
    }
    for (auto& r : robots)
      for (const auto& rep : last_reports) r->on_link_report(rep);
    maps.push_back(std::move(ms));
    return bs.close_step();
  }
};

void expect_same(const DecisionMap& a, const DecisionMap& b, std::uint32_t k) {
  EXPECT_EQ(a.poses, b.poses) << "step " << k;
  ASSERT_EQ(a.cells.size(), b.cells.size()) << "step " << k;
  for (std::size_t i = 0; i < a.cells.size(); ++i) {
    EXPECT_EQ(a.cells[i].start, b.cells[i].start);
    EXPECT_EQ(a.cells[i].length, b.cells[i].length);
  }
  EXPECT_EQ(a.bits, b.bits) << "step " << k;
}

void robot_resumes_bit_for_bit(Scenario s) {
  s.steps = 60;
  Team team(s);
  const std::uint32_t k = 23;
  for (std::uint32_t step = 1; step <= k; ++step) team.step(step);
  // What the node writes after step k (the reports of step k are already
  // held here; the node saves before they arrive, and the replay takes both).
  const Checkpoint c{"robot_1", "run", k, encode_journal(team.robots[1]->journal())};
  const Checkpoint read = decode_checkpoint(encode_checkpoint(c), "F");
  RobotAgent fresh(s, 1);
  fresh.on_survey(team.em.survey());
  const auto last = fresh.replay(read.step, decode_journal(read.payload, "F"));
  ASSERT_EQ(last.size(), 2u);
  expect_same(last[0], team.maps[k - 2][1], k - 1);
  expect_same(last[1], team.maps[k - 1][1], k);
  EXPECT_EQ(fresh.position(), team.robots[1]->position());
  for (std::uint32_t step = k + 1; step <= static_cast<std::uint32_t>(s.steps); ++step) {
    team.step(step);
    const DecisionMap m = fresh.act(step);
    expect_same(m, team.maps.back()[1], step);
    for (const auto& rep : team.last_reports) fresh.on_link_report(rep);
  }
  EXPECT_EQ(fresh.information_sums(), team.robots[1]->information_sums());
  EXPECT_EQ(fresh.log_likelihood_ratios(), team.robots[1]->log_likelihood_ratios());
  EXPECT_EQ(fresh.last_kept_step(), team.robots[1]->last_kept_step());
}

TEST(RobotCheckpoint, ReplayContinuesBitForBit) { robot_resumes_bit_for_bit(test::paper_scenario()); }

TEST(RobotCheckpoint, ReplayContinuesBitForBitWithSharedMeasurements) {
  Scenario s = test::paper_scenario();
  s.assessment.share_measurements = true;
  robot_resumes_bit_for_bit(s);
}

TEST(RobotCheckpoint, ReplayContinuesBitForBitWithTheHorizonPlanner) {
  Scenario s = test::paper_scenario();
  s.planner.strategy = "horizon";
  robot_resumes_bit_for_bit(s);
}

TEST(RobotCheckpoint, JournalWithoutAStepsReportIsRefused) {
  const Scenario s = test::paper_scenario();
  Team team(s);
  for (std::uint32_t step = 1; step <= 5; ++step) team.step(step);
  auto journal = team.robots[0]->journal();
  journal.erase(journal.begin() + 2);  // the report of step 3
  RobotAgent fresh(s, 0);
  fresh.on_survey(team.em.survey());
  EXPECT_THROW(fresh.replay(5, journal), std::invalid_argument);
  EXPECT_THROW(decode_journal(encode_journal(journal).substr(0, 30), "F"), CheckpointError);
}

TEST(BaseStationCheckpoint, RestoredStateContinuesBitForBit) {
  Scenario s = test::paper_scenario();
  s.steps = 60;
  Team team(s);
  const std::uint32_t k = 31;
  for (std::uint32_t step = 1; step <= k; ++step) team.step(step);
  team.bs.mark_lost(2);  // a lost robot's record survives too
  BaseStation fresh(s);
  fresh.restore_state(team.bs.save_state(), "F");
  EXPECT_EQ(fresh.save_state(), team.bs.save_state());
  EXPECT_EQ(fresh.open_step(), k + 1);
  for (std::uint32_t step = k + 1; step <= static_cast<std::uint32_t>(s.steps); ++step) {
    // Both get the same messages.
    for (std::uint32_t i = 0; i < 3; ++i) {
      const DecisionMap m = team.robots[i]->act(step);
      const auto out = team.em.transmit(m);
      for (BaseStation* b : {&team.bs, &fresh}) {
        if (out.delivered) b->on_delivered(*out.delivered);
        b->on_outcome(out.report);
      }
      for (auto& r : team.robots) r->on_link_report(out.report);
    }
    const StepStatus a = team.bs.close_step(), b = fresh.close_step();
    EXPECT_EQ(a.error_bound, b.error_bound) << step;
    EXPECT_EQ(a.empirical_error, b.empirical_error) << step;
    EXPECT_EQ(a.error_probability, b.error_probability) << step;
    EXPECT_EQ(a.robots_connected, b.robots_connected) << step;
  }
  EXPECT_EQ(fresh.save_state(), team.bs.save_state());
  EXPECT_EQ(fresh.mean_error_bound(), team.bs.mean_error_bound());
  EXPECT_EQ(fresh.error_probability_map(), team.bs.error_probability_map());
  EXPECT_EQ(fresh.lost_robots(), std::vector<std::uint32_t>{2});
  // A state of another scenario does not fit.
  Scenario other = s;
  other.workspace.width_m = 20;
  BaseStation wrong(other);
  EXPECT_THROW(wrong.restore_state(team.bs.save_state(), "F"), CheckpointError);
  EXPECT_THROW(fresh.restore_state(team.bs.save_state().substr(0, 1000), "F"), CheckpointError);
}

// A copy of a used message (a re-announced step) is a duplicate, not late.
TEST(BaseStationCheckpoint, CopiesOfUsedMessagesAreDuplicatesNotLate) {
  Scenario s = test::paper_scenario();
  Team team(s);
  team.step(1);
  team.step(2);
  const auto copy = team.last_reports[0];
  team.bs.on_outcome(copy);
  EXPECT_EQ(team.bs.duplicate_messages(), 1u);
  EXPECT_EQ(team.bs.late_messages(), 0u);
  EXPECT_EQ(team.bs.rejected_messages(), 0u);
}

}  // namespace
}  // namespace cas
