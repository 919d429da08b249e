// The true channel (Sec. II-B, DESIGN.md section 3): the shadowing field by
// circulant embedding (moments and correlation against exp(-d / beta) with
// tolerances from the exact variance of each estimator), its determinism, the
// i.i.d. multipath, the path-loss trend, the link threshold of eq. 2 and the
// a-priori survey.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <set>
#include <vector>

#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/detection.hpp"
#include "cas/grid.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

// ---------------------------------------------------------------------------
// Exact variances of the estimators used below, for a zero-mean stationary
// Gaussian field on an mx x my block with covariance C(dx, dy) (in cells).
// Sums over pairs of cells (p, q) depend only on delta = p - q, which occurs
// (mx - |dx|)(my - |dy|) times.
double lag_sum(int mx, int my, const std::function<double(int, int)>& f) {
  double s = 0;
  for (int dy = -(my - 1); dy <= my - 1; ++dy)
    for (int dx = -(mx - 1); dx <= mx - 1; ++dx) s += double(mx - std::abs(dx)) * double(my - std::abs(dy)) * f(dx, dy);
  return s;
}

struct ExpCov {
  double var, beta_cells;
  double operator()(int dx, int dy) const { return var * std::exp(-std::hypot(dx, dy) / beta_cells); }
};

// Var of the spatial mean (1/N) sum x_p.
double var_of_mean(int nx, int ny, const ExpCov& C) {
  const double N = double(nx) * ny;
  return lag_sum(nx, ny, [&](int dx, int dy) { return C(dx, dy); }) / (N * N);
}
// Var of V = (1/N) sum x_p^2 (E V = C(0)): Cov(x_p^2, x_q^2) = 2 C(p - q)^2.
double var_of_mean_square(int nx, int ny, const ExpCov& C) {
  const double N = double(nx) * ny;
  return 2 * lag_sum(nx, ny, [&](int dx, int dy) { return C(dx, dy) * C(dx, dy); }) / (N * N);
}
// Var of c^(L) = (1/M) sum_p x_p x_{p+L} over the M = (nx - Lx)(ny - Ly)
// pairs inside the grid (Lx, Ly >= 0). Isserlis:
// Cov(x_p x_{p+L}, x_q x_{q+L}) = C(d)^2 + C(d + L) C(d - L), d = p - q.
double var_of_lag_cov(int nx, int ny, int Lx, int Ly, const ExpCov& C) {
  const int mx = nx - Lx, my = ny - Ly;
  const double M = double(mx) * my;
  return lag_sum(mx, my, [&](int dx, int dy) { return C(dx, dy) * C(dx, dy) + C(dx + Lx, dy + Ly) * C(dx - Lx, dy - Ly); }) /
         (M * M);
}
// Var of the semivariogram g^(L) = (1/2M) sum_p (x_p - x_{p+L})^2:
// with D_p = x_p - x_{p+L}, Cov(D_p, D_q) = 2 C(d) - C(d + L) - C(d - L) and
// Cov(D_p^2, D_q^2) = 2 Cov(D_p, D_q)^2.
double var_of_semivariogram(int nx, int ny, int Lx, int Ly, const ExpCov& C) {
  const int mx = nx - Lx, my = ny - Ly;
  const double M = double(mx) * my;
  return lag_sum(mx, my,
                 [&](int dx, int dy) {
                   const double c = 2 * C(dx, dy) - C(dx + Lx, dy + Ly) - C(dx - Lx, dy - Ly);
                   return 2 * c * c;
                 }) /
         (4 * M * M);
}

double lag_cov(const std::vector<double>& f, int nx, int ny, int Lx, int Ly) {
  double s = 0;
  for (int y = 0; y + Ly < ny; ++y)
    for (int x = 0; x + Lx < nx; ++x) s += f[y * nx + x] * f[(y + Ly) * nx + x + Lx];
  return s / (double(nx - Lx) * (ny - Ly));
}
double semivariogram(const std::vector<double>& f, int nx, int ny, int Lx, int Ly) {
  double s = 0;
  for (int y = 0; y + Ly < ny; ++y)
    for (int x = 0; x + Lx < nx; ++x) {
      const double d = f[y * nx + x] - f[(y + Ly) * nx + x + Lx];
      s += d * d;
    }
  return s / (2.0 * (nx - Lx) * (ny - Ly));
}

// ---------------------------------------------------------------------------
// generate_shadowing

