// The lockstep and fault policies (cas_dds/peer.hpp, coordinator.hpp,
// step_driver.hpp) driven with a fake clock: no DDS, no sleeping; each case
// is a scenario the end-to-end tests meet through Fast DDS timing (a robot
// killed or paused, a restart with and without checkpoints, a late message,
// a duplicate identity, the end of a run).
#include <gtest/gtest.h>

#include "cas_dds/coordinator.hpp"
#include "cas_dds/step_driver.hpp"

namespace {

using namespace std::chrono_literals;
using cas_dds::FakeClock;
using cas_dds::PeerId;
using cas_dds::PeerState;
using cas_dds::PeerTable;
using cas_dds::PeerView;

const PeerId kEmu{"emulator", 0};
PeerId robot(std::uint32_t i) { return {"robot", i}; }

// Three robots and the emulator, every one ready, one incarnation each.
PeerTable team(std::uint32_t robots = 3) {
  PeerTable t;
  t[kEmu] = {PeerState::ready, 1, false};
  for (std::uint32_t i = 0; i < robots; ++i) t[robot(i)] = {PeerState::ready, 1, false};
  return t;
}

cas_dds::LockstepOptions options(bool resumable) {
  cas_dds::LockstepOptions o;
  o.resumable = resumable;
  o.step_timeout = 5000ms;
  o.grace = 2000ms;
  return o;
}

struct Coordinated : ::testing::Test {
  FakeClock clock;
  PeerTable peers = team();
  cas_dds::StepCoordinator make(bool resumable, std::vector<std::uint32_t> lost_before = {}, bool resumed = false) {
    cas_dds::StepCoordinator c(options(resumable), clock, 3, std::move(lost_before), resumed);
    c.start(peers);
    c.opened(7);
    return c;
  }
};

TEST_F(Coordinated, NothingHappensWhileEveryPeerIsThere) {
  auto c = make(true);
  clock.advance(4900ms);
  const auto a = c.losses(peers);
  EXPECT_FALSE(a.abort);
  EXPECT_TRUE(a.lost.empty());
  const auto w = c.waiting(peers, {0, 1, 2});
  EXPECT_TRUE(w.lost.empty());
  EXPECT_FALSE(w.announce);  // nobody away, no rejoin, this node not resumed
  EXPECT_EQ(c.live(), (std::vector<std::uint32_t>{0, 1, 2}));
}

TEST_F(Coordinated, ARobotWhoseLivelinessLapsedPastTheGraceIsLost) {
  auto c = make(false);
  peers[robot(1)].state = PeerState::lapsed;  // within the grace: still counts
  EXPECT_TRUE(c.losses(peers).lost.empty());
  peers[robot(1)].state = PeerState::lost;
  const auto a = c.losses(peers);
  ASSERT_EQ(a.lost.size(), 1u);
  EXPECT_EQ(a.lost[0].robot, 1u);
  EXPECT_EQ(a.lost[0].why, "no liveliness for more than 2 s");
  EXPECT_EQ(c.live(), (std::vector<std::uint32_t>{0, 2}));
  EXPECT_EQ(c.lost(), (std::vector<std::uint32_t>{1}));
  EXPECT_TRUE(c.losses(peers).lost.empty());  // lost once
}

TEST_F(Coordinated, ARestartWithoutCheckpointsIsALossAndTheEmulatorsEndsTheRun) {
  auto c = make(false);
  peers[robot(2)].incarnations = 2;
  const auto a = c.losses(peers);
  ASSERT_EQ(a.lost.size(), 1u);
  EXPECT_EQ(a.lost[0].robot, 2u);
  EXPECT_NE(a.lost[0].why.find("cannot rejoin a run without --checkpoint-dir"), std::string::npos);
  peers[kEmu].incarnations = 2;
  const auto b = c.losses(peers);
  ASSERT_TRUE(b.abort);
  EXPECT_NE(b.abort->find("restarted"), std::string::npos);
}

TEST_F(Coordinated, ALostEmulatorEndsTheRun) {
  auto c = make(true);
  peers[kEmu].state = PeerState::lost;
  const auto a = c.losses(peers);
  ASSERT_TRUE(a.abort);
  EXPECT_EQ(*a.abort, "no liveliness for more than 2 s");
}

TEST_F(Coordinated, ARobotWhoseOutcomeMissesTheDeadlineIsLost) {
  auto c = make(false);
  clock.advance(5000ms);  // at the deadline: not past it
  EXPECT_TRUE(c.waiting(peers, {1}).lost.empty());
  clock.advance(1ms);
  const auto a = c.waiting(peers, {1});
  ASSERT_EQ(a.lost.size(), 1u);
  EXPECT_EQ(a.lost[0].robot, 1u);
  EXPECT_EQ(a.lost[0].why, "no outcome within the step deadline of 5 s");
  // The next step has a deadline of its own.
  c.opened(8);
  clock.advance(4s);
  EXPECT_TRUE(c.waiting(peers, {0}).lost.empty());
}

TEST_F(Coordinated, APausedRobotIsWaitedForWithCheckpointsAndLostByTheDeadlineWithout) {
  peers[robot(0)].state = PeerState::lapsed;
  auto with = make(true);
  auto without = make(false);
  clock.advance(6s);
  EXPECT_TRUE(with.waiting(peers, {0}).lost.empty());  // a peer away: the deadline waits
  EXPECT_EQ(without.waiting(peers, {0}).lost.size(), 1u);
}

TEST_F(Coordinated, ARestartedRobotRejoinsAndTheStepIsAnnouncedAgain) {
  auto c = make(true);
  c.announced();
  peers[robot(1)] = {PeerState::starting, 2, false};  // a new process, not ready yet
  auto a = c.losses(peers);
  EXPECT_TRUE(a.lost.empty());
  a = c.waiting(peers, {1});
  ASSERT_EQ(a.restarts.size(), 1u);
  EXPECT_EQ(a.restarts[0].node, "robot_1");
  EXPECT_EQ(a.restarts[0].step, 7u);
  EXPECT_FALSE(a.announce);  // less than a period since the last command
  // While it is away: again every period, and the deadline waits.
  clock.advance(1001ms);
  a = c.waiting(peers, {1});
  EXPECT_TRUE(a.announce);
  EXPECT_TRUE(a.restarts.empty());  // noticed once
  c.announced();
  clock.advance(500ms);
  EXPECT_FALSE(c.waiting(peers, {1}).announce);
  clock.advance(10s);
  c.announced();
  EXPECT_TRUE(c.waiting(peers, {1}).lost.empty());
  // Ready again: announced at once, whatever the period.
  peers[robot(1)].state = PeerState::ready;
  a = c.waiting(peers, {1});
  EXPECT_TRUE(a.announce);
  ASSERT_EQ(a.notes.size(), 1u);
  EXPECT_EQ(a.notes[0], "robot 1 rejoined at step 7");
  c.announced();
  // For the rejoin window after it: every period; then no more.
  clock.advance(1001ms);
  EXPECT_TRUE(c.waiting(peers, {1}).announce);
  c.announced();
  clock.advance(9s);
  EXPECT_FALSE(c.waiting(peers, {1}).announce);
}

TEST_F(Coordinated, AResumedCoordinatorAnnouncesAgainThroughTheRejoinWindow) {
  auto c = make(true, {}, /*resumed=*/true);
  c.announced();
  clock.advance(1001ms);
  EXPECT_TRUE(c.waiting(peers, {0}).announce);
  c.announced();
  clock.advance(9500ms);  // 10.5 s after start(): the window is closed
  EXPECT_FALSE(c.waiting(peers, {0}).announce);
}

TEST_F(Coordinated, RobotsLostBeforeARestartAreNotWaitedForAgain) {
  peers[robot(2)].state = PeerState::unseen;
  auto c = make(true, {2});
  EXPECT_EQ(c.live(), (std::vector<std::uint32_t>{0, 1}));
  EXPECT_EQ(c.lost(), (std::vector<std::uint32_t>{2}));
  EXPECT_FALSE(c.is_live(2));
  clock.advance(1001ms);
  EXPECT_FALSE(c.waiting(peers, {}).announce);  // the lost robot unseen is no peer away
  EXPECT_TRUE(c.losses(peers).lost.empty());
}

struct Ending : ::testing::Test {
  FakeClock clock;
  PeerTable peers = team();
  std::vector<PeerId> watched{kEmu, robot(0), robot(1), robot(2)};
  cas_dds::RunEnd make(bool resumable, std::vector<std::uint32_t> lost = {}) {
    return cas_dds::RunEnd(options(resumable), clock, watched, std::move(lost), 151, peers);
  }
  void goodbye(const PeerId& p) { peers[p].finished = true; }
  void goodbye_all() {
    for (const auto& w : watched) goodbye(w);
  }
};

TEST_F(Ending, TheRunEndsWhenEveryPeerHasSaidGoodbye) {
  auto e = make(true);
  goodbye(kEmu);
  goodbye(robot(0));
  goodbye(robot(2));
  EXPECT_FALSE(e.poll(peers, 10s).done);
  peers[robot(1)].state = PeerState::lapsed;  // a clean exit after its goodbye
  goodbye(robot(1));
  const auto a = e.poll(peers, 10s);
  EXPECT_TRUE(a.done);
  EXPECT_FALSE(a.gave_up);
}

TEST_F(Ending, LostPeersAndRobotsLostInTheRunAreNotWaitedFor) {
  auto e = make(true, {2});
  goodbye(kEmu);
  goodbye(robot(0));
  peers[robot(1)].state = PeerState::lost;
  EXPECT_TRUE(e.poll(peers, 10s).done);
}

TEST_F(Ending, APeerKilledBeforeItsGoodbyeGetsTheFinalCommandAgainOnceRestarted) {
  auto e = make(true);
  goodbye(kEmu);
  goodbye(robot(0));
  goodbye(robot(2));
  peers[robot(1)].state = PeerState::lapsed;
  auto a = e.poll(peers, 10s);
  EXPECT_FALSE(a.done);
  EXPECT_FALSE(a.announce);
  peers[robot(1)] = {PeerState::starting, 2, false};
  a = e.poll(peers, 10s);
  ASSERT_EQ(a.restarts.size(), 1u);
  EXPECT_EQ(a.restarts[0].node, "robot_1");
  EXPECT_EQ(a.restarts[0].step, 151u);
  EXPECT_FALSE(a.announce);
  peers[robot(1)].state = PeerState::ready;
  a = e.poll(peers, 10s);
  EXPECT_TRUE(a.announce);  // at once
  EXPECT_FALSE(a.done);
  goodbye(robot(1));
  EXPECT_TRUE(e.poll(peers, 10s).done);
}

TEST_F(Ending, WithoutCheckpointsARestartedPeerIsNotWaitedFor) {
  auto e = make(false);
  goodbye(kEmu);
  goodbye(robot(0));
  goodbye(robot(2));
  peers[robot(1)] = {PeerState::ready, 2, false};
  const auto a = e.poll(peers, 10s);
  EXPECT_TRUE(a.done);
  EXPECT_TRUE(a.restarts.empty());
}

TEST_F(Ending, AResumedBaseStationTakesPeersUnseenForTheGraceTimeAsEnded) {
  PeerTable none;
  for (const auto& w : watched) none[w] = {};
  peers = none;
  auto e = make(true);
  EXPECT_FALSE(e.poll(peers, 1999ms).done);
  // One appears (it was still there): the first sighting is no restart.
  peers[robot(0)] = {PeerState::ready, 1, false};
  auto a = e.poll(peers, 2001ms);
  EXPECT_TRUE(a.restarts.empty());
  EXPECT_FALSE(a.done);
  goodbye(robot(0));
  EXPECT_TRUE(e.poll(peers, 2001ms).done);
}

TEST_F(Ending, APeerThatNeverSaysGoodbyeGetsTheFinalCommandEachPeriodThenIsGivenUp) {
  auto e = make(true);
  goodbye(kEmu);
  goodbye(robot(0));
  goodbye(robot(2));
  EXPECT_FALSE(e.poll(peers, 10s).announce);
  clock.advance(1001ms);
  const auto again = e.poll(peers, 10s);
  EXPECT_TRUE(again.announce);
  EXPECT_EQ(again.waiting, (std::vector<PeerId>{robot(1)}));  // sent again to robot 1 alone
  EXPECT_FALSE(e.poll(peers, 10s).announce);
  clock.advance(6000ms);  // 7.001 s: the timeout (5 s) + grace (2 s) is past
  const auto a = e.poll(peers, 20s);
  EXPECT_TRUE(a.done);
  ASSERT_TRUE(a.gave_up);
  EXPECT_NE(a.gave_up->find("robot 1 did not end the run within 7 s"), std::string::npos);
}

struct Driven : ::testing::Test {
  FakeClock clock;
  bool reports = true;
  std::function<bool(const cas::StepCommand&)> in = [this](const cas::StepCommand&) { return reports; };
  cas_dds::StepDriver make(bool resumable = false, std::uint32_t last = 0, bool restored = false,
                           bool resume = false) {
    return cas_dds::StepDriver({1, resumable, resume, 30.0, 45.0, 2.0}, clock, last, restored);
  }
  static cas::StepCommand cmd(std::uint32_t step, bool final = false, std::vector<std::uint32_t> lost = {}) {
    return {step, {}, final, std::move(lost)};
  }
  cas_dds::StepDriver::Action next(cas_dds::StepDriver& d, std::chrono::milliseconds gap = 250ms,
                                   bool continued = false) {
    return d.next(gap, continued, in);
  }
};
using Kind = cas_dds::StepDriver::Action::Kind;

TEST_F(Driven, StepsAreActedInOrderOnceEachAndTheFinalCommandEndsTheRun) {
  auto d = make();
  EXPECT_EQ(next(d).kind, Kind::idle);
  d.receive({cmd(1), cmd(2)});
  auto a = next(d);
  ASSERT_EQ(a.kind, Kind::act);
  EXPECT_EQ(a.step, 1u);
  d.acted(1);
  a = next(d);
  ASSERT_EQ(a.kind, Kind::act);
  EXPECT_EQ(a.step, 2u);
  d.acted(2);
  d.receive({cmd(2)});  // a repeat is skipped
  EXPECT_EQ(next(d).kind, Kind::idle);
  d.receive({cmd(3, true)});
  EXPECT_EQ(next(d).kind, Kind::finish);
  EXPECT_EQ(d.last_step(), 2u);
}

TEST_F(Driven, AStepAnnouncedAfterAGapFails) {
  auto d = make(false, 4, true, true);
  d.receive({cmd(6)});
  const auto a = next(d);
  EXPECT_EQ(a.kind, Kind::fail);
  EXPECT_EQ(a.message, "step 6 announced after step 4: steps were missed");
}

TEST_F(Driven, ACommandDeclaringThisRobotLostStopsItBeforeItActs) {
  auto d = make();
  d.receive({cmd(1), cmd(2, false, {0, 1})});
  const auto a = next(d);
  EXPECT_EQ(a.kind, Kind::fail);
  EXPECT_NE(a.message.find("declared robot 1 lost (step 2, this robot at step 0)"), std::string::npos);
}

TEST_F(Driven, ALaterStepBeforeAnyIsADuplicateIdentityUnlessResumed) {
  auto fresh = make();
  fresh.receive({cmd(5)});
  const auto a = next(fresh);
  EXPECT_EQ(a.kind, Kind::duplicate);
  EXPECT_NE(a.message.find("duplicate identity: this run is already at step 5"), std::string::npos);
  // Resumed before its first checkpoint, it is no duplicate: it missed steps.
  auto resumed = make(true, 0, false, /*resume=*/true);
  resumed.receive({cmd(5)});
  const auto b = next(resumed);
  EXPECT_EQ(b.kind, Kind::fail);
  EXPECT_EQ(b.message, "step 5 announced after step 0: steps were missed");
  auto first = make(true, 0, false, /*resume=*/true);
  first.receive({cmd(1)});
  EXPECT_EQ(next(first).kind, Kind::act);
}

TEST_F(Driven, AStepWaitsForItsReportsThenTimesOut) {
  auto d = make();
  d.receive({cmd(1)});
  d.acted(1);
  d.receive({cmd(2)});
  reports = false;
  EXPECT_EQ(next(d).kind, Kind::idle);
  clock.advance(30s);
  EXPECT_EQ(next(d).kind, Kind::idle);
  clock.advance(1ms);
  const auto a = next(d);
  EXPECT_EQ(a.kind, Kind::fail);
  EXPECT_EQ(a.message, "timed out after 30 s waiting for the link reports of step 1");
  // A late report in time resets the wait.
  auto e = make();
  e.receive({cmd(1)});
  e.acted(1);
  e.receive({cmd(2)});
  EXPECT_EQ(next(e).kind, Kind::idle);
  clock.advance(20s);
  reports = true;
  EXPECT_EQ(next(e).kind, Kind::act);
  e.acted(2);
  e.receive({cmd(3)});
  reports = false;
  EXPECT_EQ(next(e).kind, Kind::idle);
  clock.advance(20s);
  EXPECT_EQ(next(e).kind, Kind::idle);  // 20 s since step 3 waits, not 40
}

TEST_F(Driven, StepsAnnouncedAgainHaveTheirMapsPublishedAgainWithCheckpointsOnly) {
  auto d = make(true);
  EXPECT_TRUE(d.receive({cmd(1)}).empty());
  d.acted(1);
  EXPECT_EQ(d.receive({cmd(1)}), (std::vector<std::uint32_t>{1}));  // re-announced
  EXPECT_TRUE(d.receive({cmd(2)}).empty());                          // new
  EXPECT_TRUE(d.receive({cmd(3, true)}).empty());                    // the final command
  auto plain = make(false);
  plain.receive({cmd(1)});
  plain.acted(1);
  EXPECT_TRUE(plain.receive({cmd(1)}).empty());
  // After a resume the first command counts as announced again.
  auto resumed = make(true, 40, true, true);
  EXPECT_EQ(resumed.receive({cmd(41)}), (std::vector<std::uint32_t>{41}));
  EXPECT_TRUE(resumed.receive({cmd(42)}).empty());
  EXPECT_TRUE(resumed.receive({cmd(45)}).empty());  // beyond the next step: no map to send
}

TEST_F(Driven, APauseLongerThanTheLeaseSettlesBeforeActing) {
  auto d = make();
  d.receive({cmd(1)});
  auto a = next(d, 1500ms);
  EXPECT_EQ(a.kind, Kind::idle);
  EXPECT_NE(a.warning.find("robot 1 was starved (1500 ms without asserting liveliness)"), std::string::npos);
  clock.advance(499ms);
  a = next(d, 1500ms);  // the same gap again: no second warning
  EXPECT_EQ(a.kind, Kind::idle);
  EXPECT_TRUE(a.warning.empty());
  clock.advance(1ms);
  EXPECT_EQ(next(d, 1500ms).kind, Kind::act);
  d.acted(1);
  // SIGCONT seen: settles whatever the gap.
  d.receive({cmd(2)});
  a = next(d, 100ms, /*continued=*/true);
  EXPECT_EQ(a.kind, Kind::idle);
  EXPECT_NE(a.warning.find("stopped and continued"), std::string::npos);
  clock.advance(500ms);
  EXPECT_EQ(next(d).kind, Kind::act);
  // A gap of exactly the lease is no pause.
  auto e = make();
  e.receive({cmd(1)});
  EXPECT_EQ(next(e, 1000ms).kind, Kind::act);
}

TEST_F(Driven, ADeclarationOfLossArrivingDuringThePauseWins) {
  auto d = make();
  d.receive({cmd(1)});
  EXPECT_EQ(next(d, 2500ms).kind, Kind::idle);
  d.receive({cmd(2, false, {1})});
  EXPECT_EQ(next(d, 2500ms).kind, Kind::fail);
}

TEST_F(Driven, TheBaseStationGoneOrSilentEndsTheRobot) {
  auto d = make();
  PeerView base{PeerState::ready, 1, false};
  EXPECT_FALSE(d.watch(base));
  clock.advance(45s);
  EXPECT_FALSE(d.watch(base));
  clock.advance(1ms);  // silent past the discovery timeout (45 s) before step 1
  auto why = d.watch(base);
  ASSERT_TRUE(why);
  EXPECT_EQ(*why, "timed out after 45 s waiting for step 1 from the base station (ready)");
  d.receive({cmd(1)});  // a command is a sign of the base station
  EXPECT_FALSE(d.watch(base));
  d.acted(1);
  clock.advance(30s);
  EXPECT_FALSE(d.watch(base));
  clock.advance(1ms);  // after step 1 the step timeout (30 s) applies
  why = d.watch(base);
  ASSERT_TRUE(why);
  EXPECT_EQ(*why, "timed out after 30 s waiting for step 2 from the base station (ready)");
  d.receive({cmd(2)});
  d.acted(2);
  EXPECT_FALSE(d.watch(base));
  base.state = PeerState::lost;
  why = d.watch(base);
  ASSERT_TRUE(why);
  EXPECT_EQ(*why, "the base station is gone after step 2 (no liveliness for more than 2 s)");
  base = {PeerState::ready, 2, false};
  EXPECT_TRUE(d.watch(base));               // restarted, no checkpoints
  EXPECT_FALSE(make(true).watch(base));     // restarted, with checkpoints: it resumes
}

TEST(PeerWatch, OneRuleForEveryNode) {
  EXPECT_FALSE(cas_dds::peer_gone({PeerState::ready, 1, false}, false, 2.0));
  EXPECT_FALSE(cas_dds::peer_gone({PeerState::lapsed, 1, false}, false, 2.0));
  EXPECT_FALSE(cas_dds::peer_gone({PeerState::unseen, 0, false}, false, 2.0));
  EXPECT_EQ(cas_dds::peer_gone({PeerState::lost, 1, false}, true, 10.0), "no liveliness for more than 10 s");
  EXPECT_TRUE(cas_dds::peer_gone({PeerState::ready, 2, false}, false, 2.0));
  EXPECT_FALSE(cas_dds::peer_gone({PeerState::ready, 2, false}, true, 2.0));
  EXPECT_EQ(PeerId({"robot", 4}).node_name(), "robot_4");
  EXPECT_EQ(PeerId({"emulator", 0}).node_name(), "channel_emulator");
  EXPECT_EQ(PeerId({"base", 0}).to_string(), "base_station");
}

}  // namespace
