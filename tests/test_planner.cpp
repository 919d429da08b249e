// Planning (eqs. 13-15): the argmax and its tie-break, the registry, the
// baselines, and the robot's objective recomputed independently.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "cas/channel.hpp"
#include "cas/detection.hpp"
#include "cas/detection.hpp"
#include "cas/planner.hpp"
#include "cas/rng.hpp"
#include "robot_agent.hpp"
#include "simulation.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

struct FakeInput {
  Grid grid{10, 10, 1.0};
  std::vector<Cell> candidates{11, 12, 13};
  std::vector<double> sensing, log_connect;
  PlanInput input() {
    PlanInput in;
    in.grid = &grid;
    in.current = 12;
    in.candidates = &candidates;
    in.robot = 0;
    in.step = 5;
    in.seed = 42;
    in.sensing = [this]() -> const std::vector<double>& { return sensing; };
    in.log_connect = [this]() -> const std::vector<double>& { return log_connect; };
    return in;
  }
};

TEST(Planner, FirstArgmaxBreaksTiesByOrder) {
  EXPECT_EQ(first_argmax({1.0, 3.0, 3.0, 2.0}), 1u);
  EXPECT_EQ(first_argmax({-INFINITY, -INFINITY}), 0u);
  EXPECT_EQ(first_argmax({5.0}), 0u);
}

// Hand-computed case: E[lambda] = (0.9, 0.2, 0.5), sensing bracket = (1, 4, 2):
// J = (0.9, 0.8, 1.0) so comm_aware picks candidate 2; sensing_only the
// largest bracket (1); comm_only the largest E[lambda] (0).
TEST(Planner, HandComputedArgmax) {
  FakeInput f;
  f.sensing = {1.0, 4.0, 2.0};
  f.log_connect = {std::log(0.9), std::log(0.2), std::log(0.5)};
  const Scenario s;
  const Grid g(s.workspace);
  EXPECT_EQ(make_planner("comm_aware", s, g, 0)->choose(f.input()), 2u);
  EXPECT_EQ(make_planner("sensing_only", s, g, 0)->choose(f.input()), 1u);
  EXPECT_EQ(make_planner("comm_only", s, g, 0)->choose(f.input()), 0u);
}

// Far from the base station E[lambda] underflows to 0 in linear form; the log
// domain still ranks the candidates: e^-800 * 1 < e^-790 * 1.
TEST(Planner, CommAwareRanksUnderflowedProbabilities) {
  FakeInput f;
  f.sensing = {1.0, 1.0, 1.0};
  f.log_connect = {-800.0, -790.0, -795.0};
  const Scenario s;
  EXPECT_EQ(make_planner("comm_aware", s, Grid(s.workspace), 0)->choose(f.input()), 1u);
}

// comm_aware skips candidates whose E[lambda] times the sensing bound cannot
// beat the best J found; over many random cases (with ties) it must choose
// exactly what the full argmax chooses.
TEST(Planner, CommAwarePruningGivesTheFullArgmax) {
  const Scenario s;
  const Grid g(s.workspace);
  auto p = make_planner("comm_aware", s, g, 0);
  Rng rng(11, Purpose::planner);
  for (int trial = 0; trial < 5000; ++trial) {
    FakeInput f;
    const std::size_t n = 1 + rng.below(49);
    f.candidates.assign(n, 0);
    const double ub = 1.0 + 10 * rng.uniform();
    for (std::size_t i = 0; i < n; ++i) {
      // Coarse values so that ties happen.
      f.log_connect.push_back(-static_cast<double>(rng.below(6)));
      f.sensing.push_back(ub * static_cast<double>(1 + rng.below(4)) / 4.0);
    }
    PlanInput full = f.input();
    const std::size_t expect = p->choose(full);
    PlanInput pruned = f.input();
    int evaluated = 0;
    pruned.sensing_one = [&](std::size_t i) { ++evaluated; return f.sensing[i]; };
    pruned.sensing_upper_bound = ub;
    ASSERT_EQ(p->choose(pruned), expect) << "trial " << trial;
    ASSERT_LE(evaluated, static_cast<int>(n));
  }
}

// The bound behind the pruning: I(S + w) - I(S) <= w max_slope for the table
// (what the robot sums) at every prior.
TEST(Planner, SensingGainBoundHolds) {
  for (double prior : {0.5, 0.1, 0.9, 0.3}) {
    const auto table = InformationTable::shared(decision_threshold(prior));
    Rng rng(5, Purpose::sensing);
    double worst = 0;
    for (int i = 0; i < 200000; ++i) {
      const double S = (i % 3 == 0) ? rng.uniform() : 6000 * rng.uniform() * rng.uniform();
      const double w = 30 * rng.uniform();
      const double gain = (*table)(S + w) - (*table)(S);
      worst = std::max(worst, gain / (w * table->max_slope()));
      ASSERT_LE(gain, w * table->max_slope()) << "prior " << prior << " S " << S << " w " << w;
    }
    EXPECT_GT(worst, 0.9);  // and the bound is tight
  }
}