TEST(Shadowing, MomentsAndCorrelationMatchTheExponentialModel) {
  // 64 x 64 cells of 0.5 m (32 m square), xi = 4 dB, beta = 4 m (8 cells),
  // 200 seeds. Each statistic is averaged over the seeds and compared with its
  // expectation within 4 standard deviations, the SD being the exact one of
  // the estimator for this covariance on this grid (helpers above) over
  // sqrt(200) independent fields. (The effective sample size of one field is
  // small: SD of the spatial mean of one field = 1.06 dB, i.e. ~14 cells' worth
  // of independent draws.)
  // Estimators use the known mean 0, so they are unbiased.
  //   mean:              E = 0,           SD = sqrt(var_of_mean / 200)
  //   (1/N) sum x^2:     E = xi^2 = 16,   SD = sqrt(var_of_mean_square / 200)
  //   lag covariance at (L, 0), (0, L), (L, L), L = 1..16 cells:
  //                      E = 16 exp(-0.5 L |(1,0)| / 4) etc.
  // 51 comparisons at 4 SD: a false alarm has probability ~3e-3 for a correct
  // generator; with fixed seeds the outcome is deterministic.
  // Measured: max |z| = 1.65 over the 51 comparisons; mean -0.12 dB
  // (SD 0.075), mean square 16.03 (SD 0.23).
  const int n = 64, seeds = 200;
  const double h = 0.5, xi = 4.0, beta = 4.0;
  const Grid grid(n, n, h);
  const ExpCov C{xi * xi, beta / h};
  double mean = 0, ms = 0;
  struct Lag {
    int Lx, Ly;
    double sum = 0;
  };
  std::vector<Lag> lags;
  for (int L = 1; L <= 16; ++L) {
    lags.push_back({L, 0});
    lags.push_back({0, L});
    lags.push_back({L, L});
  }
  for (int s = 0; s < seeds; ++s) {
    ShadowingStats st;
    const auto f = generate_shadowing(grid, xi, beta, 1000 + s, &st);
    ASSERT_EQ(f.size(), grid.size());
    EXPECT_EQ(st.clipped_fraction, 0.0);
    EXPECT_GE(st.embed_nx, 2 * (n - 1));
    EXPECT_GE(st.embed_ny, 2 * (n - 1));
    double m = 0, q = 0;
    for (double v : f) m += v, q += v * v;
    mean += m / f.size();
    ms += q / f.size();
    for (auto& l : lags) l.sum += lag_cov(f, n, n, l.Lx, l.Ly);
  }
  mean /= seeds, ms /= seeds;
  double max_z = 0;
  auto check = [&](const char* what, double got, double want, double var) {
    const double sd = std::sqrt(var / seeds), z = (got - want) / sd;
    max_z = std::max(max_z, std::fabs(z));
    EXPECT_LE(std::fabs(z), 4.0) << what << ": got " << got << " want " << want << " sd " << sd;
  };
  check("mean", mean, 0.0, var_of_mean(n, n, C));
  check("mean square", ms, xi * xi, var_of_mean_square(n, n, C));
  for (const auto& l : lags) {
    const std::string what = "lag (" + std::to_string(l.Lx) + "," + std::to_string(l.Ly) + ")";
    check(what.c_str(), l.sum / seeds, C(l.Lx, l.Ly), var_of_lag_cov(n, n, l.Lx, l.Ly, C));
  }
  std::printf("shadowing 64x64, beta 4 m, %d seeds: mean %.4f (sd %.4f), mean square %.4f (sd %.4f); max |z| %.2f\n",
              seeds, mean, std::sqrt(var_of_mean(n, n, C) / seeds), ms,
              std::sqrt(var_of_mean_square(n, n, C) / seeds), max_z);
}

TEST(Shadowing, PaperParametersNeedNoClipping) {
  // The paper's channel on the default workspace (30 m, 0.5 m cells):
  // xi = 4 dB, beta = 4 m. The minimal embedding 2 (60 - 1) = 118 -> 120
  // (the next 2^a 3^b 5^c) is already non-negative definite.
  const Scenario s;
  const Grid grid(s.workspace);
  ASSERT_EQ(grid.nx(), 60);
  const ChannelField field(s, grid);
  EXPECT_EQ(field.shadowing_stats().clipped_fraction, 0.0);
  EXPECT_EQ(field.shadowing_stats().embed_nx, 120);
  EXPECT_EQ(field.shadowing_stats().embed_ny, 120);
}

