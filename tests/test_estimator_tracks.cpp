// The ml predictor where robots learn (issue 25): samples that are a 1 %
// survey plus a robot's own track of cells a step apart, on the paper field
// (60 x 60 cells of 0.5 m, xi = 4 dB, beta = 4 m, omega = 2 dB) over seeds
// 1-20. Per regime (path shape x length) and per assessment.predictive
// (plugin, posterior): the held-out mean of z^2 = ((P - P^) / delta)^2, the
// coverage of the nominal 95 % interval and the MSE, at 300 cells drawn
// anywhere plus up to 300 drawn within 2 m of the track (the cells a robot
// chooses among next). Also repeated positions and small samples in
// cas_channel (fit_channel, predict_channel).
//
// Label `calibration` (tests/CMakeLists.txt): the table takes about 8 s on an
// idle core; ctest -L calibration runs the file.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "cas/channel.hpp"
#include "cas/channel_fit.hpp"
#include "cas/grid.hpp"
#include "cas/predictor.hpp"
#include "cas/rng.hpp"

namespace cas {
namespace {

enum class Path { survey_only, straight, turning, parked };

struct Regime {
  const char* name;
  Path path;
  int steps;         // the robot's steps (positions visited, repeats included)
  bool survey = true;
  int stride = 1;    // cells a step (straight and parked; turning: 2); 4 = d_max = 2 m
};

// A seed's field: the scenario defaults (the paper field) at that seed, its
// power per cell computed once.
struct SeedField {
  Scenario scenario;
  Grid grid;
  std::vector<double> power;
  PathLoss path_loss;
};

const SeedField& seed_field(std::uint64_t seed) {
  static std::map<std::uint64_t, SeedField> cache;
  auto it = cache.find(seed);
  if (it != cache.end()) return it->second;
  Scenario s;
  s.seed = seed;
  const Grid g(s.workspace);
  const ChannelField truth(s, g);
  std::vector<double> p(g.size());
  for (Cell c = 0; c < g.size(); ++c) p[c] = truth.power_db(c);
  return cache.emplace(seed, SeedField{s, g, p, {s.base_station.position_m, s.channel.min_distance_m}})
      .first->second;
}

// The cells a robot visits, in order (repeats kept: a parked robot measures
// its cell again and again). straight: one cell a step in one of 8 headings,
// reflected at the walls; turning: two cells a step, a quarter turn left or
// right every 5 steps; parked: a straight approach for a third of the steps,
// then the last cell for the rest.
std::vector<Cell> track(const Grid& g, Path path, int steps, int stride_cells, std::uint64_t seed) {
  Rng rng(seed, Purpose::planner, 925);
  int x = 6 + static_cast<int>(rng.below(static_cast<std::uint64_t>(g.nx() - 12)));
  int y = 6 + static_cast<int>(rng.below(static_cast<std::uint64_t>(g.ny() - 12)));
  static const int kHead[8][2] = {{1, 0}, {1, 1}, {0, 1}, {-1, 1}, {-1, 0}, {-1, -1}, {0, -1}, {1, -1}};
  const int h = static_cast<int>(rng.below(8));
  int dx = kHead[h][0], dy = kHead[h][1];
  const int stride = path == Path::turning ? 2 : stride_cells;
  const int moving = path == Path::parked ? steps / 3 : steps;
  std::vector<Cell> out;
  for (int k = 0; k < steps; ++k) {
    out.push_back(g.index(x, y));
    if (k + 1 >= moving) continue;
    if (path == Path::turning && k % 5 == 4) {
      const int t = dx;
      if (rng.below(2)) dx = -dy, dy = t; else dx = dy, dy = -t;
    }
    if (x + stride * dx < 0 || x + stride * dx >= g.nx()) dx = -dx;
    if (y + stride * dy < 0 || y + stride * dy >= g.ny()) dy = -dy;
    x += stride * dx, y += stride * dy;
  }
  return out;
}

struct Score {
  double z2 = 0, cover = 0, se = 0;
  int n = 0;
  double z2_near = 0, cover_near = 0;
  int n_near = 0;
  double mean_z2() const { return z2 / n; }
  double coverage() const { return cover / n; }
  double mse() const { return se / n; }
};

// One seed of one regime: the robot's predictor (refitted on its schedule as
// samples arrive, as in a run), scored at the held-out cells.
void score_seed(const Regime& r, const std::string& predictive, std::uint64_t seed, Score& sc) {
  const SeedField& f = seed_field(seed);
  AssessmentConfig cfg;
  cfg.predictive = predictive;
  ChannelPredictor pred(f.grid, f.path_loss, cfg, std::nullopt);
  std::vector<bool> sampled(f.grid.size(), false);
  if (r.survey)
    for (Cell c : survey_cells(f.grid, 0.01, seed)) pred.add_sample(c, f.power[c]), sampled[c] = true;
  std::vector<Cell> path;
  if (r.path != Path::survey_only) path = track(f.grid, r.path, r.steps, r.stride, seed);
  for (Cell c : path) {
    pred.add_sample(c, f.power[c]), sampled[c] = true;
    if (pred.size() >= kMinMlSamples) pred.params();  // the refit schedule of a robot's steps
  }
  // Held out: 300 cells anywhere, then up to 300 within 2 m of the track.
  Rng rng(seed, Purpose::survey, 78);
  std::vector<bool> used(f.grid.size(), false);
  std::vector<std::pair<Cell, bool>> queries;
  for (int tries = 0; queries.size() < 300 && tries < 100000; ++tries) {
    const Cell c = static_cast<Cell>(rng.below(f.grid.size()));
    if (!sampled[c] && !used[c]) used[c] = true, queries.push_back({c, false});
  }
  std::vector<Cell> corridor;
  for (Cell c = 0; c < f.grid.size(); ++c) {
    if (sampled[c] || used[c]) continue;
    for (Cell t : path)
      if (std::hypot(f.grid.centre(c)[0] - f.grid.centre(t)[0], f.grid.centre(c)[1] - f.grid.centre(t)[1]) <= 2.0) {
        corridor.push_back(c);
        break;
      }
  }
  for (std::size_t k = 0; k < 300 && !corridor.empty(); ++k) {
    const std::size_t j = k + rng.below(corridor.size() - k);
    std::swap(corridor[k], corridor[j]);
    queries.push_back({corridor[k], true});
    if (k + 1 == corridor.size()) break;
  }
  for (const auto& [c, near] : queries) {
    const Prediction p = pred.predict(f.grid.centre(c));
    const double e = f.power[c] - p.mean_db, z = e / p.std_db;
    const bool in = std::abs(z) <= 1.959964;
    sc.z2 += z * z, sc.cover += in, sc.se += e * e, ++sc.n;
    if (near) sc.z2_near += z * z, sc.cover_near += in, ++sc.n_near;
  }
}

Score score(const Regime& r, const std::string& predictive, int seeds = 20) {
  Score sc;
  for (int s = 1; s <= seeds; ++s) score_seed(r, predictive, static_cast<std::uint64_t>(s), sc);
  std::printf("| %-16s | %-9s | %.3f | %.1f %% | %.3f | near: %.3f, %.1f %% (%d) |\n", r.name, predictive.c_str(),
              sc.mean_z2(), 100 * sc.coverage(), sc.mse(), sc.n_near ? sc.z2_near / sc.n_near : 0.0,
              sc.n_near ? 100 * sc.cover_near / sc.n_near : 0.0, sc.n_near);
  return sc;
}

const std::vector<Regime>& regimes() {
  static const std::vector<Regime> r{
      {"survey", Path::survey_only, 0},     {"straight 15", Path::straight, 15}, {"straight 30", Path::straight, 30},
      {"straight 60", Path::straight, 60},  {"turning 15", Path::turning, 15},   {"turning 30", Path::turning, 30},
      {"turning 60", Path::turning, 60},    {"parked 30", Path::parked, 30},     {"parked 90", Path::parked, 90},
      {"straight 30x2m", Path::straight, 30, true, 4}, {"track only 15", Path::straight, 15, false},
      {"track only 60", Path::straight, 60, false},  {"track only 30x2m", Path::straight, 30, false, 4},
  };
  return r;
}

// Every regime under both predictives, computed once (about 7 s in all).
struct Row {
  Score plugin, posterior;
};
const std::vector<Row>& table() {
  static const std::vector<Row> rows = [] {
    std::printf("| regime | predictive | z^2 | 95 %% coverage | MSE dB^2 | within 2 m of the track |\n");
    std::vector<Row> out;
    for (const Regime& r : regimes()) out.push_back({score(r, "plugin"), score(r, "posterior")});
    return out;
  }();
  return rows;
}

// Every row of the table against the targets, in one test (the
// table is computed once per process): held-out z^2 in [0.8, 1.25] and
// coverage in 93-97 % (each pooled over 20 fields, 5300-12000 cells: the SE
// of the coverage is about 0.3 %, of z^2 about 0.03 after the fields'
// spread), and the posterior's MSE at most 2 % above the plugin's:
//  - with a survey (every regime a robot is in: a 1 % survey plus its
//    track), under both predictives. Measured: plugin z^2 0.97-1.08,
//    coverage 93.7-95.2 %; posterior 0.92-1.02, 94.5-95.8 %; MSE -0.6 % to
//    +0.8 %;
//  - a track alone (no survey), the hardest case, under the
//    posterior (the prior on the sill does it: predictor.hpp). Measured:
//    z^2 0.84-1.07, coverage 94.1-96.3 % (plugin: 15 cells in a line z^2
//    1.86, coverage 83.4 %); the prior on n_PL cuts the MSE (118 -> 26 dB^2
//    for 15 cells in a line). The plugin is not asserted there: it is the
//    MAP plugged in, as it always was.
TEST(TrackCalibration, TargetsInEveryRegime) {
  const auto& rows = table();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const Regime& r = regimes()[i];
    const Score &plugin = rows[i].plugin, &posterior = rows[i].posterior;
    EXPECT_LE(posterior.mse(), 1.02 * plugin.mse()) << r.name;
    std::vector<const Score*> calibrated{&posterior};
    if (r.survey) calibrated.push_back(&plugin);
    for (const Score* sc : calibrated) {
      const char* mode = sc == &plugin ? "plugin" : "posterior";
      EXPECT_GE(sc->mean_z2(), 0.8) << r.name << " " << mode;
      EXPECT_LE(sc->mean_z2(), 1.25) << r.name << " " << mode;
      EXPECT_GE(sc->coverage(), 0.93) << r.name << " " << mode;
      EXPECT_LE(sc->coverage(), 0.97) << r.name << " " << mode;
    }
  }
}

// Deterministic: two predictors fed the same samples, and a copy, give the
// same doubles (the planner's choices, and the DDS runs' equality with
// cas_sim, depend on it); the nodes' weights sum to 1.
TEST(TrackCalibration, PosteriorIsDeterministic) {
  const SeedField& f = seed_field(4);
  AssessmentConfig cfg;
  cfg.predictive = "posterior";
  ChannelPredictor a(f.grid, f.path_loss, cfg, std::nullopt), b(f.grid, f.path_loss, cfg, std::nullopt);
  for (Cell c : track(f.grid, Path::turning, 30, 1, 4)) a.add_sample(c, f.power[c]), b.add_sample(c, f.power[c]);
  ChannelPredictor c = a;
  const std::vector<Point2> q{{2.25, 2.25}, {15.25, 15.25}, {28.75, 5.25}};
  std::vector<Prediction> pa, pb, pc;
  a.predict(q[0], q, pa), b.predict(q[0], q, pb), c.predict(q[0], q, pc);
  for (std::size_t i = 0; i < q.size(); ++i) {
    EXPECT_EQ(pa[i].mean_db, pb[i].mean_db);
    EXPECT_EQ(pa[i].std_db, pb[i].std_db);
    EXPECT_EQ(pa[i].mean_db, pc[i].mean_db);
    EXPECT_EQ(pa[i].std_db, pc[i].std_db);
  }
  const auto nodes = a.posterior_nodes();
  ASSERT_EQ(nodes.size(), 5u);
  double total = 0;
  for (const auto& n : nodes) total += n.weight;
  EXPECT_NEAR(total, 1.0, 1e-12);
  AssessmentConfig plug;
  ChannelPredictor p(f.grid, f.path_loss, plug, std::nullopt);
  for (Cell cell : track(f.grid, Path::turning, 30, 1, 4)) p.add_sample(cell, f.power[cell]);
  // The plugin's MAP is the posterior's node 0 but for the prior extent (the
  // samples' vs the workspace's): different, and the mixture is wider than
  // the plugin at the far corner.
  EXPECT_NE(p.params().beta_m, a.params().beta_m);
  std::vector<Prediction> pp;
  p.predict(q[0], q, pp);
  EXPECT_GT(pa[0].std_db, pp[0].std_db);
}

}  // namespace
}  // namespace cas
