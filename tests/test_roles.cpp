// The three roles' logic: the emulator's link decision and corruption
// (eq. 2), message validation, and the base station's exact reconstruction of
// each robot's information and its fused metrics (eqs. 9-11).
#include <gtest/gtest.h>

#include <cmath>

#include "base_station.hpp"
#include "cas/fusion.hpp"
#include "cas/world.hpp"
#include "channel_emulator.hpp"
#include "robot_agent.hpp"
#include "robot_intake.hpp"
#include "simulation.hpp"
#include "step_intake.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

DecisionMap map_at(const Scenario& s, Cell pose) {
  RobotAgent r(s, 0);
  DecisionMap m = r.act(1);
  m.poses = {pose};
  return m;
}

TEST(Emulator, KeepsIffSnrAboveThreshold) {
  const Scenario s = test::paper_scenario();
  const ChannelEmulator em(s);
  const Grid& g = em.grid();
  const LinkModel link(s.channel);
  int kept = 0, dropped = 0;
  for (Cell c = 0; c < g.size(); c += 37) {
    DecisionMap m = map_at(s, c);
    const auto out = em.transmit(m);
    const bool expect = em.field().power_db(c) - s.channel.noise_db > s.channel.snr_threshold_db;
    EXPECT_EQ(out.report.kept, expect);
    EXPECT_EQ(out.delivered.has_value(), expect);
    EXPECT_EQ(out.report.cell, c);
    EXPECT_DOUBLE_EQ(out.report.power_db, em.field().power_db(c));
    (expect ? kept : dropped)++;
  }
  EXPECT_GT(kept, 0);
  EXPECT_GT(dropped, 0);
}