TEST(Shadowing, LargeDecorrelationDistanceKeepsTheVariance) {
  // beta = 20 m on the 30 m workspace (40 cells on 60): the embedding has to
  // grow (to 375 x 375 measured) but stays exact (clipped_fraction 0). One
  // field carries little information about the sill (all its cells are
  // correlated: SD of (1/N) sum x^2 of one field = 0.74 xi^2), so two checks,
  // each within 4 exact SDs over 100 seeds:
  //   (1/N) sum x^2 -> xi^2 = 16 (SD over 100 seeds 1.18, i.e. 7 %);
  //   the semivariogram at lags 1, 2, 4, 8 cells along x, expectation
  //   xi^2 (1 - exp(-0.5 L / 20)), which pins the covariance near the origin
  //   to ~1 % (increments are nearly independent).
  // Measured: embed 375 x 375, clipped 0; mean square 16.67 (z = +0.57);
  // semivariogram z = +1.50, +0.55, +0.47, +1.04.
  const int n = 60, seeds = 100;
  const double h = 0.5, xi = 4.0, beta = 20.0;
  const Grid grid(n, n, h);
  const ExpCov C{xi * xi, beta / h};
  double ms = 0;
  const int lag_list[] = {1, 2, 4, 8};
  double g[4] = {0, 0, 0, 0};
  ShadowingStats st;
  for (int s = 0; s < seeds; ++s) {
    const auto f = generate_shadowing(grid, xi, beta, 500 + s, &st);
    double q = 0;
    for (double v : f) q += v * v;
    ms += q / f.size();
    for (int k = 0; k < 4; ++k) g[k] += semivariogram(f, n, n, lag_list[k], 0);
  }
  EXPECT_EQ(st.clipped_fraction, 0.0);
  ms /= seeds;
  const double sd_ms = std::sqrt(var_of_mean_square(n, n, C) / seeds);
  EXPECT_NEAR(ms, xi * xi, 4 * sd_ms);
  std::printf("beta 20 m on 30 m: embed %d x %d, clipped %.3g; mean square %.3f (want 16, sd %.3f)", st.embed_nx,
              st.embed_ny, st.clipped_fraction, ms, sd_ms);
  for (int k = 0; k < 4; ++k) {
    const int L = lag_list[k];
    const double want = C(0, 0) - C(L, 0), sd = std::sqrt(var_of_semivariogram(n, n, L, 0, C) / seeds);
    EXPECT_NEAR(g[k] / seeds, want, 4 * sd) << "lag " << L;
    std::printf("; g(%d) %.4f (want %.4f, z %+.2f)", L, g[k] / seeds, want, (g[k] / seeds - want) / sd);
  }
  std::printf("\n");

  // Larger still (beta = 40 m on 30 m): the embedding reaches its growth limit
  // and negative eigenvalues are clipped; the reported fraction (6.7e-4
  // measured) must stay small. Clipping adds the clipped mass to the diagonal,
  // i.e. inflates the variance by about that fraction.
  ShadowingStats big;
  generate_shadowing(grid, xi, 40.0, 1, &big);
  EXPECT_LT(big.clipped_fraction, 1e-2);
  std::printf("beta 40 m on 30 m: embed %d x %d, clipped_fraction %.3g\n", big.embed_nx, big.embed_ny,
              big.clipped_fraction);
}

TEST(Shadowing, DeterministicPerSeed) {
  const Grid grid(40, 30, 0.5);  // non-square on purpose
  const auto a = generate_shadowing(grid, 4.0, 4.0, 7);
  const auto b = generate_shadowing(grid, 4.0, 4.0, 7);
  const auto c = generate_shadowing(grid, 4.0, 4.0, 8);
  ASSERT_EQ(a.size(), 1200u);
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0) << "same seed, same bits";
  int same = 0;
  for (std::size_t i = 0; i < a.size(); ++i) same += a[i] == c[i];
  EXPECT_EQ(same, 0) << "another seed gives another field";
  // xi = 0: no shadowing at all.
  const auto z = generate_shadowing(grid, 0.0, 4.0, 7);
  EXPECT_TRUE(std::all_of(z.begin(), z.end(), [](double v) { return v == 0.0; }));
  // The variance scales with xi^2: the same white noise drives the field,
  // so xi = 8 gives exactly twice the xi = 4 field (up to rounding).
  const auto d = generate_shadowing(grid, 8.0, 4.0, 7);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(d[i], 2 * a[i], 1e-12 * (1 + std::fabs(a[i])));
}

// ---------------------------------------------------------------------------
// ChannelField

