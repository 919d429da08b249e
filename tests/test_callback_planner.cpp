// The planner hook (robot_agent/callback_planner.hpp): a function given the
// view of eqs. 13-15 reproduces the built-in strategies' choices exactly,
// the view's parts agree with each other, and a bad index is an error that
// names the robot and the step.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "callback_planner.hpp"
#include "cas/channel.hpp"
#include "cas/detection.hpp"
#include "simulation.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

// Every trajectory row of a run: (robot, step, x, y, connected, power).
std::vector<TrajectoryRow> trajectory(Simulation& sim, int steps) {
  std::vector<TrajectoryRow> out;
  for (int k = 0; k < steps; ++k) {
    sim.step();
    const auto& rows = sim.base_station().last_rows();
    out.insert(out.end(), rows.begin(), rows.end());
  }
  return out;
}

void expect_same(const std::vector<TrajectoryRow>& a, const std::vector<TrajectoryRow>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].robot, b[i].robot);
    EXPECT_EQ(a[i].x_m, b[i].x_m) << "row " << i;
    EXPECT_EQ(a[i].y_m, b[i].y_m) << "row " << i;
    EXPECT_EQ(a[i].power_db, b[i].power_db) << "row " << i;
  }
}

PlannerFactory callback(CandidateChooser f) {
  return [f](const Scenario&, const Grid&, std::uint32_t) { return make_callback_planner(f); };
}

double log_or_minus_inf(double x) { return x > 0 ? std::log(x) : -std::numeric_limits<double>::infinity(); }

struct Case {
  const char* strategy;
  CandidateChooser choose;
};

TEST(CallbackPlanner, ReproducesTheBuiltInStrategies) {
  const std::vector<Case> cases = {
      // comm_only: the first maximum of log E[lambda].
      {"comm_only", [](const CandidateView& v) { return first_argmax(*v.log_connect); }},
      // sensing_only: the first maximum of the bracket of eq. 14.
      {"sensing_only", [](const CandidateView& v) { return first_argmax(*v.sensing); }},
      // comm_aware: the first maximum of log J = log E[lambda] + log(bracket) (eq. 15), which
      // its pruned search finds too.
      {"comm_aware", [](const CandidateView& v) {
         std::vector<double> j(v.candidates->size());
         for (std::size_t i = 0; i < j.size(); ++i) j[i] = (*v.log_connect)[i] + log_or_minus_inf((*v.sensing)[i]);
         return first_argmax(j);
       }},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.strategy);
    Scenario s = test::paper_scenario();
    s.steps = 60;
    s.planner.strategy = c.strategy;
    Simulation built_in(s), mine(s, callback(c.choose));
    expect_same(trajectory(built_in, s.steps), trajectory(mine, s.steps));
  }
}

TEST(CallbackPlanner, TheViewsPartsAgree) {
  Scenario s = test::paper_scenario();
  s.steps = 12;
  const double p_th = LinkModel(s.channel).power_threshold_db();
  const Grid g(s.workspace);
  int calls = 0;
  Simulation sim(s, callback([&](const CandidateView& v) {
    ++calls;
    const std::size_t n = v.candidates->size();
    EXPECT_EQ(n, 49u);  // the cells within d_max = 2 m at 0.5 m cells, away from the border
    EXPECT_EQ(v.mean_db->size(), n);
    EXPECT_EQ(v.std_db->size(), n);
    EXPECT_EQ(v.sensing->size(), n);
    EXPECT_EQ(v.steps_total, 12u);
    for (std::size_t i = 0; i < n; ++i) {
      // Eq. 13 from the prediction: the same double as the planner's log E[lambda].
      EXPECT_EQ((*v.log_connect)[i], log_q((p_th - (*v.mean_db)[i]) / (*v.std_db)[i]));
      EXPECT_GE((*v.sensing)[i], v.backlog);
      EXPECT_LE(g.distance_m((*v.candidates)[i], v.current), s.motion.d_max_m + 1e-9);
    }
    EXPECT_GT((*v.information)[v.current], 0.0);  // sensed there at the last step
    return n / 2;                                 // the centre: stay put
  }));
  trajectory(sim, s.steps);
  EXPECT_EQ(calls, 3 * 11);
}

TEST(CallbackPlanner, AnIndexOutOfRangeNamesTheRobotAndStep) {
  Scenario s = test::paper_scenario();
  Simulation sim(s, callback([](const CandidateView& v) { return v.robot == 2 ? std::size_t{49} : std::size_t{0}; }));
  sim.step();
  try {
    sim.step();
    FAIL() << "no error";
  } catch (const PlannerChoiceError& e) {
    EXPECT_STREQ(e.what(), "robot 2, step 2: the planner chose candidate 49 of 49 (0..48)");
  }
}

}  // namespace
}  // namespace cas
