// Whole runs: determinism, the monotone bound, and the paper's Fig. 4 claim
// (comm-aware robots stay connected once connected; sensing-only ones do not).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cas/simd.hpp"
#include "results_writer.hpp"
#include "simulation.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

struct RunOutput {
  std::string metrics, trajectories;
  nlohmann::json summary;
};

RunOutput run_to_files(const Scenario& s, const std::string& tag) {
  const auto dir = test::temp_dir(tag);
  {
    Simulation sim(s);
    ResultsWriter w(dir, false);
    for (int k = 0; k < s.steps; ++k) {
      const auto st = sim.step();
      w.write_step(st, sim.base_station().last_rows());
    }
    w.write_summary(s, sim.base_station(), 0.0);
  }
  RunOutput out{test::read_file(dir / "metrics.csv"), test::read_file(dir / "trajectories.csv"),
                nlohmann::json::parse(test::read_file(dir / "summary.json"))};
  std::filesystem::remove_all(dir);
  return out;
}

// A run refused after its files were opened (a duplicate identity found
// late) leaves no results; a restarted writer never removes a run's files.
TEST(ResultsWriter, DiscardRemovesOnlyWhatItCreated) {
  Scenario s = test::paper_scenario();
  s.steps = 3;
  const auto dir = test::temp_dir("discard");
  Simulation sim(s);
  ResultsWriter::Position at;
  {
    ResultsWriter w(dir, true);
    w.write_scenario(s);
    w.write_step(sim.step(), sim.base_station().last_rows());
    at = w.position();
    ResultsWriter again(dir, true, at);  // a restart continues the same files
    again.discard();
    EXPECT_TRUE(std::filesystem::exists(dir / "metrics.csv"));
    EXPECT_TRUE(std::filesystem::exists(dir / "scenario.yaml"));
    w.discard();
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "metrics.csv"));
  EXPECT_FALSE(std::filesystem::exists(dir / "trajectories.csv"));
  EXPECT_FALSE(std::filesystem::exists(dir / "scenario.yaml"));
  EXPECT_TRUE(std::filesystem::is_directory(dir));  // the folder may hold the logs
  std::filesystem::remove_all(dir);
}

TEST(Simulation, SameSeedSameBytesOtherSeedDifferent) {
  Scenario s = test::paper_scenario();
  s.steps = 60;
  const RunOutput a = run_to_files(s, "det_a"), b = run_to_files(s, "det_b");
  EXPECT_EQ(a.metrics, b.metrics);
  EXPECT_EQ(a.trajectories, b.trajectories);
  EXPECT_EQ(a.summary.dump(), b.summary.dump());
  s.seed = 2;
  const RunOutput c = run_to_files(s, "det_c");
  EXPECT_NE(a.metrics, c.metrics);
  EXPECT_NE(a.trajectories, c.trajectories);
}