TEST(ChannelField, MultipathIsIidWithVarianceOmegaSquared) {
  // Default scenario: 3600 cells, omega = 1.9975 dB; 8 seeds (28,800 draws).
  // For i.i.d. N(0, omega^2): mean SD = omega / sqrt(N), (1/N) sum x^2 SD =
  // omega^2 sqrt(2 / N), neighbour correlation (and correlation with the
  // shadowing, independent by construction) SD ~ 1/sqrt(N). 4 SD each.
  // Measured: mean 0.0063 (SD 0.012), variance 3.986 (omega^2 = 3.990,
  // SD 0.033), lag-1 correlation 0.0014 (x) and 0.0037 (y), correlation with
  // the shadowing 0.0053 (SD 0.0059).
  Scenario s;
  const Grid grid(s.workspace);
  const double w = s.channel.omega_db;
  double sum = 0, sq = 0, nx_corr = 0, ny_corr = 0, sh_corr = 0, sh_sq = 0;
  long N = 0, Nx = 0, Ny = 0;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    s.seed = seed;
    const ChannelField field(s, grid);
    const auto& mp = field.multipath_db();
    const auto& sh = field.shadowing_db();
    ASSERT_EQ(mp.size(), grid.size());
    for (Cell c = 0; c < grid.size(); ++c) {
      sum += mp[c], sq += mp[c] * mp[c], sh_corr += mp[c] * sh[c], sh_sq += sh[c] * sh[c];
      ++N;
      if (grid.ix(c) + 1 < grid.nx()) nx_corr += mp[c] * mp[c + 1], ++Nx;
      if (grid.iy(c) + 1 < grid.ny()) ny_corr += mp[c] * mp[c + grid.nx()], ++Ny;
      // Components add up exactly.
      EXPECT_EQ(field.power_db(c), field.path_loss_db()[c] + sh[c] + mp[c]);
    }
  }
  const double var = sq / N;
  EXPECT_NEAR(sum / N, 0.0, 4 * w / std::sqrt(double(N)));
  EXPECT_NEAR(var, w * w, 4 * w * w * std::sqrt(2.0 / N));
  EXPECT_NEAR(nx_corr / Nx / (w * w), 0.0, 4 / std::sqrt(double(Nx)));
  EXPECT_NEAR(ny_corr / Ny / (w * w), 0.0, 4 / std::sqrt(double(Ny)));
  // Products m_c s_c are uncorrelated across cells (m i.i.d., independent of
  // s), so the sample correlation has SD 1/sqrt(N) however smooth s is.
  EXPECT_NEAR(sh_corr / std::sqrt(sq * sh_sq), 0.0, 4 / std::sqrt(double(N)));
  std::printf("multipath: mean %.4f, var %.4f (omega^2 %.4f, sd %.4f), lag-1 corr x %.4f y %.4f, corr with shadowing %.4f\n",
              sum / N, var, w * w, w * w * std::sqrt(2.0 / N), nx_corr / Nx / (w * w), ny_corr / Ny / (w * w),
              sh_corr / std::sqrt(sq * sh_sq));
}

// What a robot could know of a cell's connection if it knew the path loss
// and the shadowing exactly: the multipath term (i.i.d. N(0, omega^2) per
// cell) leaves P(connected) = Q((P_th - PL - shadowing) / omega). The sum of
// these probabilities is the expected number of connected cells (checked
// against the count, SD sqrt(sum P (1 - P))), and the README's frontier
// section quotes the fractions (20 seeds of paper.yaml and corner_base.yaml,
// the seeds of its Monte Carlo tables).
TEST(ChannelField, WhatTheShadowingAloneTellsOfAConnection) {
  struct Case {
    const char* file;
    std::uint64_t first_seed;
    double connected, reliable, uncertain;  // the README's figures
  };
  for (const Case& k : {Case{"scenarios/paper.yaml", 1, 0.315, 0.171, 0.305},
                        Case{"scenarios/corner_base.yaml", 7, 0.098, 0.054, 0.102}}) {
    Scenario s = load_scenario(test::source_path(k.file));
    const Grid grid(s.workspace);
    const LinkModel link(s.channel);
    const double th = link.power_threshold_db(), w = s.channel.omega_db;
    double n = 0, kept = 0, expected = 0, var = 0, reliable = 0, uncertain = 0;
    for (std::uint64_t seed = k.first_seed; seed < k.first_seed + 20; ++seed) {
      s.seed = seed;
      const ChannelField field(s, grid);
      for (Cell c = 0; c < grid.size(); ++c) {
        const double mean = field.path_loss_db()[c] + field.shadowing_db()[c];
        const double p = q_function((th - mean) / w);
        n += 1, kept += link.kept(field.power_db(c)), expected += p, var += p * (1 - p);
        reliable += p >= 0.9, uncertain += p > 0.1 && p < 0.9;
      }
    }
    EXPECT_NEAR(kept, expected, 4 * std::sqrt(var)) << k.file;
    std::printf("%s: connected %.4f, P >= 0.9 %.4f, 0.1 < P < 0.9 %.4f (expected connected %.4f)\n", k.file, kept / n,
                reliable / n, uncertain / n, expected / n);
    EXPECT_NEAR(kept / n, k.connected, 5e-4) << k.file;
    EXPECT_NEAR(reliable / n, k.reliable, 5e-4) << k.file;
    EXPECT_NEAR(uncertain / n, k.uncertain, 5e-4) << k.file;
  }
}

