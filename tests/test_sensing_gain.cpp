// The local gain of eq. 14 (sensing_gain.hpp): the kept terms (cached(), and
// prepare() + prepared()) give the direct sum bit for bit, on random
// information sums, after random updates of S (a robot sensing), for interior
// and border candidates; the direct sum agrees with the exact information
// function I(S) of detection.hpp to the table's accuracy.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "cas/config.hpp"
#include "cas/detection.hpp"
#include "cas/grid.hpp"
#include "cas/rng.hpp"
#include "cas/sensing_gain.hpp"

namespace cas {
namespace {

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

struct World {
  Grid grid{40, 30, 0.5};  // 20 m x 15 m: candidates near every border
  SensingConfig sensing;   // the paper's: A = 5, nu = 0.5, eps = 1, 3 m
  SensingModel model{sensing, grid};
  std::shared_ptr<const InformationTable> table = InformationTable::shared(0.0);
  std::vector<double> S, I;
  World() : S(grid.size(), 0.0), I(grid.size(), 0.0) {}
  // A robot sensing from `pose`, as RobotAgent::sense updates S and I.
  void sense(Cell pose) {
    model.for_each(grid, pose, [&](Cell c, const DiskCell& d) {
      S[c] += d.weight;
      I[c] = (*table)(S[c]);
    });
  }
};

TEST(SensingGain, DistinctWeightsOfThePaperDisk) {
  World w;
  SensingGain g(w.model, w.grid, w.table);
  // 109 disk cells at 18 distinct squared distances dx^2 + dy^2 < 36:
  // 0 1 2 4 5 8 9 10 13 16 17 18 20 25 26 29 32 34.
  EXPECT_EQ(w.model.disk().size(), 109u);
  EXPECT_EQ(g.distinct_weights(), 18u);
  EXPECT_TRUE(g.caching());
  double sum = 0;
  for (const auto& d : w.model.disk()) sum += d.weight;
  EXPECT_TRUE(same_bits(g.weight_sum(), sum));
}

TEST(SensingGain, KeptTermsEqualTheDirectSumBitForBit) {
  World w;
  SensingGain cached(w.model, w.grid, w.table), prepared(w.model, w.grid, w.table);
  const SensingGain direct(w.model, w.grid, w.table);
  const auto moves = w.grid.disk(2.0, /*inclusive=*/true);  // the paper's 49 candidates
  Rng rng(11, Purpose::planner);
  // A robot wandering (sometimes to the borders, sometimes staying), and
  // random extra updates elsewhere (S of cells far from it changing too).
  Cell pose = w.grid.index(20, 15);
  std::size_t compared = 0;
  for (int step = 0; step < 300; ++step) {
    const int x = static_cast<int>(rng.below(w.grid.nx())), y = static_cast<int>(rng.below(w.grid.ny()));
    if (step % 5 != 0) pose = w.grid.index(x, y);
    w.sense(pose);
    if (step % 7 == 0) w.sense(w.grid.index(static_cast<int>(rng.below(w.grid.nx())), y));
    prepared.prepare(pose, moves, w.S, w.I);
    const int px = w.grid.ix(pose), py = w.grid.iy(pose);
    for (const auto& m : moves) {
      if (!w.grid.contains(px + m.dx, py + m.dy)) continue;
      const Cell c = w.grid.index(px + m.dx, py + m.dy);
      const double want = direct.direct(c, w.S, w.I);
      ASSERT_TRUE(same_bits(cached.cached(c, w.S, w.I), want)) << "step " << step << " cell " << c;
      ASSERT_TRUE(same_bits(prepared.prepared(c, w.S, w.I), want)) << "step " << step << " cell " << c;
      ++compared;
    }
    // Any cell at all, not only candidates.
    const Cell any = static_cast<Cell>(rng.below(w.grid.size()));
    ASSERT_TRUE(same_bits(cached.cached(any, w.S, w.I), direct.direct(any, w.S, w.I)));
  }
  EXPECT_GT(compared, 10000u);
  // The point of it: far fewer table lookups than the direct sums' 109 per
  // candidate.
  EXPECT_LT(prepared.terms_computed(), compared * 109 / 2);
}

TEST(SensingGain, DirectSumMatchesTheExactInformation) {
  World w;
  const SensingGain g(w.model, w.grid, w.table);
  Rng rng(12, Purpose::planner);
  // S from 0 to beyond the table's end (4096), on every cell.
  for (Cell c = 0; c < w.grid.size(); ++c) {
    const double u = rng.uniform();
    w.S[c] = u < 0.2 ? 0.0 : std::exp(12 * rng.uniform() - 4);
    w.I[c] = (*w.table)(w.S[c]);
  }
  for (int trial = 0; trial < 200; ++trial) {
    const Cell c0 = static_cast<Cell>(rng.below(w.grid.size()));
    double exact = 0;
    w.model.for_each(w.grid, c0, [&](Cell q, const DiskCell& d) {
      exact += information(w.S[q] + d.weight, 0.0) - information(w.S[q], 0.0);
    });
    // The table is within 1e-9 of I per value, two values per disk cell.
    EXPECT_NEAR(g.direct(c0, w.S, w.I), exact, 2 * 109 * 1e-9) << "cell " << c0;
  }
}

TEST(SensingGain, LargeGridsSumDirectly) {
  // 2000 x 2000 cells times 18 weights is beyond kMaxKeptTerms: no terms are
  // kept (no memory), and cached() is the direct sum.
  const Grid big(2000, 2000, 0.5);
  const SensingConfig cfg;
  const SensingModel model(cfg, big);
  SensingGain g(model, big, InformationTable::shared(0.0));
  EXPECT_FALSE(g.caching());
  std::vector<double> S(big.size(), 0.0), I(big.size(), 0.0);
  const auto table = InformationTable::shared(0.0);
  const Cell c = big.index(1000, 1000);
  model.for_each(big, c, [&](Cell q, const DiskCell& d) { S[q] = 3 * d.weight, I[q] = (*table)(S[q]); });
  const auto moves = big.disk(2.0, true);
  g.prepare(c, moves, S, I);
  EXPECT_TRUE(same_bits(g.cached(c, S, I), g.direct(c, S, I)));
  EXPECT_TRUE(same_bits(g.prepared(c, S, I), g.direct(c, S, I)));
  EXPECT_EQ(g.terms_computed(), 0u);
}

}  // namespace
}  // namespace cas