// The base station's part of each step on a second thread
// (Simulation::run_overlapped, cas_sim's single runs) gives step()'s run
// bit for bit: every step's status and rows, the fused and bound maps, and
// the summary; after some steps taken one by one too (it runs the rest).
// Two seeds, shared measurements, and a 12 dB threshold; also with an idle
// hook.
TEST(Simulation, OverlappedRunIsTheSteppedRun) {
  Scenario paper = test::paper_scenario();
  paper.steps = 50;
  std::vector<Scenario> cases(4, paper);
  cases[1].seed = 7;
  cases[2].assessment.share_measurements = true;
  cases[3].channel.snr_threshold_db = 12;
  for (const Scenario& s : cases) {
    Simulation stepped(s), overlapped(s);
    std::vector<std::string> a, b;
    auto text = [](const StepStatus& st, const std::vector<TrajectoryRow>& rows) {
      std::string t = nlohmann::json({st.step, st.error_bound, st.empirical_error, st.robots_connected,
                                      st.error_probability, st.error_probability_halfwidth}).dump();
      for (const auto& r : rows) t += nlohmann::json({r.robot, r.step, r.x_m, r.y_m, r.connected, r.power_db}).dump();
      return t;
    };
    for (int k = 0; k < s.steps; ++k) {
      const StepStatus st = stepped.step();
      a.push_back(text(st, stepped.base_station().last_rows()));
    }
    for (int k = 0; k < 7; ++k) {
      const StepStatus st = overlapped.step();
      b.push_back(text(st, overlapped.base_station().last_rows()));
    }
    overlapped.run_overlapped(
        [&](const StepStatus& st) { b.push_back(text(st, overlapped.base_station().last_rows())); });
    EXPECT_EQ(a, b) << "seed " << s.seed;
    // With work done whenever the base station's thread would wait (cas_sim's
    // deferred recording): every other call has some, then none.
    Simulation with_idle(s);
    std::vector<std::string> c;
    int calls = 0;
    with_idle.run_overlapped([&](const StepStatus& st) { c.push_back(text(st, with_idle.base_station().last_rows())); },
                             [&] { return ++calls % 2 == 1; });
    EXPECT_EQ(a, c) << "seed " << s.seed << ", " << calls << " idle calls";
    EXPECT_EQ(stepped.base_station().fused_decisions(), overlapped.base_station().fused_decisions());
    EXPECT_EQ(stepped.base_station().error_bound_map(), overlapped.base_station().error_bound_map());
    EXPECT_EQ(summary_json(s, stepped.base_station(), StepStatus{}, 0.0),
              summary_json(s, overlapped.base_station(), StepStatus{}, 0.0));
  }
}

// What the base station's thread throws comes back from run_overlapped,
// after both threads stopped.
TEST(Simulation, OverlappedRunRethrowsTheBaseStationsError) {
  Scenario s = test::paper_scenario();
  s.steps = 20;
  Simulation sim(s);
  int closed = 0;
  EXPECT_THROW(sim.run_overlapped([&](const StepStatus& st) {
    ++closed;
    if (st.step == 5) throw std::runtime_error("a failed write");
  }),
               std::runtime_error);
  EXPECT_EQ(closed, 5);
}

// The vector paths (SSE2 pairs, AVX2 lanes: the sensing gain's lookups, the
// REML's blocks, the kriging's queries) compute the scalar loops' doubles:
// whole runs give the same bytes with them turned off. Two seeds of the
// paper run, one with the variogram estimator and shared measurements, and
// 40 steps at a 6 dB threshold (the grid method's convolution on soft links).
TEST(Simulation, VectorPathsChangeNoByte) {
  struct Restore {
    ~Restore() { set_vector_paths(true); }
  } restore;
  Scenario s = test::paper_scenario();
  Scenario v = s;
  v.seed = 3;
  v.assessment.estimator = "variogram";
  v.assessment.share_measurements = true;
  Scenario t = s;
  t.seed = 10;
  Scenario low = s;
  low.channel.snr_threshold_db = 6;
  low.steps = 40;
  for (const Scenario* sc : {&s, &t, &v, &low}) {
    set_vector_paths(true);
    const RunOutput on = run_to_files(*sc, "simd_on");
    set_vector_paths(false);
    const RunOutput off = run_to_files(*sc, "simd_off");
    EXPECT_EQ(on.metrics, off.metrics) << "seed " << sc->seed;
    EXPECT_EQ(on.trajectories, off.trajectories) << "seed " << sc->seed;
  }
}

