// Monte Carlo studies: the confidence intervals, and that a batch gives the
// same runs whatever the number of threads and the same as single runs.
#include <gtest/gtest.h>

#include <cmath>

#include "montecarlo.hpp"
#include "simulation.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

// x = (1, 2, 3, 4): mean 2.5, sample sd sqrt(5/3) = 1.29099, t(3) = 3.182,
// half-width 3.182 * 1.29099 / 2 = 2.05397.
TEST(MonteCarlo, MeanAndConfidenceInterval) {
  const MeanCi m = mean_ci95({1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(m.mean, 2.5);
  EXPECT_NEAR(m.ci95, 3.182 * std::sqrt(5.0 / 3.0) / 2.0, 1e-12);
  EXPECT_EQ(mean_ci95({7}).ci95, 0.0);
  EXPECT_EQ(mean_ci95({}).mean, 0.0);
  EXPECT_DOUBLE_EQ(student_t975(1), 12.706);
  EXPECT_DOUBLE_EQ(student_t975(30), 2.042);
  EXPECT_DOUBLE_EQ(student_t975(1000), 1.96);
  for (int d = 1; d < 200; ++d) EXPECT_GE(student_t975(d), student_t975(d + 1));
}

TEST(MonteCarlo, AggregateGroupsByStrategyInOrder) {
  std::vector<RunSummary> r = {{"b", 1, 0.1, 0, 0, 0, 0.5, 0}, {"a", 1, 0.3, 0, 0, 0, 1.0, 0}, {"b", 2, 0.2, 0, 0, 0, 0.7, 0}};
  const auto rows = aggregate(r);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].strategy, "b");
  EXPECT_EQ(rows[0].runs, 2);
  EXPECT_NEAR(rows[0].final_error_bound.mean, 0.15, 1e-15);
  EXPECT_NEAR(rows[0].connected_fraction.mean, 0.6, 1e-15);
  EXPECT_EQ(aggregate_csv(rows).substr(0, 44), "strategy,runs,final_error_bound_mean,final_e");
}

TEST(MonteCarlo, BatchIsIndependentOfThreadsAndEqualsSingleRuns) {
  Scenario s = test::paper_scenario();
  s.steps = 40;
  s.seed = 5;
  const auto dir = test::temp_dir("mc");
  const auto one = run_batch(s, {"comm_aware", "random"}, 3, 1, dir / "j1");
  const auto two = run_batch(s, {"comm_aware", "random"}, 3, 2, dir / "j2");
  ASSERT_EQ(one.size(), 6u);
  for (std::size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].strategy, two[i].strategy);
    EXPECT_EQ(one[i].seed, two[i].seed);
    EXPECT_EQ(one[i].final_error_bound, two[i].final_error_bound);
    EXPECT_EQ(one[i].time_averaged_error_bound, two[i].time_averaged_error_bound);
    EXPECT_EQ(test::read_file(dir / "j1" / "runs" / one[i].strategy / ("seed-" + std::to_string(one[i].seed)) / "metrics.csv"),
              test::read_file(dir / "j2" / "runs" / one[i].strategy / ("seed-" + std::to_string(one[i].seed)) / "metrics.csv"));
  }
  // Run (random, seed 6) is the single run of that seed and strategy.
  Scenario single = s;
  single.seed = 6;
  single.planner.strategy = "random";
  Simulation sim(single);
  StepStatus st;
  for (int k = 0; k < single.steps; ++k) st = sim.step();
  EXPECT_EQ(one[4].seed, 6u);
  EXPECT_EQ(one[4].strategy, "random");
  EXPECT_EQ(one[4].final_error_bound, st.error_bound);
  std::filesystem::remove_all(dir);
}

// "NAME:KEY=VALUE..." runs NAME with planner.NAME.KEY = VALUE, labelled by the text.
TEST(MonteCarlo, StrategyVariantsSetTheirPlannersKeys) {
  const auto v = parse_variant("horizon:connect_weight=30:steps=4");
  EXPECT_EQ(v.label, "horizon:connect_weight=30:steps=4");
  EXPECT_EQ(v.strategy, "horizon");
  const std::vector<std::string> want{"planner.horizon.connect_weight=30", "planner.horizon.steps=4",
                                      "planner.strategy=horizon"};
  EXPECT_EQ(v.overrides, want);
  const Scenario s = apply_variant(test::paper_scenario(), v);
  EXPECT_EQ(s.name, "paper");
  EXPECT_EQ(s.planner.strategy, "horizon");
  EXPECT_EQ(s.planner.horizon.connect_weight, 30.0);
  EXPECT_EQ(s.planner.horizon.steps, 4);
  EXPECT_EQ(parse_variant("lawnmower").overrides, std::vector<std::string>{"planner.strategy=lawnmower"});
  for (const char* bad : {":steps=3", "horizon:steps", "horizon:=3", "horizon:steps="})
    EXPECT_THROW(parse_variant(bad), ConfigError) << bad;
  try {
    apply_variant(test::paper_scenario(), parse_variant("horizon:steps=0"));
    ADD_FAILURE() << "steps=0 accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("planner.horizon.steps"), std::string::npos) << e.what();
  }
  // A batch labels its rows and folders by the variant.
  Scenario shortrun = test::paper_scenario();
  shortrun.steps = 5;
  const auto dir = test::temp_dir("mc_variant");
  const auto runs = run_batch(shortrun, {"horizon:connect_weight=5"}, 1, 1, dir);
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0].strategy, "horizon:connect_weight=5");
  EXPECT_TRUE(std::filesystem::exists(dir / "runs" / "horizon:connect_weight=5" / "seed-1" / "metrics.csv"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cas
