// The look-ahead planner (horizon_planner.hpp): its delivery model against a
// Monte Carlo, its search against brute force on a tiny grid, its value
// against a Monte Carlo of the same model, its settings, and whole runs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <random>

#include "cas/channel.hpp"
#include "cas/detection.hpp"
#include "cas/horizon_planner.hpp"
#include "cas/rng.hpp"
#include "channel_emulator.hpp"
#include "simulation.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

// E_h by its definition, one step t at a time: information of path step h is
// at the base station at step t iff a map was kept at some step in [h, t];
// after the path (d steps) the robot is connected from step d + r on.
double expected_steps_by_definition(const std::vector<double>& lambda, int h, int T, long long r) {
  const int d = static_cast<int>(lambda.size());
  double sum = 0.0;
  for (int t = h; t <= T; ++t) {
    if (t > d && t >= d + r) {
      sum += 1.0;
      continue;
    }
    double none = 1.0;
    for (int k = h; k <= std::min(t, d); ++k) none *= 1.0 - lambda[k - 1];
    sum += 1.0 - none;
  }
  return sum;
}

// P_h by its definition: the probability that a map is kept at some step of
// [h, T], each path step k kept with lambda_k, every step from d + r on.
double delivered_by_end_by_definition(const std::vector<double>& lambda, int h, int T, long long r) {
  const int d = static_cast<int>(lambda.size());
  double none = 1.0;
  for (int t = h; t <= T; ++t) none *= t <= d ? 1.0 - lambda[t - 1] : (t >= d + r ? 0.0 : 1.0);
  return 1.0 - none;
}

TEST(HorizonPlanner, DeliveredByTheEndClosedForms) {
  const std::vector<double> ones(4, 1.0), zeros(4, 0.0), lam{0.3, 0.9, 0.05, 0.6, 0.2};
  const long long never = std::numeric_limits<long long>::max() / 2;
  EXPECT_EQ(delivered_by_end(ones.data(), 4, 2, 10, never), 1.0);
  EXPECT_EQ(delivered_by_end(zeros.data(), 4, 1, 10, never), 0.0);
  EXPECT_EQ(delivered_by_end(zeros.data(), 4, 1, 10, 6), 1.0);   // back at step 10 = T
  EXPECT_EQ(delivered_by_end(zeros.data(), 4, 1, 10, 7), 0.0);   // back at step 11: too late
  for (int h = 1; h <= 5; ++h)
    for (int T : {5, 6, 9, 12})
      for (long long r : {1LL, 2LL, 4LL, 100LL})
        EXPECT_NEAR(delivered_by_end(lam.data(), 5, h, T, r), delivered_by_end_by_definition(lam, h, T, r), 1e-15)
            << h << " " << T << " " << r;
}

TEST(HorizonPlanner, ExpectedDeliveredStepsClosedForms) {
  const std::vector<double> ones(4, 1.0), zeros(4, 0.0);
  // Always connected: every step from h on counts.
  EXPECT_DOUBLE_EQ(expected_delivered_steps(ones.data(), 4, 2, 10, 1), 9.0);
  // Never connected and never back: nothing counts.
  EXPECT_DOUBLE_EQ(expected_delivered_steps(zeros.data(), 4, 1, 10, std::numeric_limits<long long>::max() / 2), 0.0);
  // Never connected on the path, back 3 steps after it: steps 7..10.
  EXPECT_DOUBLE_EQ(expected_delivered_steps(zeros.data(), 4, 1, 10, 3), 4.0);
  // One step, lambda = 0.25, T = 1: 0.25.
  const double q = 0.25;
  EXPECT_DOUBLE_EQ(expected_delivered_steps(&q, 1, 1, 1, 5), 0.25);
  const std::vector<double> lam{0.3, 0.9, 0.05, 0.6, 0.2};
  for (int h = 1; h <= 5; ++h)
    for (long long r : {1LL, 2LL, 4LL, 100LL})
      EXPECT_NEAR(expected_delivered_steps(lam.data(), 5, h, 12, r), expected_steps_by_definition(lam, h, 12, r),
                  1e-12);
}