TEST(ChannelField, ComponentsAreTheConfiguredModels) {
  Scenario s;
  s.seed = 42;
  const Grid grid(s.workspace);
  const ChannelField field(s, grid);
  // Shadowing is generate_shadowing with the scenario seed, bit for bit.
  const auto sh = generate_shadowing(grid, s.channel.xi_db, s.channel.beta_m, s.seed);
  EXPECT_EQ(std::memcmp(sh.data(), field.shadowing_db().data(), sh.size() * sizeof(double)), 0);
  // Path loss: K - 10 n log10(max(d, min_distance)) for every cell.
  for (Cell c = 0; c < grid.size(); ++c) {
    const auto q = grid.centre(c);
    const double d = std::max(std::hypot(q[0] - 15.0, q[1] - 15.0), 0.1);
    EXPECT_NEAR(field.path_loss_db()[c], -40.0 - 20.0 * std::log10(d), 1e-12) << c;
  }
  // omega = 0, xi = 0: only the path loss remains.
  s.channel.omega_db = 0.0;
  s.channel.xi_db = 0.0;
  const ChannelField flat(s, grid);
  for (Cell c = 0; c < grid.size(); ++c) {
    EXPECT_EQ(flat.multipath_db()[c], 0.0);
    EXPECT_EQ(flat.shadowing_db()[c], 0.0);
    EXPECT_EQ(flat.power_db(c), flat.path_loss_db()[c]);
  }
}

TEST(PathLoss, TableWithTheDistanceFloor) {
  // Base station at the centre of cell (30, 30) = (15.25, 15.25) m.
  // K = -40 dB, n = 2: trend = -40 - 20 log10(max(d, d_min)).
  Scenario s;
  s.base_station.position_m = {15.25, 15.25};
  s.channel.xi_db = 0.0, s.channel.omega_db = 0.0;
  const Grid grid(s.workspace);
  struct V {
    int ix, iy;
    double d_min, want_db;
  };
  const V table[] = {
      {30, 30, 0.1, -20.0},                     // d = 0 -> 0.1: -40 - 20 (-1) = -20
      {30, 30, 1.0, -40.0},                     // d = 0 -> 1: -40 - 0
      {31, 30, 1.0, -40.0},                     // d = 0.5 -> 1 (floored)
      {31, 30, 0.1, -40.0 + 20 * std::log10(2.0)},  // d = 0.5: -40 + 6.0206 = -33.9794
      {34, 30, 0.1, -40.0 - 20 * std::log10(2.0)},  // d = 2: -46.0206
      {50, 30, 0.1, -60.0},                     // d = 10: -40 - 20
      {0, 0, 0.1, -40.0 - 20 * std::log10(15.0 * std::sqrt(2.0))},  // d = 21.2132: -66.5321
  };
  for (const auto& v : table) {
    s.channel.min_distance_m = v.d_min;
    const ChannelField field(s, grid);
    EXPECT_NEAR(field.path_loss_db()[grid.index(v.ix, v.iy)], v.want_db, 1e-12) << v.ix << "," << v.iy << " " << v.d_min;
    const PathLoss pl{s.base_station.position_m, v.d_min};
    EXPECT_NEAR(pl.trend_db(grid.centre(grid.index(v.ix, v.iy)), -40.0, 2.0), v.want_db, 1e-12);
  }
  const PathLoss pl{{15.25, 15.25}, 0.1};
  EXPECT_DOUBLE_EQ(pl.distance_m({18.25, 19.25}), 5.0);  // 3-4-5
  EXPECT_DOUBLE_EQ(pl.log_term({18.25, 19.25}), -10.0 * std::log10(5.0));
  EXPECT_DOUBLE_EQ(pl.distance_m({15.25, 15.25}), 0.1);
}

