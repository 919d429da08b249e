// Benchmarks of the simulation core (Google Benchmark). Report medians:
//   build/bench/bench_core --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/detection.hpp"
#include "cas/error_probability.hpp"
#include "cas/estimator.hpp"
#include "cas/horizon_planner.hpp"
#include "cas/predictor.hpp"
#include "cas/rng.hpp"
#include "run_recorder.hpp"
#include "simulation.hpp"

namespace {

std::string source(const std::string& rel) { return std::string(CAS_SOURCE_DIR) + "/" + rel; }

// Whole runs of `s` (set-up included), one per iteration.
void run_whole(benchmark::State& state, const cas::Scenario& s) {
  for (auto _ : state) {
    cas::Simulation sim(s);
    for (int k = 0; k < s.steps; ++k) benchmark::DoNotOptimize(sim.step());
  }
}

// One step of `sim` per iteration, after `warm` steps (its scenario has
// steps enough).
void step_after(benchmark::State& state, cas::Simulation& sim, std::int64_t warm) {
  for (std::int64_t k = 0; k < warm; ++k) sim.step();
  for (auto _ : state) benchmark::DoNotOptimize(sim.step());
}

// 4096 values of S, uniform in [0, 400) (a fixed stream).
std::vector<double> sensing_values() {
  std::vector<double> S(4096);
  cas::Rng rng(3, cas::Purpose::sensing);
  for (auto& v : S) v = 400.0 * rng.uniform();
  return S;
}

// Shadowing field by circulant embedding, n x n cells of 0.5 m.
void BM_FieldGeneration(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const cas::Grid g(n, n, 0.5);
  std::uint64_t seed = 1;
  for (auto _ : state) benchmark::DoNotOptimize(cas::generate_shadowing(g, 4.0, 4.0, seed++));
  state.counters["cells"] = static_cast<double>(g.size());
}
BENCHMARK(BM_FieldGeneration)->Arg(64)->Arg(256)->Arg(1000)->Arg(2000)->Unit(benchmark::kMillisecond)->Iterations(1);

struct PredictorFixture {
  cas::Scenario s;
  cas::Grid g{200, 200, 0.5};
  cas::ChannelField field;
  PredictorFixture() : s(make()), field(s, g) {}
  static cas::Scenario make() {
    cas::Scenario s;
    s.workspace = {100, 100, 0.5};
    s.base_station.position_m = {50, 50};
    return s;
  }
  cas::ChannelPredictor predictor(std::size_t n) {
    cas::ChannelPredictor p(g, {s.base_station.position_m, 0.1}, s.assessment, cas::ChannelParams::from(s.channel));
    cas::Rng rng(7, cas::Purpose::survey);
    while (p.size() < n) {
      const auto c = static_cast<cas::Cell>(rng.below(g.size()));
      p.add_sample(c, field.power_db(c));
    }
    return p;
  }
};

// Adding one sample to a predictor holding N and bringing the GLS trend up to
// date (one block row of the Cholesky factor, O(N^2)).
void BM_PredictorUpdate(benchmark::State& state) {
  PredictorFixture f;
  auto base = f.predictor(static_cast<std::size_t>(state.range(0)));
  base.params();
  cas::Rng rng(9, cas::Purpose::survey);
  for (auto _ : state) {
    state.PauseTiming();
    auto p = base;
    p.params();
    cas::Cell c;
    do c = static_cast<cas::Cell>(rng.below(f.g.size()));
    while (!p.add_sample(c, f.field.power_db(c)));
    state.ResumeTiming();
    benchmark::DoNotOptimize(p.params());
  }
}
BENCHMARK(BM_PredictorUpdate)->Arg(32)->Arg(128)->Arg(512)->Arg(1000)->Unit(benchmark::kMicrosecond)->Iterations(200);

// Predicting the 49 candidate cells of one planning step.
void BM_PredictorPredict(benchmark::State& state) {
  PredictorFixture f;
  auto p = f.predictor(static_cast<std::size_t>(state.range(0)));
  std::vector<cas::Point2> q;
  for (int dy = -4; dy <= 4; ++dy)
    for (int dx = -4; dx <= 4; ++dx)
      if (dx * dx + dy * dy <= 16) q.push_back({30.25 + 0.5 * dx, 30.25 + 0.5 * dy});  // cell centres
  std::vector<cas::Prediction> out;
  p.predict(q[0], q, out);
  for (auto _ : state) {
    p.predict({30, 30}, q, out);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["queries"] = static_cast<double>(q.size());
}
BENCHMARK(BM_PredictorPredict)->Arg(16)->Arg(32)->Arg(128)->Arg(1000)->Arg(10000)->Unit(benchmark::kMicrosecond);

// One simulated step (sense, transmit, fuse, plan) with R robots on a 100 m
// square, after 20 warm-up steps.
void BM_StepVsRobots(benchmark::State& state) {
  cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  s.workspace = {100, 100, 0.5};
  s.base_station.position_m = {50, 50};
  s.channel.K_db = -20;
  s.steps = 100000;
  s.robots.clear();
  const int R = static_cast<int>(state.range(0));
  for (int i = 0; i < R; ++i) s.robots.push_back({{10.0 + 80.0 * i / std::max(1, R - 1), 20.0 + (i % 3) * 25.0}});
  cas::Simulation sim(s);
  step_after(state, sim, 20);
}
BENCHMARK(BM_StepVsRobots)->Arg(1)->Arg(3)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond);

// The same 3 robots on ever larger grids: a step costs what the robots touch.
void BM_StepVsGrid(benchmark::State& state) {
  cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  const double side = static_cast<double>(state.range(0)) * 0.5;
  s.workspace = {side, side, 0.5};
  s.base_station.position_m = {15, 15};
  s.steps = 100000;
  cas::Simulation sim(s);
  step_after(state, sim, 20);
  state.counters["cells"] = static_cast<double>(state.range(0) * state.range(0));
}
BENCHMARK(BM_StepVsGrid)->Arg(60)->Arg(250)->Arg(1000)->Unit(benchmark::kMillisecond);

// The full paper scenario, 150 steps in process (setup included).
void BM_PaperRun(benchmark::State& state) {
  const cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  run_whole(state, s);
}
BENCHMARK(BM_PaperRun)->Unit(benchmark::kMillisecond);

// BM_PaperRun recorded (run.mcap, RunRecorder, into a temporary folder):
// the difference is the recording's cost; `recorder_ms` is the time spent
// in the recorder itself (start, every step, finish), `per_step_us` that
// over the steps, `bytes` the file's size.
void BM_PaperRunRecorded(benchmark::State& state) {
  const cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  const auto dir = std::filesystem::temp_directory_path() / "cas_bench_record";
  using Clock = std::chrono::steady_clock;
  Clock::duration in_recorder{};
  for (auto _ : state) {
    cas::Simulation sim(s);
    auto t0 = Clock::now();
    cas::RunRecorder rec(dir, s, sim.emulator().field(), sim.base_station(), /*streamed=*/false);  // as cas_sim
    in_recorder += Clock::now() - t0;
    for (int k = 0; k < s.steps; ++k) {
      const cas::StepStatus st = sim.step();
      t0 = Clock::now();
      rec.record_step(st, sim.base_station());
      in_recorder += Clock::now() - t0;
    }
    t0 = Clock::now();
    rec.finish();
    in_recorder += Clock::now() - t0;
  }
  const double ms = std::chrono::duration<double, std::milli>(in_recorder).count() / state.iterations();
  state.counters["recorder_ms"] = ms;
  state.counters["per_step_us"] = 1000 * ms / s.steps;
  state.counters["bytes"] = static_cast<double>(std::filesystem::file_size(dir / "run.mcap"));
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_PaperRunRecorded)->Unit(benchmark::kMillisecond);

// Low SNR thresholds (soft links, where the exact error probability costs
// the most): the paper run at a threshold of 6 or 12 dB, 150 steps in
// process; and one step of it after 40 (the fusion, the error probability of
// every cell a map reached, the robots' plans).
void BM_LowSnrRun(benchmark::State& state) {
  cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  s.channel.snr_threshold_db = static_cast<double>(state.range(0));
  run_whole(state, s);
}
BENCHMARK(BM_LowSnrRun)->Arg(6)->Arg(12)->Unit(benchmark::kMillisecond)->Iterations(1);
void BM_LowSnrStep(benchmark::State& state) {
  cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  s.channel.snr_threshold_db = static_cast<double>(state.range(0));
  s.steps = 100000;
  cas::Simulation sim(s);
  step_after(state, sim, 40);
}
BENCHMARK(BM_LowSnrStep)->Arg(6)->Arg(12)->Unit(benchmark::kMillisecond)->Iterations(20);

// The look-ahead planner (strategy horizon, default settings but a
// connectivity weight of 10): a whole paper step (sense, transmit, fuse, and
// every robot's plan), after `warm-up` steps; per_robot is the step's time
// over the robots, an upper bound on one robot's planning.
void horizon_paper_step(benchmark::State& state, const char* objective) {
  cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  s.planner.strategy = "horizon";
  s.planner.horizon.connect_weight = 10;
  s.planner.horizon.objective = objective;
  s.steps = 100000;  // the steps left stay many: the search keeps its full depth
  cas::Simulation sim(s);
  step_after(state, sim, state.range(0));
  state.counters["per_robot"] = benchmark::Counter(static_cast<double>(state.iterations() * s.robots.size()),
                                                      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
void BM_HorizonPaperStep(benchmark::State& state) { horizon_paper_step(state, "bound"); }
// The same planning for the exact error probability (planner.horizon.objective).
void BM_HorizonPaperStepExact(benchmark::State& state) { horizon_paper_step(state, "error_probability"); }
BENCHMARK(BM_HorizonPaperStep)->Arg(20)->Arg(100)->Unit(benchmark::kMillisecond)->Iterations(50);
BENCHMARK(BM_HorizonPaperStepExact)->Arg(20)->Arg(100)->Unit(benchmark::kMillisecond)->Iterations(50);

// The paper scenario, 150 steps, with the horizon planner (setup included).
void BM_HorizonPaperRun(benchmark::State& state) {
  cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  s.planner.strategy = "horizon";
  run_whole(state, s);
}
BENCHMARK(BM_HorizonPaperRun)->Unit(benchmark::kMillisecond)->Iterations(3);

// The horizon planner with its gains recomputed from their definition (the
// loop over the path's poses at every cell of every disk, the planner before
// its patches and memo): the same plans, bit for bit; the "before" of the
// cases below in the same program.
void register_horizon_reference() {
  cas::register_planner("horizon_reference", [](const cas::Scenario& s, const cas::Grid& g, std::uint32_t r) {
    auto p = std::make_unique<cas::HorizonPlanner>(s, g, r);
    p->use_reference_gains(true);
    return p;
  });
}
void horizon_run(benchmark::State& state, const char* scenario) {
  register_horizon_reference();
  cas::Scenario s = cas::load_scenario(source(scenario));
  s.planner.strategy = state.range(0) ? "horizon_reference" : "horizon";
  run_whole(state, s);
}
// Arg 0: the planner; 1: its reference gains.
void BM_HorizonPaperRunVsReference(benchmark::State& state) { horizon_run(state, "scenarios/paper.yaml"); }
BENCHMARK(BM_HorizonPaperRunVsReference)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(2);
// 8 robots, 50 x 40 m, 200 steps, the base station at a corner.
void BM_HorizonCorner8Run(benchmark::State& state) { horizon_run(state, "scenarios/corner8.yaml"); }
BENCHMARK(BM_HorizonCorner8Run)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1);

// One robot's horizon plan per iteration, alone (no simulation around it):
// the paper's grid, sensing and planner settings; the robot moves to the cell
// it chose and senses there, so consecutive plans share what a run's do; the
// connection probabilities are a fixed pattern. Arg 0: the planner; 1: its
// reference gains.
void BM_HorizonPlan(benchmark::State& state) {
  cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  const cas::Grid g(s.workspace);
  cas::HorizonPlanner planner(s, g, 0);
  planner.use_reference_gains(state.range(0) != 0);
  const cas::SensingModel sensing(s.sensing, g);
  std::vector<double> S(g.size(), 0.0);
  std::vector<cas::Cell> pending, candidates;
  cas::Cell current = *g.cell_at(s.robots[0].start_m);
  cas::PlanInput in;
  in.grid = &g;
  in.information = &S;
  in.undelivered_poses = &pending;
  in.candidates = &candidates;
  in.steps_total = 100000;  // the search keeps its full depth
  in.log_connect_at = [](const std::vector<cas::Cell>& cells, std::vector<double>& out) {
    out.clear();
    for (cas::Cell c : cells) out.push_back(std::log(0.05 + 0.9 * ((c * 37u) % 101u) / 101.0));
  };
  std::uint32_t step = 0;
  for (auto _ : state) {
    sensing.for_each(g, current, [&](cas::Cell c, const cas::DiskCell& d) { S[c] += d.weight; });
    pending.push_back(current);
    if (pending.size() > 8) pending.erase(pending.begin());
    candidates.clear();
    for (const auto& o : g.disk(s.motion.d_max_m, /*inclusive=*/true))
      if (g.contains(g.ix(current) + o.dx, g.iy(current) + o.dy))
        candidates.push_back(g.index(g.ix(current) + o.dx, g.iy(current) + o.dy));
    in.current = current;
    in.step = ++step;
    current = candidates[planner.choose(in)];
  }
}
BENCHMARK(BM_HorizonPlan)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond)->Iterations(300);

// The same with assessment.estimator = variogram (the earlier fit): the
// estimator's share of BM_PaperRun (the robots' paths differ too).
void BM_PaperRunVariogram(benchmark::State& state) {
  cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  s.assessment.estimator = "variogram";
  run_whole(state, s);
}
BENCHMARK(BM_PaperRunVariogram)->Unit(benchmark::kMillisecond);

// The paper run with assessment.predictive = posterior (issue 25: each
// prediction is the mixture of 5 krigings, each fit adds 4 likelihood
// evaluations and 4 factorisations), with comm_aware and with horizon; the
// cost beside BM_PaperRun and BM_HorizonPaperRun (the paths differ too).
void BM_PaperRunPosterior(benchmark::State& state) {
  cas::Scenario s = cas::load_scenario(source("scenarios/paper.yaml"));
  s.assessment.predictive = "posterior";
  if (state.range(0) == 1) s.planner.strategy = "horizon";
  run_whole(state, s);
}
BENCHMARK(BM_PaperRunPosterior)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3);