TEST(Simulation, OutputsHaveTheContractColumns) {
  Scenario s = test::paper_scenario();
  s.steps = 5;
  const RunOutput a = run_to_files(s, "cols");
  EXPECT_EQ(a.metrics.substr(0, a.metrics.find('\n')), "step,error_bound,empirical_error,robots_connected,error_probability,error_probability_halfwidth");
  EXPECT_EQ(a.trajectories.substr(0, a.trajectories.find('\n')), "step,robot,x_m,y_m,connected,power_db");
  EXPECT_EQ(std::count(a.metrics.begin(), a.metrics.end(), '\n'), 1 + 5);
  EXPECT_EQ(std::count(a.trajectories.begin(), a.trajectories.end(), '\n'), 1 + 5 * 3);
  for (const char* k : {"seed", "steps", "strategy", "robots", "final_error_bound", "final_empirical_error",
                        "connected_fraction", "wall_seconds", "lost_robots"})
    EXPECT_TRUE(a.summary.contains(k)) << k;
  EXPECT_EQ(a.summary["steps"], 5);
  EXPECT_EQ(a.summary["robots"], 3);
}

// The bound uses S at each robot's last kept map, which only grows, and B(S)
// decreases in S: the spatial average of the bound never increases.
TEST(Simulation, ErrorBoundNeverIncreases) {
  Scenario s = test::paper_scenario();
  Simulation sim(s);
  double prev = 1.0;
  for (int k = 0; k < s.steps; ++k) {
    const double b = sim.step().error_bound;
    EXPECT_LE(b, prev);
    prev = b;
  }
  EXPECT_LT(prev, 0.45);
}

TEST(Simulation, EveryStrategyRuns) {
  for (const char* name : {"comm_aware", "sensing_only", "comm_only", "lawnmower", "random"}) {
    Scenario s = test::paper_scenario();
    s.planner.strategy = name;
    s.steps = 30;
    Simulation sim(s);
    StepStatus st;
    for (int k = 0; k < s.steps; ++k) st = sim.step();
    EXPECT_LT(st.error_bound, 0.5) << name;
    EXPECT_EQ(st.step, 30u);
  }
}

TEST(Simulation, SharedMeasurementsChangeTheRun) {
  Scenario s = test::paper_scenario();
  s.seed = 2;  // a seed where the robots keep moving (with seed 1 they settle early)
  s.steps = 60;
  const RunOutput a = run_to_files(s, "share_a");
  s.assessment.share_measurements = true;
  const RunOutput b = run_to_files(s, "share_b");
  EXPECT_NE(a.trajectories, b.trajectories);
  const RunOutput c = run_to_files(s, "share_c");
  EXPECT_EQ(b.trajectories, c.trajectories);
}

TEST(Simulation, TrueParametersOptionRuns) {
  Scenario s = test::paper_scenario();
  s.steps = 40;
  s.assessment.estimate_parameters = false;
  const RunOutput a = run_to_files(s, "truep");
  EXPECT_GT(a.summary["connected_fraction"].get<double>(), 0.5);
}

// Fig. 4: over 10 seeds of paper.yaml, comm-aware robots, once first
// connected, stay connected >= 80 % of the remaining steps on average, while
// sensing-only robots are connected far less often.
TEST(Simulation, Figure4CommAwareStaysConnected) {
  double comm_after = 0, comm_frac = 0, sens_frac = 0;
  const int seeds = 10;
  for (int seed = 1; seed <= seeds; ++seed) {
    Scenario s = test::paper_scenario();
    s.seed = static_cast<std::uint64_t>(seed);
    const RunOutput a = run_to_files(s, "fig4a");
    comm_after += a.summary["connected_after_first_fraction"].get<double>();
    comm_frac += a.summary["connected_fraction"].get<double>();
    s.planner.strategy = "sensing_only";
    const RunOutput b = run_to_files(s, "fig4b");
    sens_frac += b.summary["connected_fraction"].get<double>();
  }
  comm_after /= seeds, comm_frac /= seeds, sens_frac /= seeds;
  RecordProperty("comm_aware_connected_after_first", std::to_string(comm_after));
  RecordProperty("sensing_only_connected", std::to_string(sens_frac));
  EXPECT_GE(comm_after, 0.8);
  EXPECT_LT(sens_frac, 0.6 * comm_frac) << "comm-aware " << comm_frac << " vs sensing-only " << sens_frac;
}

}  // namespace
}  // namespace cas