TEST(Planner, RegistryListsAndRejectsNames) {
  const auto names = known_strategies();
  for (const char* n : {"comm_aware", "sensing_only", "comm_only", "lawnmower", "random"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
  const Scenario s;
  try {
    make_planner("nope", s, Grid(s.workspace), 0);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("comm_aware"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("nope"), std::string::npos);
  }
}

TEST(Planner, RegisteredStrategyIsUsable) {
  struct Last final : Planner {
    std::size_t choose(const PlanInput& in) override { return in.candidates->size() - 1; }
  };
  register_planner("test_last", [](const Scenario&, const Grid&, std::uint32_t) { return std::make_unique<Last>(); });
  FakeInput f;
  const Scenario s;
  EXPECT_EQ(make_planner("test_last", s, Grid(s.workspace), 0)->choose(f.input()), 2u);
}

TEST(Planner, RandomIsAPureFunctionOfSeedRobotStep) {
  FakeInput f;
  f.candidates.assign(49, 0);
  const Scenario s;
  const Grid g(s.workspace);
  auto p = make_planner("random", s, g, 0);
  std::vector<int> counts(49, 0);
  for (std::uint32_t step = 1; step <= 4900; ++step) {
    auto in = f.input();
    in.step = step;
    const auto a = p->choose(in);
    EXPECT_EQ(a, make_planner("random", s, g, 0)->choose(in));
    ++counts[a];
  }
  // 100 expected per candidate; 5 sigma of a binomial(4900, 1/49) is 49.
  for (int c : counts) EXPECT_NEAR(c, 100, 50);
}

TEST(Planner, LawnmowerSweepsItsStrip) {
  Scenario s = test::paper_scenario();
  s.planner.strategy = "lawnmower";
  s.steps = 150;
  Simulation sim(s);
  std::set<int> columns;
  double xmin = 1e9, xmax = -1e9;
  for (int k = 0; k < s.steps; ++k) {
    sim.step();
    const auto p = Grid(s.workspace).centre(sim.robot(0).position());
    xmin = std::min(xmin, p[0]), xmax = std::max(xmax, p[0]);
  }
  // Robot 0 owns the strip [0, 10) m and sweeps lanes 4.5 m apart across it.
  EXPECT_LT(xmin, 3.0);
  EXPECT_GT(xmax, 6.0);
  EXPECT_LT(xmax, 10.0 + 2.0);
}

// The robot's objective (eq. 13-14) recomputed from its state with the exact
// information function, the base station's copy of S at the robot's last kept
// map (for the backlog C_k) and the predictor; its move is the argmax (eq. 15).
TEST(Planner, RobotObjectiveMatchesIndependentComputation) {
  Scenario s = test::paper_scenario();
  Simulation sim(s);
  for (int k = 0; k < 30; ++k) sim.step();
  const std::uint32_t id = 1;
  RobotAgent& r = sim.robot(id);
  const Grid g(s.workspace);
  for (const auto& row : sim.base_station().last_rows())
    r.on_link_report({row.robot, row.step, *g.cell_at({row.x_m, row.y_m}), row.power_db, row.connected});
  // A window of radius d_max is exactly the candidate set, in candidate order.
  const ObjectiveDump d = r.objective_window(s.motion.d_max_m);
  ASSERT_GE(d.cells.size(), 20u);

  const double t = decision_threshold(s.prior), area = g.cell_area_m2();
  const SensingModel sm(s.sensing, g);
  const auto& S = r.information_sums();
  double backlog = 0.0;  // int KL(S_k) - int KL(S_kappa)
  for (Cell c = 0; c < g.size(); ++c)
    backlog += area * (information(S[c], t) - information(sim.base_station().information_sum(id, c), t));
  std::vector<Point2> q;
  for (Cell c : d.cells) q.push_back(g.centre(c));
  std::vector<Prediction> pred;
  r.predictor().predict(g.centre(r.position()), q, pred);
  const double p_th = LinkModel(s.channel).power_threshold_db();
  std::vector<double> J;
  for (std::size_t i = 0; i < d.cells.size(); ++i) {
    double gain = 0.0;
    sm.for_each(g, d.cells[i],
                [&](Cell c, const DiskCell& dc) { gain += information(S[c] + dc.weight, t) - information(S[c], t); });
    const double sensing = backlog + area * gain;
    const double comm = q_function((p_th - pred[i].mean_db) / pred[i].std_db);  // eq. 13
    EXPECT_NEAR(d.sensing[i], sensing, 1e-6 * std::max(1.0, sensing)) << i;  // table vs exact I(S)
    EXPECT_NEAR(d.comm[i], comm, 1e-12) << i;
    J.push_back(comm * sensing);
  }
  sim.step();
  EXPECT_EQ(sim.robot(id).position(), d.cells[first_argmax(J)]);
}

}  // namespace
}  // namespace cas