// The ml estimator on N samples of the paper field (1 % survey order, then
// random cells): one likelihood evaluation, and a fit from scratch.
cas::VecchiaReml reml_on(std::size_t n) {
  cas::Scenario s;
  const cas::Grid g(s.workspace);
  const cas::ChannelField f(s, g);
  const cas::PathLoss pl{s.base_station.position_m, s.channel.min_distance_m};
  cas::VecchiaReml v(10, g.cell_m(), s.workspace.width_m, s.workspace.height_m);
  for (cas::Cell c : cas::survey_cells(g, static_cast<double>(n) / g.size(), 5))
    v.add(g.centre(c), f.power_db(c), pl.log_term(g.centre(c)));
  return v;
}
void BM_RemlEvaluate(benchmark::State& state) {
  const auto v = reml_on(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(v.evaluate(1.4, -1.4));
}
BENCHMARK(BM_RemlEvaluate)->Arg(36)->Arg(144)->Arg(1000)->Unit(benchmark::kMicrosecond);
void BM_RemlFit(benchmark::State& state) {
  auto v = reml_on(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(v.fit());
}
BENCHMARK(BM_RemlFit)->Arg(36)->Arg(144)->Unit(benchmark::kMicrosecond);

// One step of large.yaml (1000 x 1000 cells, 16 robots), after 10 steps.
void BM_LargeStep(benchmark::State& state) {
  cas::Scenario s = cas::load_scenario(source("scenarios/large.yaml"));
  s.steps = 100000;
  cas::Simulation sim(s);
  step_after(state, sim, 10);
}
BENCHMARK(BM_LargeStep)->Unit(benchmark::kMillisecond)->Iterations(40);

// I(S) by the interpolation table vs the exact log-domain formula.
void BM_InformationTable(benchmark::State& state) {
  const auto table = cas::InformationTable::shared(0.0);
  const std::vector<double> S = sensing_values();
  for (auto _ : state) {
    double sum = 0;
    for (double v : S) sum += (*table)(v);
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(S.size()));
}
BENCHMARK(BM_InformationTable);

void BM_InformationExact(benchmark::State& state) {
  const std::vector<double> S = sensing_values();
  for (auto _ : state) {
    double sum = 0;
    for (double v : S) sum += cas::information(v, 0.0);
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(S.size()));
}
BENCHMARK(BM_InformationExact);

}  // namespace

// The error probability of one cell per iteration, computed afresh (no memo).
void time_cell(benchmark::State& state, const std::vector<cas::PreparedTerm>& terms, double prior, double t) {
  double hw = 0;
  for (auto _ : state) {
    const cas::CellErrorProbability r = cas::prepared_error_probability(terms, prior, t);
    benchmark::DoNotOptimize(r.p);
    hw = r.halfwidth;
  }
  state.counters["halfwidth"] = hw;
}

// The error probability of one crowded cell (n maps, beyond the pattern
// sum's 8: the grid method) at 22 dB, strong maps (S 3-9) and weak ones (S
// 0.5-0.8, whose sums crowd the threshold).
void crowded_cell(benchmark::State& state, double s0, double ds) {
  const int n = static_cast<int>(state.range(0));
  const double prior = 0.5, t = cas::decision_threshold(prior), snr_min = 158.5;
  std::vector<cas::PreparedTerm> terms;
  for (int i = 0; i < n; ++i) {
    const cas::DetectionLogs d = cas::detection_logs(s0 + ds * i / n, t);
    terms.push_back({{d, 200.0 + i}, cas::term_bounds(d, snr_min)});
  }
  time_cell(state, terms, prior, t);
}
void BM_CrowdedCellStrong(benchmark::State& state) { crowded_cell(state, 3.0, 6.0); }
void BM_CrowdedCellWeak(benchmark::State& state) { crowded_cell(state, 0.5, 0.3); }
BENCHMARK(BM_CrowdedCellStrong)->Arg(9)->Arg(16)->Arg(32)->Arg(64)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CrowdedCellWeak)->Arg(9)->Arg(16)->Arg(32)->Arg(64)->Unit(benchmark::kMicrosecond);