// The delivery model simulated: Bernoulli(lambda_k) keeps, then connected from
// d + r on. 200 000 draws, seed 11; tolerance 4 standard errors.
TEST(HorizonPlanner, ExpectedDeliveredStepsMatchMonteCarlo) {
  const std::vector<double> lam{0.3, 0.9, 0.05, 0.6, 0.2};
  const int T = 12, d = 5;
  std::mt19937_64 gen(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int n = 200000;
  // Back in time (r = 3) and too late to be back (r = 100: only the path counts).
  for (long long r : {3LL, 100LL})
  for (int h = 1; h <= d; ++h) {
    double sum = 0.0, sum2 = 0.0, by_end = 0.0;
    std::mt19937_64 g = gen;
    for (int i = 0; i < n; ++i) {
      bool delivered = false;
      int count = 0;
      for (int t = h; t <= T; ++t) {
        if (t <= d ? u(g) < lam[t - 1] : t >= d + r) delivered = true;
        count += delivered;
      }
      sum += count, sum2 += double(count) * count;
      by_end += delivered;
    }
    const double mean = sum / n, se = std::sqrt((sum2 / n - mean * mean) / n);
    EXPECT_NEAR(expected_delivered_steps(lam.data(), d, h, T, r), mean, 4 * se) << "h = " << h;
    const double pe = by_end / n;
    EXPECT_NEAR(delivered_by_end(lam.data(), d, h, T, r), pe, 4 * std::sqrt(pe * (1 - pe) / n) + 1e-12) << "h = " << h;
  }
}

// A tiny world: 12 x 12 cells of 0.5 m, two robots, a 1.2 m sensing disk and
// 0.5 m steps (5 candidates, 4 ring moves), four steps of look-ahead.
struct Tiny {
  Scenario s;
  Grid grid{12, 12, 0.5};
  std::vector<double> S;
  std::vector<Cell> pending, candidates;
  std::vector<Cell> survey_connected, survey_disconnected, peer_poses;
  std::vector<double> peer;  // the peer's information, pooled
  Cell current = 0;
  double p_th = 0;
  double lambda_of(Cell c) const { return 0.05 + 0.9 * ((c * 37u) % 101u) / 101.0; }

  explicit Tiny(bool share, const std::string& objective = "bound") {
    s.planner.horizon.objective = objective;
    s.workspace = {6.0, 6.0, 0.5};
    s.base_station.position_m = {0.25, 0.25};
    s.robots = {{{1.0, 1.0}}, {{5.0, 5.0}}};
    s.motion.d_max_m = 0.5;
    s.sensing.range_m = 1.2;
    s.steps = 10;
    s.assessment.share_measurements = share;
    s.planner.strategy = "horizon";
    s.planner.horizon.steps = 4;
    s.planner.horizon.beam_width = 1000000;
    s.planner.horizon.branching = 4;
    s.planner.horizon.connect_weight = 0.7;
    s.planner.horizon.territory_weight = 0.6;
    s.planner.horizon.final_weight = 0.8;
    p_th = LinkModel(s.channel).power_threshold_db();
    std::mt19937_64 g(5);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    S.assign(grid.size(), 0.0);
    for (auto& x : S) x = u(g) < 0.4 ? 30.0 * u(g) : 0.0;
    current = grid.index(5, 6);
    pending = {grid.index(4, 6), grid.index(5, 6)};
    // What the pending poses sensed is in S (as in the robot's own map).
    SensingModel sm(s.sensing, grid);
    for (Cell p : pending) sm.for_each(grid, p, [&](Cell c, const DiskCell& dc) { S[c] += dc.weight; });
    for (const auto& o : grid.disk(s.motion.d_max_m, true))
      if (grid.contains(grid.ix(current) + o.dx, grid.iy(current) + o.dy))
        candidates.push_back(grid.index(grid.ix(current) + o.dx, grid.iy(current) + o.dy));
    survey_connected = {grid.index(1, 1), grid.index(9, 2)};
    survey_disconnected = {grid.index(6, 6), grid.index(5, 7)};
    peer_poses = {grid.index(7, 7), grid.index(8, 7)};
    peer.assign(grid.size(), 0.0);
    for (Cell q : peer_poses) sense(peer, q);
  }

  void feed(HorizonPlanner& p) const {
    for (Cell c : survey_connected) p.observe({ChannelObservation::kSurvey, 0, c, p_th + 5});
    for (Cell c : survey_disconnected) p.observe({ChannelObservation::kSurvey, 0, c, p_th - 5});
    for (std::size_t i = 0; i < peer_poses.size(); ++i)
      p.observe({1, static_cast<std::uint32_t>(i + 1), peer_poses[i], p_th - 1});
  }

  PlanInput input(std::uint32_t step) const {
    PlanInput in;
    in.grid = &grid;
    in.current = current;
    in.candidates = &candidates;
    in.robot = 0;
    in.step = step;
    in.information = &S;
    in.undelivered_poses = &pending;
    in.steps_total = static_cast<std::uint32_t>(s.steps);
    in.log_connect_at = [this](const std::vector<Cell>& cells, std::vector<double>& out) {
      out.clear();
      for (Cell c : cells) out.push_back(std::log(lambda_of(c)));
    };
    return in;
  }

  // Everything below recomputes the model from its definition, on the whole grid.
  double e(double x) const {
    if (s.planner.horizon.objective == "error_probability")
      return local_error_probability(x, s.prior) / local_error_probability(0.0, s.prior);
    return std::exp(-information(x, decision_threshold(s.prior)));
  }
  void sense(std::vector<double>& m, Cell pose) const {
    SensingModel(s.sensing, grid).for_each(grid, pose, [&](Cell c, const DiskCell& dc) { m[c] += dc.weight; });
  }
  double factor(Cell c) const {
    const Point2 p = grid.centre(c);
    auto d2 = [&](const Point2& q) { return (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]); };
    double f = d2(s.robots[0].start_m) <= d2(s.robots[1].start_m) ? 1.0 : s.planner.horizon.territory_weight;
    if (s.assessment.share_measurements) f *= e(peer[c]);
    return f;
  }
  double lambda_at(Cell c) const {
    for (Cell k : survey_connected)
      if (k == c) return 1.0;
    for (Cell k : survey_disconnected)
      if (k == c) return 0.0;
    for (Cell k : peer_poses)  // measured by the peer (disconnected): fed to the planner here, shared or not
      if (k == c) return 0.0;
    return lambda_of(c);
  }
  long long return_steps(Cell c) const {
    double best = std::numeric_limits<double>::infinity();
    for (Cell k : survey_connected) best = std::min(best, grid.distance_m(c, k));
    return std::max(1LL, static_cast<long long>(std::ceil(best / s.motion.d_max_m - 1e-9)));
  }
  // The error the base station would lose if the map sensed through path
  // step k were delivered: D(k) = sum F [e(S_kept) - e(S_k)].
  std::vector<double> delivered_reduction(const std::vector<Cell>& path) const {
    std::vector<double> kept = S;
    SensingModel sm(s.sensing, grid);
    for (Cell p : pending) sm.for_each(grid, p, [&](Cell c, const DiskCell& dc) { kept[c] -= dc.weight; });
    std::vector<double> now = S, D;
    for (std::size_t k = 0; k <= path.size(); ++k) {
      if (k > 0) sense(now, path[k - 1]);
      double total = 0.0;
      for (Cell c = 0; c < grid.size(); ++c) total += factor(c) * (e(std::max(0.0, kept[c])) - e(now[c]));
      D.push_back(total);
    }
    return D;
  }
  double value(const std::vector<Cell>& path, std::uint32_t step) const {
    const int T = s.steps - static_cast<int>(step) + 1;
    const auto D = delivered_reduction(path);
    std::vector<double> lam;
    for (Cell c : path) lam.push_back(lambda_at(c));
    const long long r = return_steps(path.back());
    double v = 0.0;
    for (int h = 1; h <= static_cast<int>(path.size()); ++h) {
      const double G = D[h] - (h == 1 ? 0.0 : D[h - 1]);
      v += G * (expected_steps_by_definition(lam, h, T, r) / T +
                s.planner.horizon.final_weight * delivered_by_end_by_definition(lam, h, T, r)) +
           s.planner.horizon.connect_weight * lam[h - 1];
    }
    return v;
  }
};