// ---------------------------------------------------------------------------
// LinkModel (eq. 2: kept iff SNR > SNR_TH, strictly)

TEST(LinkModel, KeptStrictlyAboveTheThreshold) {
  ChannelConfig c;  // sigma_th^2 = -80 dB, SNR_TH = 22 dB
  const LinkModel link(c);
  // P_TH = 10 log10(sigma^2 SNR_TH) = -80 + 22 = -58 dB.
  EXPECT_EQ(link.power_threshold_db(), -58.0);
  struct V {
    double power_db;
    bool kept;
  };
  const V table[] = {
      {-58.0, false},                              // SNR = 22 dB exactly: not > SNR_TH
      {std::nextafter(-58.0, 0.0), true},          // one ulp above: -58 + 7e-15 - (-80) > 22
      {std::nextafter(-58.0, -100.0), false},
      {-57.99, true},
      {-58.01, false},
      {-20.0, true},
      {-200.0, false},
  };
  for (const auto& v : table) EXPECT_EQ(link.kept(v.power_db), v.kept) << v.power_db;
  EXPECT_DOUBLE_EQ(link.noise_variance(), 1e-8);
  EXPECT_DOUBLE_EQ(link.noise_std(), 1e-4);
  EXPECT_DOUBLE_EQ(LinkModel::amplitude(-40.0), 1e-2);  // sqrt(1e-4)
  EXPECT_DOUBLE_EQ(LinkModel::amplitude(-58.0), std::pow(10.0, -2.9));
  // SNR of a kept packet from the amplitude: h^2 / sigma^2 > 10^2.2 = 158.5.
  const double h = LinkModel::amplitude(-57.9);
  EXPECT_GT(h * h / link.noise_variance(), std::pow(10.0, 2.2));

  // Other thresholds: kept(P) agrees with P > power_threshold_db() away from
  // the rounding of the sum (here: +-1e-9 dB around it).
  for (double noise : {-80.0, -93.7, -61.3})
    for (double thr : {22.0, 10.5, 3.3, 0.0}) {
      ChannelConfig cc;
      cc.noise_db = noise, cc.snr_threshold_db = thr;
      const LinkModel l(cc);
      EXPECT_TRUE(l.kept(l.power_threshold_db() + 1e-9)) << noise << " " << thr;
      EXPECT_FALSE(l.kept(l.power_threshold_db() - 1e-9)) << noise << " " << thr;
    }
}

// ---------------------------------------------------------------------------
// survey_cells

TEST(SurveyCells, CountDistinctDeterministic) {
  const Grid grid(60, 60, 0.5);  // 3600 cells
  struct V {
    double fraction;
    std::size_t count;
  };
  const V table[] = {
      {0.01, 36},        // the paper's 1 %
      {0.015, 54},
      {0.0125, 45},      // 45.0
      {12.5 / 3600, 13},  // round(12.5) = 13 (half away from zero)
      {0.0, 0},
      {0.5, 1800},       // last case of rejection sampling (k * 2 <= n)
      {0.6, 2160},       // shuffle branch
      {1.0, 3600},       // every cell
  };
  for (const auto& v : table) {
    const auto a = survey_cells(grid, v.fraction, 9);
    EXPECT_EQ(a.size(), v.count) << v.fraction;
    std::set<Cell> distinct(a.begin(), a.end());
    EXPECT_EQ(distinct.size(), a.size()) << v.fraction;
    for (Cell c : a) EXPECT_TRUE(grid.valid(c));
    EXPECT_EQ(survey_cells(grid, v.fraction, 9), a) << "deterministic";
    if (v.count > 10 && v.count < 3600) {
      EXPECT_NE(survey_cells(grid, v.fraction, 10), a) << "seed dependent";
    }
  }
  // Spread: the 1 % survey is not clustered; with 36 uniform cells each
  // quadrant gets 9 on average (binomial sd 2.6): between 1 and 20.
  const auto a = survey_cells(grid, 0.01, 9);
  int quad[4] = {0, 0, 0, 0};
  for (Cell c : a) ++quad[(grid.ix(c) >= 30) + 2 * (grid.iy(c) >= 30)];
  for (int q : quad) {
    EXPECT_GE(q, 1);
    EXPECT_LE(q, 20);
  }
}

}  // namespace
}  // namespace cas