// One soft cell at a 6 dB threshold (cells of the paper run at 6 dB). Two
// and three maps with one soft link (the others at snr >= 81, noiseless: a
// closed form per pattern); two soft links (the quadrature); two and three
// soft links among three maps (the grid method).
void soft_cell(benchmark::State& state, const std::vector<double>& S, const std::vector<double>& snr) {
  const double prior = 0.5, t = cas::decision_threshold(prior), snr_min = 4.0;
  std::vector<cas::PreparedTerm> terms;
  for (std::size_t i = 0; i < S.size(); ++i) {
    const cas::DetectionLogs d = cas::detection_logs(S[i], t);
    terms.push_back({{d, snr[i]}, cas::term_bounds(d, snr_min)});
  }
  time_cell(state, terms, prior, t);
}
void BM_SoftCellTwoMaps(benchmark::State& state) { soft_cell(state, {4.762, 15.14}, {89.39, 21.53}); }
void BM_SoftCellThreeMaps(benchmark::State& state) { soft_cell(state, {18.56, 11.94, 40.05}, {365.1, 44.19, 994.9}); }
void BM_SoftCellTwoSoftLinks(benchmark::State& state) { soft_cell(state, {4.762, 15.14}, {48.66, 21.53}); }
void BM_SoftCellThreeMapsTwoSoft(benchmark::State& state) { soft_cell(state, {18.56, 11.94, 40.05}, {365.1, 44.19, 60.3}); }
void BM_SoftCellThreeSoftLinks(benchmark::State& state) { soft_cell(state, {18.56, 11.94, 40.05}, {35.4, 44.19, 60.3}); }
BENCHMARK(BM_SoftCellTwoMaps)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SoftCellThreeMaps)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SoftCellTwoSoftLinks)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SoftCellThreeMapsTwoSoft)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SoftCellThreeSoftLinks)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