void enumerate(const Tiny& w, const HorizonPlanner& p, int depth, std::vector<Cell>& path,
               const std::function<void(const std::vector<Cell>&)>& f) {
  if (static_cast<int>(path.size()) == depth) return f(path);
  if (path.empty()) {
    for (Cell c : w.candidates) path.push_back(c), enumerate(w, p, depth, path, f), path.pop_back();
    return;
  }
  const int x = w.grid.ix(path.back()), y = w.grid.iy(path.back());
  for (const auto& m : p.expansion_moves())
    if (w.grid.contains(x + m.dx, y + m.dy))
      path.push_back(w.grid.index(x + m.dx, y + m.dy)), enumerate(w, p, depth, path, f), path.pop_back();
}

// (shared measurements, the objective)
class HorizonBruteForce : public ::testing::TestWithParam<std::tuple<bool, std::string>> {};

// With a beam wider than the tree the search is exhaustive: its value is the
// brute-force maximum of the model recomputed from its definition (tolerance:
// the information table's 1e-9 error), and its first move starts a maximiser.
TEST_P(HorizonBruteForce, ExhaustiveSearchFindsTheBruteForceOptimum) {
  const Tiny w(std::get<0>(GetParam()), std::get<1>(GetParam()));
  HorizonPlanner p(w.s, w.grid, 0);
  ASSERT_EQ(p.expansion_moves().size(), 5u);
  w.feed(p);
  const std::uint32_t step = 5;  // T = 6 steps left, depth 4
  const std::size_t k = p.choose(w.input(step));
  double best = -std::numeric_limits<double>::infinity(), best_with_choice = best;
  int paths = 0;
  std::vector<Cell> path;
  enumerate(w, p, 4, path, [&](const std::vector<Cell>& q) {
    const double v = w.value(q, step);
    ++paths;
    best = std::max(best, v);
    if (q[0] == w.candidates[k]) best_with_choice = std::max(best_with_choice, v);
  });
  EXPECT_GT(paths, 300);
  EXPECT_NEAR(p.last_value(), best, 1e-7 * std::abs(best));
  EXPECT_NEAR(best_with_choice, best, 1e-7 * std::abs(best));
  EXPECT_NEAR(w.value(p.last_path(), step), p.last_value(), 1e-7 * std::abs(best));
}