// Eq. 2: z = h u + w. Near the base station (SNR ~ 40 dB) every z has the sign
// of u and (z - h u) / sigma_th is standard normal.
TEST(Emulator, SoftValuesFollowEquation2) {
  const Scenario s = test::paper_scenario();
  const ChannelEmulator em(s);
  const Grid& g = em.grid();
  const Cell near = *g.cell_at({15.2, 15.2});
  RobotAgent r(s, 0);
  DecisionMap m = r.act(1);
  m.poses = {near};
  const auto out = em.transmit(m);
  ASSERT_TRUE(out.delivered);
  const auto& d = *out.delivered;
  EXPECT_DOUBLE_EQ(d.amplitude, std::pow(10.0, em.field().power_db(near) / 20));
  const double sigma = LinkModel(s.channel).noise_std();
  double sum = 0, sum2 = 0;
  for (std::size_t j = 0; j < d.soft.size(); ++j) {
    const double u = (m.bits[j >> 3] >> (j & 7)) & 1 ? 1.0 : -1.0;
    EXPECT_GT(d.soft[j] * u, 0.0);
    const double w = (d.soft[j] - d.amplitude * u) / sigma;
    sum += w, sum2 += w * w;
  }
  const double n = static_cast<double>(d.soft.size());
  EXPECT_NEAR(sum / n, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(sum2 / n, 1.0, 5.0 * std::sqrt(2.0 / n));
}

TEST(Emulator, RejectsMalformedMaps) {
  const Scenario s = test::paper_scenario();
  const ChannelEmulator em(s);
  RobotAgent r(s, 0);
  const DecisionMap good = r.act(1);
  EXPECT_NO_THROW(em.transmit(good));
  auto bad = [&](auto mutate) {
    DecisionMap m = good;
    mutate(m);
    EXPECT_THROW(em.transmit(m), InvalidMessage);
  };
  bad([](DecisionMap& m) { m.robot = 9; });
  bad([](DecisionMap& m) { m.step = 0; });
  bad([](DecisionMap& m) { m.step = 151; });
  bad([](DecisionMap& m) { m.poses.clear(); });
  bad([](DecisionMap& m) { m.poses = {3600}; });
  bad([](DecisionMap& m) { m.cells.back().length += 10000; });
  bad([](DecisionMap& m) { m.cells.push_back(m.cells.front()); });
  bad([](DecisionMap& m) { m.cells.front().length = 0; });
  bad([](DecisionMap& m) { m.bits.push_back(0); });
}

TEST(BaseStation, RejectsMalformedAndInconsistentMaps) {
  Scenario s = test::paper_scenario();
  s.robots[2].start_m = {15.2, 15.8};  // next to the base station: connected
  const ChannelEmulator em(s);
  BaseStation bs(s);
  RobotAgent r(s, 2);
  const DecisionMap m = r.act(1);
  const auto out = em.transmit(m);
  ASSERT_TRUE(out.delivered);
  auto shape = [&](auto mutate) {
    DeliveredMap d = *out.delivered;
    mutate(d);
    EXPECT_THROW(bs.on_delivered(d), InvalidMessage);
  };
  shape([](DeliveredMap& d) { d.robot = 3; });
  shape([](DeliveredMap& d) { d.step = 2; });
  shape([](DeliveredMap& d) { d.soft.pop_back(); });
  shape([](DeliveredMap& d) { d.amplitude = -1; });
  shape([](DeliveredMap& d) { d.cells.back().start = 3600; });
  shape([](DeliveredMap& d) { d.soft[0] = NAN; });
  EXPECT_THROW(bs.on_outcome({7, 1, 0, -50, true}), InvalidMessage);
  EXPECT_THROW(bs.on_outcome({0, 5, 0, -50, true}), InvalidMessage);
  // Consistent in shape, inconsistent with the robot's history (a pose moved):
  // dropped and counted at close, the step still closes.
  DeliveredMap d = *out.delivered;
  d.poses = {d.poses[0] + 1};
  bs.on_outcome(out.report);
  bs.on_delivered(d);
  const StepStatus st = bs.close_step();
  EXPECT_EQ(bs.rejected_messages(), 1u);
  EXPECT_EQ(st.robots_connected, 1u);
  EXPECT_DOUBLE_EQ(bs.information_sum(2, m.poses[0]), 0.0);
}

// A well-formed map or report of a step that closed without it (the robot was
// paused, or declared lost, while its step was in flight) is late: counted
// apart from the malformed ones, and changes nothing.
TEST(BaseStation, CountsMessagesOfAClosedStepAsLate) {
  Scenario s = test::paper_scenario();
  s.robots[2].start_m = {15.2, 15.8};
  const ChannelEmulator em(s);
  BaseStation bs(s);
  RobotAgent r(s, 2);
  const auto out = em.transmit(r.act(1));
  ASSERT_TRUE(out.delivered);
  bs.mark_lost(2);
  bs.close_step();  // step 1 closes without robot 2
  const auto decisions = bs.fused_decisions();
  EXPECT_NO_THROW(bs.on_outcome(out.report));
  EXPECT_NO_THROW(bs.on_delivered(*out.delivered));
  EXPECT_EQ(bs.late_messages(), 2u);
  EXPECT_EQ(bs.rejected_messages(), 0u);
  EXPECT_TRUE(bs.reported().empty());
  bs.close_step();
  EXPECT_EQ(bs.fused_decisions(), decisions);
  EXPECT_EQ(bs.rejected_messages(), 0u);
}

// The lockstep's intake (step_intake.hpp): what arrives before a step is
// open waits, bounded; the step is complete once every live robot is in.
TEST(StepIntake, QueuesUntilOpenCompletesOnTheLastLiveRobotAndBoundsTheQueue) {
  const Scenario s = test::paper_scenario();
  const ChannelEmulator em(s);
  BaseStation bs(s);
  std::vector<std::string> dropped;
  StepIntake intake(bs, 3, [&](const std::string& why) { dropped.push_back(why); });
  auto outcome_of = [&](std::uint32_t robot) {
    RobotAgent r(s, robot);
    auto out = em.transmit(r.act(1));
    return Transmission{out.report, out.delivered};
  };
  const std::vector<std::uint32_t> all{0, 1, 2};
  EXPECT_FALSE(intake.receive(outcome_of(0), all));  // no step open yet: it waits
  EXPECT_EQ(intake.waiting(), 1u);
  EXPECT_TRUE(bs.reported().empty());
  EXPECT_FALSE(intake.open(all));
  EXPECT_EQ(bs.reported(), (std::vector<std::uint32_t>{0}));
  EXPECT_FALSE(intake.receive(outcome_of(1), all));
  EXPECT_TRUE(intake.accepting());
  // Robot 2 lost: the step is complete without it.
  EXPECT_FALSE(intake.check(all));
  bs.mark_lost(2);
  EXPECT_TRUE(intake.check({0, 1}));
  EXPECT_FALSE(intake.accepting());
  EXPECT_FALSE(intake.check({0, 1}));  // complete once
  // Between completing and closing: the next step's wait, up to 16 per robot + 256.
  for (int i = 0; i < 16 * 3 + 256; ++i) EXPECT_FALSE(intake.receive(outcome_of(0), {0, 1}));
  EXPECT_EQ(bs.rejected_messages(), 0u);
  EXPECT_FALSE(intake.receive(outcome_of(0), {0, 1}));
  EXPECT_EQ(intake.waiting(), 16u * 3 + 256);
  EXPECT_EQ(bs.rejected_messages(), 1u);
  ASSERT_EQ(dropped.size(), 1u);
  EXPECT_EQ(dropped[0], "dropped a transmission: too many ahead of the open step");
}

TEST(StepIntake, AMalformedTransmissionIsDroppedAndCounted) {
  const Scenario s = test::paper_scenario();
  BaseStation bs(s);
  std::vector<std::string> dropped;
  StepIntake intake(bs, 3, [&](const std::string& why) { dropped.push_back(why); });
  intake.open({0, 1, 2});
  Transmission t;
  t.report.robot = 7;  // no such robot
  t.report.step = 1;
  EXPECT_FALSE(intake.receive(t, {0, 1, 2}));
  EXPECT_EQ(bs.rejected_messages(), 1u);
  ASSERT_EQ(dropped.size(), 1u);
  EXPECT_EQ(dropped[0].rfind("dropped a malformed message: ", 0), 0u);
}

// The base station's S of each robot's last kept map equals, bit for bit, the
// robot's own S at that time; and its metrics equal a direct recomputation.
TEST(BaseStation, ReconstructsInformationExactlyAndScoresCorrectly) {
  Scenario s = test::paper_scenario();
  Simulation sim(s);
  const Grid g(s.workspace);
  std::vector<std::vector<double>> S_at_kept(s.robots.size(), std::vector<double>(g.size(), 0.0));
  StepStatus st;
  for (int k = 0; k < 60; ++k) {
    st = sim.step();
    for (const auto& row : sim.base_station().last_rows())
      if (row.connected) S_at_kept[row.robot] = sim.robot(row.robot).information_sums();
  }
  const BaseStation& bs = sim.base_station();
  const double t = decision_threshold(s.prior);
  double bound_sum = 0;
  std::size_t wrong = 0;
  for (Cell c = 0; c < g.size(); ++c) {
    double prod = std::sqrt(s.prior * (1 - s.prior));
    for (std::uint32_t i = 0; i < s.robots.size(); ++i) {
      const double Si = bs.information_sum(i, c);
      ASSERT_EQ(Si, S_at_kept[i][c]) << "robot " << i << " cell " << c;
      if (Si > 0) {
        // Eq. 7 and 11 in plain doubles: fine at these S (<= a few hundred).
        const double pd = q_function((t - Si / 2) / std::sqrt(Si)), pf = q_function((t + Si / 2) / std::sqrt(Si));
        prod *= std::sqrt(pd * pf) + std::sqrt((1 - pd) * (1 - pf));
      }
    }
    bound_sum += prod;
    const std::uint8_t fused = bs.fused_log_lr(c) > t ? 1 : 0;
    EXPECT_EQ(fused, bs.fused_decisions()[c]);
    wrong += fused != bs.ground_truth()[c];
  }
  EXPECT_NEAR(st.error_bound, bound_sum / g.size(), 1e-9);
  EXPECT_DOUBLE_EQ(st.empirical_error, static_cast<double>(wrong) / g.size());
}

// The fused decision of every cell is that of its fused sum at every step,
// though the base station recomputes it only where a delivered map's eq. 9
// term changed (or its error probability depends on the SNR): elsewhere the
// sum is the same doubles. Seeds 1 and 4, 150 steps, a robot parked at the
// base station (saturated terms) among them.
TEST(BaseStation, FusedDecisionsStayCurrentAtEveryStep) {
  for (const std::uint64_t seed : {1u, 4u}) {
    Scenario s = test::paper_scenario();
    s.seed = seed;
    s.robots.push_back({{15.1, 15.1}});
    Simulation sim(s);
    const Grid g(s.workspace);
    const double t = decision_threshold(s.prior);
    for (int k = 0; k < 150; ++k) {
      const StepStatus st = sim.step();
      const BaseStation& bs = sim.base_station();
      std::size_t wrong = 0;
      for (Cell c = 0; c < g.size(); ++c) {
        const std::uint8_t fused = bs.fused_log_lr(c) > t ? 1 : 0;
        ASSERT_EQ(fused, bs.fused_decisions()[c]) << "seed " << seed << " step " << k + 1 << " cell " << c;
        wrong += fused != bs.ground_truth()[c];
      }
      ASSERT_DOUBLE_EQ(st.empirical_error, static_cast<double>(wrong) / g.size()) << "step " << k + 1;
    }
  }
}

// Near the base station the received LLR is finite and equals the high-SNR
// limit: with h^2/sigma^2 ~ 1e4, a = 2 h z / sigma^2 ~ +-2e4.
TEST(BaseStation, FusionIsFiniteAtHighSnr) {
  Scenario s = test::paper_scenario();
  s.robots = {{{15.1, 15.1}}};
  Simulation sim(s);
  sim.step();
  const Grid g(s.workspace);
  const Cell c = *g.cell_at({15.1, 15.1});
  const double llr = sim.base_station().fused_log_lr(c);
  EXPECT_TRUE(std::isfinite(llr));
  const double S = sim.base_station().information_sum(0, c);
  const auto d = detection_logs(S, 0.0);
  const bool u = sim.robot(0).log_likelihood_ratios()[c] > 0;
  EXPECT_NEAR(llr, u ? d.log_pd - d.log_pf : d.log_1m_pd - d.log_1m_pf, 1e-9);
}

TEST(Robot, MapsCarryOnlySensedCellsAndPosesSinceLastKept) {
  const Scenario s = test::paper_scenario();
  RobotAgent r(s, 0);  // starts disconnected at (5, 5)
  r.on_survey(ChannelEmulator(s).survey());
  DecisionMap m = r.act(1);
  std::size_t n = 0;
  for (const auto& run : m.cells) n += run.length;
  const SensingModel sm(s.sensing, Grid(s.workspace));
  EXPECT_EQ(n, sm.disk().size());  // the whole disk is inside the grid
  EXPECT_EQ(m.bits.size(), (n + 7) / 8);
  EXPECT_EQ(m.poses.size(), 1u);
  r.on_link_report({0, 1, m.poses[0], -70.0, false});
  m = r.act(2);
  EXPECT_EQ(m.poses.size(), 2u);
  r.on_link_report({0, 2, m.poses[1], -50.0, true});
  m = r.act(3);
  EXPECT_EQ(m.poses.size(), 1u);
  EXPECT_EQ(r.last_kept_step(), 2u);
  EXPECT_THROW(r.act(5), std::logic_error);
}

// What the robot node is given: valid commands kept in order for the step
// driver, malformed ones (and surveys and reports the robot refuses) dropped
// with a reason; a final command among them ends the run.
TEST(RobotIntake, KeepsValidCommandsAndNamesWhatItDrops) {
  const Scenario s = test::paper_scenario();
  RobotAgent r(s, 0);
  std::vector<std::string> dropped;
  RobotIntake intake(r, s, [&](const std::string& why) { dropped.push_back(why); });
  ChannelSurvey bad_survey = ChannelEmulator(s).survey();
  bad_survey.cells.push_back(bad_survey.cells.front());  // a cell twice, or more cells than powers
  intake.dispatch({StepCommand{1, {}, false, {}}, StepCommand{0, {}, false, {}}, bad_survey,
                   ChannelEmulator(s).survey(), StepCommand{2, {0}, false, {}}});
  ASSERT_EQ(dropped.size(), 2u);
  EXPECT_NE(dropped[0].find("dropped a malformed step command"), std::string::npos) << dropped[0];
  EXPECT_NE(dropped[1].find("dropped a malformed channel survey"), std::string::npos) << dropped[1];
  EXPECT_TRUE(r.has_survey());
  EXPECT_FALSE(intake.run_ended());
  const auto first = intake.take_commands();
  ASSERT_EQ(first.size(), 2u);
  EXPECT_EQ(first[0].step, 1u);
  EXPECT_EQ(first[1].step, 2u);
  EXPECT_TRUE(intake.take_commands().empty());
  intake.dispatch({LinkReport{0, 1, 1u << 30, -50.0, true}, StepCommand{151, {0, 1, 2}, true, {}}});
  ASSERT_EQ(dropped.size(), 3u);
  EXPECT_NE(dropped[2].find("dropped a malformed link report"), std::string::npos) << dropped[2];
  EXPECT_TRUE(intake.run_ended());
  EXPECT_TRUE(intake.take_commands().front().final);
  EXPECT_FALSE(intake.run_ended());
}

TEST(Robot, UnknownIdIsRejected) {
  const Scenario s = test::paper_scenario();
  EXPECT_THROW(RobotAgent(s, 3), std::invalid_argument);
}

}  // namespace
}  // namespace cas