// A narrow beam may miss the optimum, but the value it reports is its path's.
TEST_P(HorizonBruteForce, NarrowBeamReportsItsPathsValue) {
  Tiny w(std::get<0>(GetParam()), std::get<1>(GetParam()));
  w.s.planner.horizon.beam_width = 3;
  HorizonPlanner p(w.s, w.grid, 0);
  w.feed(p);
  for (std::uint32_t step : {2u, 5u, 8u, 10u}) {
    p.choose(w.input(step));
    const double v = w.value(p.last_path(), step);
    EXPECT_NEAR(p.last_value(), v, 1e-7 * std::abs(v) + 1e-12) << "step " << step;
    EXPECT_EQ(p.last_path().size(), std::min<std::size_t>(4, 10 - step + 1));
  }
}

INSTANTIATE_TEST_SUITE_P(SharedOrNotByObjective, HorizonBruteForce,
                         ::testing::Combine(::testing::Bool(), ::testing::Values("bound", "error_probability")));

// The value of the chosen path against a Monte Carlo of the same model: keeps
// drawn per path step, connected from d + r on; what the base station has at
// step t is the map through the last kept step; summed over the steps left.
// 100 000 draws, seed 3, tolerance 4 standard errors.
TEST(HorizonPlanner, ValueMatchesMonteCarloOfTheModel) {
  Tiny w(false);
  w.s.planner.horizon.connect_weight = 0.0;
  HorizonPlanner p(w.s, w.grid, 0);
  w.feed(p);
  const std::uint32_t step = 4;
  p.choose(w.input(step));
  const auto& path = p.last_path();
  const int d = static_cast<int>(path.size()), T = w.s.steps - static_cast<int>(step) + 1;
  const auto D = w.delivered_reduction(path);
  const long long r = w.return_steps(path.back());
  std::mt19937_64 g(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int n = 100000;
  double sum = 0.0, sum2 = 0.0;
  for (int i = 0; i < n; ++i) {
    int last_kept = 0;  // path step of the last kept map (0: none yet)
    double total = 0.0;
    for (int t = 1; t <= T; ++t) {
      if (t <= d ? u(g) < w.lambda_at(path[t - 1]) : t >= d + r) last_kept = std::min(t, d);
      total += last_kept ? D[last_kept] : 0.0;
    }
    // phi times what is at the base station at the end (P_h summed with G_h).
    const double v = total / T + w.s.planner.horizon.final_weight * (last_kept ? D[last_kept] : 0.0);
    sum += v, sum2 += v * v;
  }
  const double mean = sum / n, se = std::sqrt((sum2 / n - mean * mean) / n);
  EXPECT_GT(mean, 0.0);
  EXPECT_NEAR(p.last_value(), mean, 4 * se + 1e-9);
}

TEST(HorizonPlanner, KnowsMeasuredCellsTerritoryAndTheWayBack) {
  const Tiny w(false);
  HorizonPlanner p(w.s, w.grid, 0);
  EXPECT_FALSE(p.known_connection(w.grid.index(1, 1)).has_value());
  EXPECT_EQ(p.return_steps(w.grid.index(11, 11)), 16);  // to the base station: 7.78 m / 0.5 m
  w.feed(p);
  EXPECT_EQ(*p.known_connection(w.grid.index(1, 1)), 1.0);
  EXPECT_EQ(*p.known_connection(w.grid.index(6, 6)), 0.0);
  EXPECT_EQ(p.return_steps(w.grid.index(9, 6)), 4);  // 2 m to (9, 2)
  EXPECT_EQ(p.return_steps(w.grid.index(1, 1)), 1);
  EXPECT_EQ(p.others_factor(w.grid.index(0, 0)), 1.0);
  EXPECT_EQ(p.others_factor(w.grid.index(11, 11)), 0.6);
  EXPECT_DOUBLE_EQ(p.error_term()(0.0), 1.0);
  EXPECT_NEAR(p.error_term()(10.0), w.e(10.0), 1e-9);
}

// The README's perfect-knowledge reference for the frontier (a survey of
// every cell, --set assessment.prior_fraction=1.0): the planner then knows
// every cell's connection, and knows it right.
TEST(HorizonPlanner, AFullSurveyTellsItEveryCellsConnection) {
  Scenario s = test::paper_scenario();
  s.planner.strategy = "horizon";
  s.assessment.prior_fraction = 1.0;
  const ChannelEmulator em(s);
  const ChannelSurvey survey = em.survey();
  ASSERT_EQ(survey.cells.size(), em.grid().size());
  HorizonPlanner p(s, em.grid(), 0);
  for (std::size_t i = 0; i < survey.cells.size(); ++i)
    p.observe({ChannelObservation::kSurvey, 0, survey.cells[i], survey.power_db[i]});
  const LinkModel link(s.channel);
  std::size_t connected = 0;
  for (Cell c = 0; c < em.grid().size(); ++c) {
    const auto known = p.known_connection(c);
    ASSERT_TRUE(known.has_value()) << c;
    const bool kept = link.kept(em.field().power_db(c));
    EXPECT_EQ(*known, kept ? 1.0 : 0.0) << c;
    connected += kept;
    if (kept) {
      EXPECT_EQ(p.return_steps(c), 1) << c;
    }
  }
  EXPECT_GT(connected, 0u);
  EXPECT_LT(connected, em.grid().size());
}

// A plan that fails (no channel prediction, a step outside the run) throws
// and leaves the planner as it was: the way back is still to every known
// connected cell, not to the failed plan's pruned set.
TEST(HorizonPlanner, AFailedPlanLeavesNoTrace) {
  const Tiny w(false);
  HorizonPlanner p(w.s, w.grid, 0);
  w.feed(p);
  const Cell far = w.grid.index(3, 10);
  const long long before = p.return_steps(far);
  PlanInput in = w.input(5);
  in.log_connect_at = nullptr;
  EXPECT_THROW(p.choose(in), std::logic_error);
  EXPECT_EQ(p.return_steps(far), before);
  ASSERT_GT(before, 1);
  p.observe({ChannelObservation::kSurvey, 0, far, w.p_th + 5});  // a cell found connected since
  EXPECT_EQ(p.return_steps(far), 1);
  in = w.input(11);  // past the run's 10 steps
  EXPECT_THROW(p.choose(in), std::logic_error);
  in = w.input(5);
  in.steps_total = 0;
  EXPECT_THROW(p.choose(in), std::logic_error);
  EXPECT_NO_THROW(p.choose(w.input(5)));
  EXPECT_EQ(p.return_steps(far), 1);
}

// The exact-error objective's per-map factor: e(0) = 1, decreasing, eq. 8's
// P_e(S) / P_e(0) to 5e-9 through the table (sampled off its knots, at
// several priors) and beyond it; e(25) = 2 Q(2.5) = 0.0124 at pi0 = 1/2.
TEST(HorizonPlanner, LocalErrorTermIsEq8Normalised) {
  for (double prior : {0.5, 0.2, 0.9, 0.01}) {
    const LocalErrorTerm e(prior);
    EXPECT_NEAR(e(0.0), 1.0, 1e-15) << prior;
    const double p0 = local_error_probability(0.0, prior);
    double worst = 0, last = 2;
    for (double S = 0; S < 5000; S += (S < 4 ? 0.0013 : S < 100 ? 0.071 : 3.7)) {
      const double v = e(S);
      worst = std::max(worst, std::abs(v - local_error_probability(S, prior) / p0));
      EXPECT_LE(v, last + 1e-12) << prior << " " << S;
      last = v;
    }
    EXPECT_LT(worst, 5e-9) << prior;  // 2.6e-9 at pi0 = 0.2, where P_e is steep near S = 0
  }
  EXPECT_NEAR(LocalErrorTerm(0.5)(25.0), 2 * q_function(2.5), 1e-10);
}

// The drop bounds behind the search's pruning (settle_gains): e(S) - e(S +
// w) <= min(e(S), p w / (q + w)) + kDropSlack for both terms, at S = 0, on
// and around the tables' knots, at their joins to the formulas (S = 1 and
// 4096 for the information table, 4096 for eq. 8's) and beyond, for w up to
// w_max (25: the paper's disk centre) and at several priors; and the bound is
// tight where the drop is steep (within 2x for the bound objective, where
// 2y / (2 + y) is close to 1 - e^-y).
TEST(HorizonPlanner, DropBoundsHold) {
  const double w_max = 25.0;
  Rng rng(11, Purpose::sensing);
  std::vector<double> points{0.0, 1e-300, 1e-9, 0.5, 1.0 - 1e-16, 1.0, 1.0 + 1e-15, 2.0, 4095.99, 4096.0, 4200.0, 1e5};
  for (int k = 0; k <= 256; ++k) points.push_back(k / 256.0);
  for (int e = 0; e < 12; ++e)
    for (int k = 0; k < 128; k += 7) points.push_back(std::ldexp(1.0 + k / 128.0, e));
  for (int k = 0; k < 4096; k += 13) points.push_back((k / 64.0) * (k / 64.0));
  const std::size_t fixed = points.size();
  for (int i = 0; i < 20000; ++i) points.push_back(i % 2 ? 4500 * rng.uniform() * rng.uniform() : 2 * rng.uniform());
  for (double prior : {0.5, 0.1, 0.9, 0.01}) {
    const BhattacharyyaTerm b(InformationTable::shared(decision_threshold(prior)));
    const LocalErrorTerm l(prior);
    for (const MapErrorTerm* e : {static_cast<const MapErrorTerm*>(&b), static_cast<const MapErrorTerm*>(&l)}) {
      double tightest = 0;
      for (std::size_t i = 0; i < points.size(); ++i) {
        const double S = points[i], eS = (*e)(S);
        double p, q;
        e->drop_bounds(&S, &eS, 1, w_max, &p, &q);
        ASSERT_GE(p, 0) << S;
        ASSERT_GE(q, 0) << S;
        for (double w : {0.0, 1e-9, 0.01, 0.5, 4.5, 10.0, w_max, w_max * rng.uniform()}) {
          const double drop = eS - (*e)(S + w), bound = std::min(eS, p * w / (q + w));
          ASSERT_LE(drop, bound + MapErrorTerm::kDropSlack) << "prior " << prior << " S " << S << " w " << w;
          if (i < fixed && drop > 1e-3) tightest = std::max(tightest, drop / bound);
        }
      }
      if (e == &b) {
        EXPECT_GT(tightest, 0.5) << prior;
      }
    }
  }
}

// The information table's slope bound: I(S + w) - I(S) <= w slope_bound(S)
// + 1e-8 (rounding, and the join to the formula at 4096), across the table.
TEST(HorizonPlanner, InformationSlopeBoundHolds) {
  for (double prior : {0.5, 0.2, 0.9}) {
    const auto table = InformationTable::shared(decision_threshold(prior));
    Rng rng(12, Purpose::sensing);
    for (int i = 0; i < 100000; ++i) {
      const double S = i % 3 == 0 ? rng.uniform() : 5000 * rng.uniform() * rng.uniform(), w = 30 * rng.uniform();
      ASSERT_LE((*table)(S + w) - (*table)(S), w * table->slope_bound(S) + 1e-8) << prior << " " << S << " " << w;
      ASSERT_LE(table->slope_bound(S), table->max_slope()) << S;
      ASSERT_NEAR(table->inverse_slope_bound(S) * table->slope_bound(S), 1.0, 1e-15);
    }
  }
}

TEST(HorizonPlanner, SettingsAreValidatedByKey) {
  for (const char* bad : {"planner.horizon.steps=0", "planner.horizon.steps=17", "planner.horizon.beam_width=0",
                          "planner.horizon.branching=0", "planner.horizon.connect_weight=-1",
                          "planner.horizon.territory_weight=1.5", "planner.horizon.objective=exact"}) {
    const std::string key = std::string(bad).substr(0, std::string(bad).find('='));
    try {
      parse_scenario("", "test", {bad});
      ADD_FAILURE() << bad << " was accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
  const Scenario s = parse_scenario("planner: {strategy: horizon, horizon: {steps: 3, connect_weight: 20}}", "test");
  EXPECT_EQ(s.planner.horizon.steps, 3);
  EXPECT_EQ(s.planner.horizon.connect_weight, 20.0);
  EXPECT_EQ(s.planner.horizon.beam_width, 8);
  EXPECT_NE(to_yaml(s).find("connect_weight: 20"), std::string::npos);
}

std::string run_trajectories(const Scenario& s, int steps) {
  Simulation sim(s);
  std::string out;
  for (int k = 0; k < steps; ++k) {
    sim.step();
    for (const auto& r : sim.base_station().last_rows())
      out += std::to_string(r.robot) + ":" + std::to_string(r.x_m) + "/" + std::to_string(r.y_m) + ",";
  }
  return out;
}

// Past the shipped three: six robots on a ring of 12 m around the base
// station. Runs are deterministic, and the robots spread out: with the
// territories and the others' pooled information (shared measurements) a
// larger share of the cells a robot senses is sensed by it alone than
// without them (territory_weight 1, nothing shared), whose robots converge
// on the base station's connected region. Measured over 40 steps: 0.441
// against 0.064.
double sensed_alone(const Scenario& s, int steps) {
  const Grid grid(s.workspace);
  const SensingModel sm(s.sensing, grid);
  std::vector<std::vector<std::uint8_t>> seen(s.robots.size(), std::vector<std::uint8_t>(grid.size(), 0));
  Simulation sim(s);
  for (int k = 0; k < steps; ++k) {
    sim.step();
    for (const auto& r : sim.base_station().last_rows())
      sm.for_each(grid, *grid.cell_at({r.x_m, r.y_m}), [&](Cell c, const DiskCell&) { seen[r.robot][c] = 1; });
  }
  std::size_t own = 0, alone = 0;
  for (Cell c = 0; c < grid.size(); ++c) {
    int by = 0;
    for (const auto& v : seen) by += v[c];
    own += by;
    alone += by == 1;
  }
  return static_cast<double>(alone) / static_cast<double>(own);
}

TEST(HorizonPlanner, ASixRobotTeamIsDeterministicAndSpreadsOut) {
  Scenario s = test::paper_scenario();
  s.robots.clear();
  for (int i = 0; i < 6; ++i)
    s.robots.push_back({{15 + 12 * std::cos(2 * M_PI * i / 6), 15 + 12 * std::sin(2 * M_PI * i / 6)}});
  s.planner.strategy = "horizon";
  s.planner.horizon.connect_weight = 10;
  s.assessment.share_measurements = true;
  const int steps = 40;
  EXPECT_EQ(run_trajectories(s, steps), run_trajectories(s, steps));
  const double spread = sensed_alone(s, steps);
  Scenario blind = s;
  blind.assessment.share_measurements = false;
  blind.planner.horizon.territory_weight = 1.0;
  const double together = sensed_alone(blind, steps);
  std::printf("six robots: %.3f of the cells a robot sensed by it alone; %.3f without territories or sharing\n",
              spread, together);
  EXPECT_GT(spread, together);
}

// One seed decides a run; shared measurements change it; both deterministic.
TEST(HorizonPlanner, WholeRunsAreDeterministic) {
  Scenario s = test::paper_scenario();
  s.planner.strategy = "horizon";
  s.planner.horizon.connect_weight = 10;
  const std::string a = run_trajectories(s, 40), b = run_trajectories(s, 40);
  EXPECT_EQ(a, b);
  s.assessment.share_measurements = true;
  const std::string c = run_trajectories(s, 40), d = run_trajectories(s, 40);
  EXPECT_EQ(c, d);
  EXPECT_NE(a, c);
  s.seed = 2;
  EXPECT_NE(run_trajectories(s, 40), c);
}

// The fast gains (patches of the parent's information, the memo of e) are
// the reference's arithmetic in the reference's order: a planner pair fed the
// same observations and plan inputs makes the same plans, bit for bit (the
// chosen candidate, every cell of the path, the value), at every plan of whole
// runs. Registered as a strategy so that the simulation drives both.
struct PlanCounts {
  long plans = 0, deep = 0;  // plans compared; of them, plans of more than one step
};
PlanCounts g_counts;

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

class CheckedHorizon final : public Planner {
 public:
  CheckedHorizon(const Scenario& s, const Grid& g, std::uint32_t r) : fast_(s, g, r), reference_(s, g, r) {
    reference_.use_reference_gains(true);
  }
  std::size_t choose(const PlanInput& in) override {
    const std::size_t k = fast_.choose(in), k_ref = reference_.choose(in);
    EXPECT_EQ(k, k_ref) << "robot " << in.robot << " step " << in.step;
    EXPECT_EQ(fast_.last_path(), reference_.last_path()) << "robot " << in.robot << " step " << in.step;
    EXPECT_TRUE(same_bits(fast_.last_value(), reference_.last_value()))
        << "robot " << in.robot << " step " << in.step << ": " << fast_.last_value() << " against "
        << reference_.last_value();
    ++g_counts.plans;
    g_counts.deep += fast_.last_path().size() > 1;
    return k;
  }
  void observe(const ChannelObservation& o) override {
    fast_.observe(o);
    reference_.observe(o);
  }

 private:
  HorizonPlanner fast_, reference_;
};

struct Variant {
  const char* name;
  const char* scenario;
  std::uint64_t seed;
  int steps;
  const char* overrides;  // YAML merged over the scenario's planner and assessment
};

void PrintTo(const Variant& v, std::ostream* os) { *os << v.name; }

class HorizonFastPath : public ::testing::TestWithParam<Variant> {};

TEST_P(HorizonFastPath, PlansAreTheReferencesBitForBit) {
  const Variant v = GetParam();
  register_planner("horizon_checked", [](const Scenario& s, const Grid& g, std::uint32_t r) {
    return std::make_unique<CheckedHorizon>(s, g, r);
  });
  Scenario s = load_scenario(test::source_path(v.scenario));
  s.seed = v.seed;
  s.steps = v.steps;
  const Scenario o = parse_scenario(v.overrides, "test");
  s.planner.horizon = o.planner.horizon;
  s.assessment.share_measurements = o.assessment.share_measurements;
  s.planner.strategy = "horizon_checked";
  g_counts = {};
  Simulation sim(s);
  for (int k = 0; k < s.steps; ++k) sim.step();
  EXPECT_GE(g_counts.plans, static_cast<long>(s.robots.size()) * (s.steps - 1));
  EXPECT_GT(g_counts.deep, g_counts.plans / 2);
}

INSTANTIATE_TEST_SUITE_P(
    Scenarios, HorizonFastPath,
    ::testing::Values(Variant{"Paper", "scenarios/paper.yaml", 1, 150, "planner: {strategy: horizon}"},
                      Variant{"PaperSeed5SharedExactError", "scenarios/paper.yaml", 5, 100,
                              "planner: {strategy: horizon, horizon: {connect_weight: 10, final_weight: 0.5, "
                              "objective: error_probability}}\nassessment: {share_measurements: true}"},
                      Variant{"Corner8DeeperWiderShared", "scenarios/corner8.yaml", 3, 60,
                              "planner: {strategy: horizon, horizon: {steps: 8, beam_width: 12}}\n"
                              "assessment: {share_measurements: true}"},
                      Variant{"CornerBaseSeed11NoTerritories", "scenarios/corner_base.yaml", 11, 80,
                              "planner: {strategy: horizon, horizon: {connect_weight: 10, territory_weight: 1}}"}),
    [](const ::testing::TestParamInfo<Variant>& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace cas
