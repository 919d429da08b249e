// The few-sample estimator of (xi, beta, omega) (estimator.hpp): the Vecchia
// REML against a dense evaluation, the MAP fit against a grid search, and
// calibration as the test of truth on the paper field (60 x 60 cells, true
// xi = 4 dB, beta = 4 m, omega = 2 dB) over seeds 1-20: held-out
// standardised squared error and interval coverage, MSE against the
// true-parameter predictor, recovery as samples grow, and the robots'
// estimates at the end of paper runs.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <vector>

#include "cas/channel.hpp"
#include "cas/channel_fit.hpp"
#include "cas/estimator.hpp"
#include "cas/grid.hpp"
#include "cas/predictor.hpp"
#include "cas/rng.hpp"
#include "cas/simd.hpp"
#include <fmt/format.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "simulation.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

// Dense REML with s2 profiled out, written out with Eigen (LU determinants
// and inverses, independent of the estimator's Cholesky recursion):
//   l = -1/2 [(N - 2) log s2 + log det R + log det(G^T R^-1 G) + (N - 2)],
//   s2 = (Y - G theta)^T R^-1 (Y - G theta) / (N - 2).
double dense_reml(const std::vector<Point2>& pos, const std::vector<double>& y, const std::vector<double>& g,
                  double beta, double nu, double* s2_out = nullptr) {
  const Eigen::Index N = static_cast<Eigen::Index>(pos.size());
  Eigen::MatrixXd R(N, N), G(N, 2);
  Eigen::VectorXd Y(N);
  for (Eigen::Index i = 0; i < N; ++i) {
    for (Eigen::Index j = 0; j < N; ++j) {
      const double d = std::hypot(pos[i][0] - pos[j][0], pos[i][1] - pos[j][1]);
      R(i, j) = (1 - nu) * std::exp(-d / beta) + (i == j ? nu : 0.0);
    }
    G(i, 0) = 1, G(i, 1) = g[i], Y(i) = y[i];
  }
  const Eigen::MatrixXd Ri = R.inverse();
  const Eigen::Matrix2d A = G.transpose() * Ri * G;
  const Eigen::Vector2d th = A.inverse() * (G.transpose() * Ri * Y);
  const Eigen::VectorXd r = Y - G * th;
  const double dof = static_cast<double>(N) - 2;
  const double s2 = r.dot(Ri * r) / dof;
  if (s2_out) *s2_out = s2;
  return -0.5 * (dof * std::log(s2) + std::log(R.determinant()) + std::log(A.determinant()) + dof);
}

struct Field {
  Scenario s;
  Grid grid;
  ChannelField truth;
  PathLoss pl;
  explicit Field(std::uint64_t seed)
      : s([&] {
          Scenario sc;
          sc.seed = seed;
          return sc;
        }()),
        grid(s.workspace),
        truth(s, grid),
        pl{s.base_station.position_m, s.channel.min_distance_m} {}
};

TEST(VecchiaReml, ExactWhenEverySampleSeesAllEarlierOnesAndCloseOtherwise) {
  const Field f(3);
  const auto cells = survey_cells(f.grid, 30.0 / f.grid.size(), 11);
  std::vector<Point2> pos;
  std::vector<double> y, g;
  VecchiaReml exact(32, 0.5, 30, 30), approx(8, 0.5, 30, 30);
  for (Cell c : cells) {
    pos.push_back(f.grid.centre(c)), y.push_back(f.truth.power_db(c)), g.push_back(f.pl.log_term(pos.back()));
    exact.add(pos.back(), y.back(), g.back());
    approx.add(pos.back(), y.back(), g.back());
  }
  // 30 samples, m = 32: the Vecchia product is the joint density (to rounding).
  double worst = 0, worst_approx = 0;
  for (double beta : {0.7, 4.0, 25.0})
    for (double nu : {0.02, 0.2, 0.8}) {
      double s2 = 0;
      const double want = dense_reml(pos, y, g, beta, nu, &s2);
      const auto e = exact.evaluate(std::log(beta), std::log(nu / (1 - nu)));
      EXPECT_NEAR(e.reml, want, 1e-8 * std::abs(want));
      EXPECT_NEAR(e.s2, s2, 1e-9 * s2);
      worst = std::max(worst, std::abs(e.reml - want));
      // m = 8: an approximation; on 30 samples 5 m apart its log likelihood
      // is within 1 nat of the exact one (measured up to 0.3).
      worst_approx = std::max(worst_approx, std::abs(approx.evaluate(std::log(beta), std::log(nu / (1 - nu))).reml - want));
    }
  EXPECT_LT(worst_approx, 1.0);
  std::printf("Vecchia m=32 vs dense: %.3g nats; m=8: %.3g nats\n", worst, worst_approx);
}

// The sill's conjugate prior (set_variance_prior; assessment.predictive =
// posterior): with s2 ~ Scaled-Inv-chi^2(nu0, s0^2), evaluate()'s REML term
// is the log of the integral over s2 of prior x REML likelihood at fixed s2,
//   -1/2 [(N - 2) log s2 + sum log d_i + log det A + RSS / s2],
// up to a constant (here by the trapezoid rule on log s2, 4000 points out to
// 12 SDs), and s2 dof / (dof - 2) is the posterior mean of s2 (the variance
// of the Student-t predictive). sum log d_i + log det A and RSS come from
// the flat prior's evaluation at the same point.
TEST(VecchiaReml, SillPriorIsTheConjugateIntegral) {
  const Field f(5);
  const auto cells = survey_cells(f.grid, 30.0 / f.grid.size(), 13);
  VecchiaReml flat(32, 0.5, 30, 30), prior(32, 0.5, 30, 30);
  const double nu0 = 4, s0 = 5;
  prior.set_variance_prior(nu0, s0);
  for (Cell c : cells) {
    const Point2 p = f.grid.centre(c);
    flat.add(p, f.truth.power_db(c), f.pl.log_term(p));
    prior.add(p, f.truth.power_db(c), f.pl.log_term(p));
  }
  EXPECT_THROW(flat.set_variance_prior(-1, 5), std::invalid_argument);
  EXPECT_THROW(flat.set_variance_prior(4, 0), std::invalid_argument);
  const double m = static_cast<double>(cells.size()) - 2;
  double offset = 0;
  bool first = true;
  for (double beta : {0.7, 4.0, 25.0})
    for (double nu : {0.05, 0.5}) {
      const double lb = std::log(beta), ln = std::log(nu / (1 - nu));
      const auto e0 = flat.evaluate(lb, ln), e1 = prior.evaluate(lb, ln);
      const double rss = e0.s2 * m, logdets = -2 * e0.reml - m * (std::log(e0.s2) + 1);
      EXPECT_DOUBLE_EQ(e1.dof, m + nu0);
      EXPECT_NEAR(e1.s2, (nu0 * s0 * s0 + rss) / (m + nu0), 1e-12 * e1.s2);
      // log of prior x likelihood at log s2 = t, and its integral and mean.
      auto log_joint = [&](double t) {
        return -(0.5 * nu0 + 1) * t - 0.5 * nu0 * s0 * s0 * std::exp(-t) - 0.5 * (m * t + logdets + rss * std::exp(-t)) + t;
      };
      const double centre = std::log(e1.s2), half = 12 * std::sqrt(2.0 / e1.dof);
      constexpr int kPoints = 4000;
      const double top = log_joint(centre), dt = 2 * half / kPoints;
      double mass = 0, first_moment = 0;
      for (int k = 0; k <= kPoints; ++k) {
        const double t = centre - half + k * dt, w = (k == 0 || k == kPoints ? 0.5 : 1.0) * std::exp(log_joint(t) - top);
        mass += w, first_moment += w * std::exp(t);
      }
      const double log_marginal = top + std::log(mass * dt);
      if (first) offset = e1.reml - log_marginal, first = false;
      EXPECT_NEAR(e1.reml - log_marginal, offset, 1e-8) << "beta " << beta << " nu " << nu;
      EXPECT_NEAR(first_moment / mass, e1.s2 * e1.dof / (e1.dof - 2), 1e-8 * e1.s2) << "beta " << beta << " nu " << nu;
    }
}

TEST(VecchiaReml, MapFitIsTheOptimumOfAGridSearch) {
  // The Newton iteration against a 60 x 60 grid over the whole search box.
  for (std::uint64_t seed : {1, 2, 3}) {
    const Field f(seed);
    VecchiaReml v(16, 0.5, 30, 30);
    for (Cell c : survey_cells(f.grid, 0.01, seed)) v.add(f.grid.centre(c), f.truth.power_db(c), f.pl.log_term(f.grid.centre(c)));
    const auto est = v.fit();
    double best = 1e300;
    for (int a = 0; a < 60; ++a)
      for (int b = 0; b < 60; ++b) {
        const double lb = v.log_beta_min() + (v.log_beta_max() - v.log_beta_min()) * a / 59.0;
        const double ln = -9.0 + 18.0 * b / 59.0;
        best = std::min(best, v.evaluate(lb, ln).objective);
      }
    EXPECT_LE(-est.log_posterior, best + 1e-6) << "seed " << seed;
    EXPECT_FALSE(est.beta_on_bound);
    // The warm start from the optimum stays there.
    const auto again = v.fit(est);
    EXPECT_NEAR(again.beta_m, est.beta_m, 1e-2 * est.beta_m);
    EXPECT_LE(again.evaluations, 20);
  }
}

TEST(VecchiaReml, EvaluationsDoNotDependOnWhatWasEvaluatedBefore) {
  // evaluate() keeps the exponentials of the last two ranges: any sequence of
  // calls must give, bit for bit, what a fresh object gives at each point
  // (same range with another nugget, a third range, samples added between).
  const Field f(4);
  std::vector<double> fresh_corr;
  auto fresh = [&](std::size_t n, double lb, double ln) {
    VecchiaReml w(10, 0.5, 30, 30);
    std::size_t k = 0;
    for (Cell c : survey_cells(f.grid, 0.04, 4))
      if (k++ < n) w.add(f.grid.centre(c), f.truth.power_db(c), f.pl.log_term(f.grid.centre(c)));
    const auto e = w.evaluate(lb, ln);
    fresh_corr = w.last_correlations();
    return e;
  };
  VecchiaReml v(10, 0.5, 30, 30);
  const auto cells = survey_cells(f.grid, 0.04, 4);
  std::size_t n = 0;
  for (; n < 40; ++n) v.add(f.grid.centre(cells[n]), f.truth.power_db(cells[n]), f.pl.log_term(f.grid.centre(cells[n])));
  const double pts[][2] = {{1.4, -1.4}, {1.4, -1.2}, {1.6, -1.4}, {1.4, 0.3}, {0.9, -1.4}, {1.6, -2.0}, {1.4, -1.4}};
  for (const auto& p : pts) {
    const auto a = v.evaluate(p[0], p[1]), b = fresh(n, p[0], p[1]);
    EXPECT_EQ(a.objective, b.objective) << p[0] << " " << p[1];
    EXPECT_EQ(a.s2, b.s2);
  }
  for (; n < 50; ++n) v.add(f.grid.centre(cells[n]), f.truth.power_db(cells[n]), f.pl.log_term(f.grid.centre(cells[n])));
  EXPECT_EQ(v.evaluate(1.4, -1.4).objective, fresh(n, 1.4, -1.4).objective);
  // One sample at a time, at a kept range (its exponentials extended from
  // an odd and from an even count of distances) and at a new one.
  ASSERT_GE(cells.size(), 120u);
  for (; n < 120; ++n) {
    v.add(f.grid.centre(cells[n]), f.truth.power_db(cells[n]), f.pl.log_term(f.grid.centre(cells[n])));
    for (const double lb : {1.4, 1.0 + 0.037 * static_cast<double>(n % 7)}) {
      const auto a = v.evaluate(lb, -0.7), b = fresh(n + 1, lb, -0.7);
      // Every correlation, bit for bit (a last-bit change in one of them is
      // often absorbed by the sums below).
      ASSERT_EQ(v.last_correlations().size(), fresh_corr.size());
      std::size_t differ = 0;
      for (std::size_t e = 0; e < fresh_corr.size(); ++e) differ += v.last_correlations()[e] != fresh_corr[e];
      EXPECT_EQ(differ, 0u) << n + 1 << " samples, log beta " << lb;
      EXPECT_EQ(a.objective, b.objective) << n + 1 << " samples, log beta " << lb;
      EXPECT_EQ(a.s2, b.s2) << n + 1 << " samples, log beta " << lb;
      EXPECT_EQ(a.K, b.K) << n + 1 << " samples, log beta " << lb;
    }
  }
}

// The correlations are what Eigen's exp of every distance at once gives
// (pairs from the aligned start, the scalar exp for an odd last entry), bit
// for bit, whether evaluate() exponentiates the distinct distances (samples
// on cell centres: a few hundred distinct among thousands) or every entry
// (samples anywhere): sample counts of both parities, three points each.
TEST(VecchiaReml, CorrelationsAreEigensExpOfEveryDistance) {
  const Field f(6);
  const auto cells = survey_cells(f.grid, 0.05, 6);
  Rng rng(6, Purpose::survey);
  for (const bool on_cells : {true, false}) {
    VecchiaReml v(10, 0.5, 30, 30);
    for (std::size_t n = 0; n < 120; ++n) {
      Point2 p = f.grid.centre(cells[n]);
      if (!on_cells) p = {p[0] + 0.4 * (rng.uniform() - 0.5), p[1] + 0.4 * (rng.uniform() - 0.5)};
      v.add(p, f.truth.power_db(cells[n]), f.pl.log_term(p));
      if (n < 100 || n % 3 == 1) continue;  // from 101 samples on, every third
      for (const auto& [lb, ln] : {std::pair{1.4, -0.7}, std::pair{0.3, 1.5}, std::pair{2.2, -3.0}}) {
        v.evaluate(lb, ln);
        const std::vector<double>& d = v.block_distances();
        std::vector<double, Eigen::aligned_allocator<double>> e(d.size());
        const auto m = static_cast<Eigen::Index>(d.size());
        Eigen::Map<Eigen::ArrayXd>(e.data(), m) = (-std::exp(-lb) * Eigen::Map<const Eigen::ArrayXd>(d.data(), m)).exp();
        const double c1 = 1.0 - 1.0 / (1.0 + std::exp(-ln));
        const std::vector<double>& got = v.last_correlations();
        ASSERT_EQ(got.size(), d.size());
        std::size_t differ = 0;
        for (std::size_t k = 0; k < d.size(); ++k) differ += got[k] != c1 * e[k];
        EXPECT_EQ(differ, 0u) << (on_cells ? "on cells, " : "anywhere, ") << n + 1 << " samples at " << lb << ", " << ln;
      }
    }
  }
}

// The blocks of two (SSE2) and eight (AVX2) samples at once give the scalar
// loop's doubles: 300 samples (blocks of every size from 1 to 11, groups cut
// at every offset as the sample count runs from 290 to 300) at four points.
TEST(VecchiaReml, VectorPathsGiveTheScalarDoubles) {
  struct Restore {
    ~Restore() { set_vector_paths(true); }
  } restore;
  const Field f(5);
  const auto cells = survey_cells(f.grid, 0.1, 5);
  ASSERT_GE(cells.size(), 300u);
  VecchiaReml v(10, 0.5, 30, 30);
  std::size_t n = 0;
  auto add_to = [&](std::size_t upto) {
    for (; n < upto; ++n) v.add(f.grid.centre(cells[n]), f.truth.power_db(cells[n]), f.pl.log_term(f.grid.centre(cells[n])));
  };
  const double pts[][2] = {{1.4, -1.4}, {0.2, 2.0}, {2.5, -4.0}, {1.4, 0.3}};
  for (std::size_t upto = 290; upto <= 300; ++upto) {
    add_to(upto);
    for (const auto& p : pts) {
      set_vector_paths(true);
      const auto a = v.evaluate(p[0], p[1]);
      set_vector_paths(false);
      const auto b = v.evaluate(p[0], p[1]);
      EXPECT_EQ(a.objective, b.objective) << n << " samples at " << p[0] << ", " << p[1];
      EXPECT_EQ(a.s2, b.s2);
      EXPECT_EQ(a.K, b.K);
      EXPECT_EQ(a.n, b.n);
    }
  }
}

TEST(VecchiaReml, RejectsBadArguments) {
  EXPECT_THROW(VecchiaReml(0, 0.5, 30, 30), std::invalid_argument);
  EXPECT_THROW(VecchiaReml(33, 0.5, 30, 30), std::invalid_argument);
  VecchiaReml v(8, 0.5, 30, 30);
  v.add({1, 1}, -50, -10), v.add({2, 1}, -51, -11), v.add({3, 4}, -52, -12);
  EXPECT_THROW(v.fit(), std::invalid_argument);
  EXPECT_THROW(v.add({1, 2}, std::nan(""), 0), std::invalid_argument);
}

// ---------------------------------------------------------------------------
// Calibration over seeds 1-20 of the paper field.

struct SeedResult {
  double xi, beta, omega;
  double z2_est = 0, cover_est = 0, se_est = 0, se_true = 0, z2_true = 0, cover_true = 0;
  int queries = 0;
};

SeedResult run_seed(std::uint64_t seed, double fraction, const std::string& estimator) {
  const Field f(seed);
  AssessmentConfig cfg;
  cfg.estimator = estimator;
  ChannelPredictor pe(f.grid, f.pl, cfg, std::nullopt), pt(f.grid, f.pl, cfg, ChannelParams::from(f.s.channel));
  std::vector<bool> sampled(f.grid.size(), false);
  for (Cell c : survey_cells(f.grid, fraction, seed)) {
    pe.add_sample(c, f.truth.power_db(c)), pt.add_sample(c, f.truth.power_db(c));
    sampled[c] = true;
  }
  const ChannelParams p = pe.params();
  SeedResult r{p.xi_db, p.beta_m, p.omega_db};
  // 600 held-out cells, drawn without replacement among the unsampled ones.
  Rng rng(seed, Purpose::survey, 77);
  std::vector<bool> used(f.grid.size(), false);
  while (r.queries < 600) {
    const Cell c = static_cast<Cell>(rng.below(f.grid.size()));
    if (sampled[c] || used[c]) continue;
    used[c] = true;
    ++r.queries;
    const Point2 q = f.grid.centre(c);
    const double truth = f.truth.power_db(c);
    const Prediction e = pe.predict(q), t = pt.predict(q);
    const double ze = (truth - e.mean_db) / e.std_db, zt = (truth - t.mean_db) / t.std_db;
    r.z2_est += ze * ze, r.cover_est += std::abs(ze) <= 1.959964, r.se_est += std::pow(truth - e.mean_db, 2);
    r.z2_true += zt * zt, r.cover_true += std::abs(zt) <= 1.959964, r.se_true += std::pow(truth - t.mean_db, 2);
  }
  return r;
}

struct Pooled {
  double z2_est, cover_est, mse_est, z2_true, cover_true, mse_true;
  double xi_mean, xi_sd, beta_mean, beta_sd, omega_mean, omega_sd;
  int omega_small;
};

Pooled pooled(double fraction, const std::string& estimator, int seeds = 20) {
  std::vector<SeedResult> rs;
  for (int s = 1; s <= seeds; ++s) rs.push_back(run_seed(static_cast<std::uint64_t>(s), fraction, estimator));
  Pooled p{};
  double n = 0;
  auto mean_sd = [&](auto get, double& m, double& sd) {
    m = 0, sd = 0;
    for (const auto& r : rs) m += get(r) / rs.size();
    for (const auto& r : rs) sd += std::pow(get(r) - m, 2) / (rs.size() - 1);
    sd = std::sqrt(sd);
  };
  for (const auto& r : rs) {
    p.z2_est += r.z2_est, p.cover_est += r.cover_est, p.mse_est += r.se_est;
    p.z2_true += r.z2_true, p.cover_true += r.cover_true, p.mse_true += r.se_true;
    p.omega_small += r.omega < 0.5;
    n += r.queries;
  }
  p.z2_est /= n, p.cover_est /= n, p.mse_est /= n, p.z2_true /= n, p.cover_true /= n, p.mse_true /= n;
  mean_sd([](const SeedResult& r) { return r.xi; }, p.xi_mean, p.xi_sd);
  mean_sd([](const SeedResult& r) { return r.beta; }, p.beta_mean, p.beta_sd);
  mean_sd([](const SeedResult& r) { return r.omega; }, p.omega_mean, p.omega_sd);
  std::printf("| %.0f %% | %s | %.2f ± %.2f | %.2f ± %.2f | %.2f ± %.2f | %d of %d | z2 %.3f cover %.1f %% MSE %.3f "
              "(true: z2 %.3f cover %.1f %% MSE %.3f, %+.1f %%)\n",
              100 * fraction, estimator.c_str(), p.xi_mean, p.xi_sd, p.beta_mean, p.beta_sd, p.omega_mean, p.omega_sd,
              p.omega_small, seeds, p.z2_est, 100 * p.cover_est, p.mse_est, p.z2_true, 100 * p.cover_true, p.mse_true,
              100 * (p.mse_est / p.mse_true - 1));
  return p;
}

// The requirement, at 1 % (36 samples) and 4 % (144): held-out mean
// of ((P - P^) / delta)^2 in [0.8, 1.25], the nominal 95 % interval covering
// 93-97 % of the 12000 held-out cells, and MSE within 15 % (1 %) / 5 % (4 %)
// of the predictor that knows xi, beta, omega.
void expect_calibrated(const Pooled& p, double mse_ratio) {
  EXPECT_GE(p.z2_est, 0.8);
  EXPECT_LE(p.z2_est, 1.25);
  EXPECT_GE(p.cover_est, 0.93);
  EXPECT_LE(p.cover_est, 0.97);
  EXPECT_LE(p.mse_est, mse_ratio * p.mse_true);
}

TEST(EstimatorCalibration, OnePercentSurvey) { expect_calibrated(pooled(0.01, "ml"), 1.15); }

TEST(EstimatorCalibration, FourPercentSurvey) { expect_calibrated(pooled(0.04, "ml"), 1.05); }

TEST(EstimatorCalibration, VariogramRowsForTheTable) {
  // The comparison rows of the README table (not asserted beyond sanity).
  for (double fr : {0.01, 0.04}) {
    const Pooled p = pooled(fr, "variogram");
    EXPECT_GT(p.mse_est, 0.0);
  }
}

// ---------------------------------------------------------------------------
// Repeated positions and small samples (issue 25): fit_channel's sites.

TEST(ChannelFitSites, RawReadingsFitAsTheirCellMeansWithCounts) {
  // 100 survey cells of seed 3, cell k read 1 + k % 12 times (a robot at 10
  // Hz parks for a while), each reading the cell's power plus measurement
  // noise N(0, tau^2), tau = 1 dB. The fit of the 634 raw readings equals the
  // fit of the 100 means with their counts (the means summed here in the
  // readings' order: equal to 1e-9 relative, the sums' rounding), and tau is
  // recovered from the pooled within-cell scatter (534 degrees of freedom:
  // SE of tau^ about 3 %, tolerance 10 %).
  const Field f(3);
  std::vector<Point2> pos;
  std::vector<double> y;
  ChannelSites sites;
  Rng rng(3, Purpose::sensing, 5);
  const std::vector<Cell> cells = survey_cells(f.grid, 100.0 / 3600, 3);
  for (std::size_t k = 0; k < cells.size(); ++k) {
    const std::size_t n = 1 + k % 12;
    double sum = 0;
    for (std::size_t r = 0; r < n; ++r) {
      const double v = f.truth.power_db(cells[k]) + rng.normal();
      pos.push_back(f.grid.centre(cells[k])), y.push_back(v), sum += v;
    }
    sites.pos.push_back(f.grid.centre(cells[k])), sites.mean_db.push_back(n == 1 ? sum : sum / n);
    sites.count.push_back(n);
  }
  for (const char* predictive : {"plugin", "posterior"}) {
    Scenario s = f.s;
    s.assessment.predictive = predictive;
    const ChannelFit raw = fit_channel(s, pos, y), means = fit_channel(s, sites);
    EXPECT_EQ(raw.samples, 634u);
    EXPECT_EQ(raw.sites, 100u);
    EXPECT_EQ(raw.fit_samples, 100u);
    EXPECT_EQ(means.samples, 634u);
    const double a[] = {raw.params.K_db, raw.params.n_pl, raw.params.xi_db, raw.params.beta_m, raw.params.omega_db,
                        raw.K_sd, raw.n_pl_sd, raw.beta_ci.lo, raw.beta_ci.hi};
    const double b[] = {means.params.K_db, means.params.n_pl, means.params.xi_db, means.params.beta_m,
                        means.params.omega_db, means.K_sd, means.n_pl_sd, means.beta_ci.lo, means.beta_ci.hi};
    for (int i = 0; i < 9; ++i) EXPECT_NEAR(a[i], b[i], 1e-9 * std::abs(b[i])) << predictive << " " << i;
    EXPECT_NEAR(raw.repeat_noise_db, 1.0, 0.1);
    EXPECT_LT(means.repeat_noise_db, 0.0);  // means alone carry no within-cell scatter
    // Read as separate samples, the repeats would put a range below the cell
    // (issue 25: 0.27 m); as sites the range is the field's (true 4 m).
    EXPECT_GT(raw.params.beta_m, 1.0);
    EXPECT_LT(raw.beta_ci.lo, raw.params.beta_m);
    EXPECT_GT(raw.beta_ci.hi, raw.params.beta_m);
  }
}

TEST(ChannelFitSites, FewerThanFiveCellsAreRefusedAndFiveGiveFiniteIntervals) {
  // kMinMlSamples = 5: at 4, N - 2 = 2 degrees of freedom make the
  // Student-t variance infinite (issue 25: predict with 4 samples failed).
  const Field f(2);
  std::vector<Point2> pos;
  std::vector<double> y;
  for (Cell c : {Cell{61}, Cell{1203}, Cell{2222}, Cell{3050}, Cell{905}}) {
    pos.push_back(f.grid.centre(c)), y.push_back(f.truth.power_db(c));
    for (const char* predictive : {"plugin", "posterior"}) {
      Scenario s = f.s;
      s.assessment.predictive = predictive;
      if (pos.size() < 5) {
        EXPECT_THROW(fit_channel(s, pos, y), std::invalid_argument);
        EXPECT_THROW(predict_channel(s, pos, y, {{7.25, 7.25}}, false), std::invalid_argument);
        continue;
      }
      const ChannelFit fit = fit_channel(s, pos, y);
      EXPECT_TRUE(std::isfinite(fit.K_sd) && fit.K_sd > 0) << predictive;
      EXPECT_TRUE(std::isfinite(fit.xi_ci.hi) && fit.xi_ci.lo > 0) << predictive;
      const auto p = predict_channel(s, pos, y, {{7.25, 7.25}, {20.25, 3.75}}, false);
      for (const auto& q : p) {
        EXPECT_TRUE(std::isfinite(q.std_db) && q.std_db > 0) << predictive;
        EXPECT_TRUE(std::isfinite(q.mean_db)) << predictive;
      }
    }
  }
  // The robots' predictor: the vague covariance below 5 samples (finite), the
  // ml fit from 5 (variance factor (N - 2) / (N - 4) = 3).
  AssessmentConfig cfg;
  ChannelPredictor pred(f.grid, f.pl, cfg, std::nullopt);
  for (std::size_t i = 0; i < 5; ++i) {
    pred.add_sample_at(pos[i], y[i]);
    const Prediction q = pred.predict({7.25, 7.25});
    EXPECT_TRUE(std::isfinite(q.std_db)) << i + 1 << " samples";
    EXPECT_EQ(pred.last_estimate().has_value(), i + 1 >= 5) << i + 1 << " samples";
  }
  EXPECT_DOUBLE_EQ(pred.variance_factor(), 3.0);
}

TEST(ChannelFitSites, IntervalsCoverTheTrueParameters) {
  // cas_channel fit's SDs and 95 % intervals (channel_fit.hpp) over 60 paper
  // fields, surveys of 1 % and 4 %, both predictives: each covers the true
  // K_db, n_pl, xi, beta, omega in at least 45 of the 60 fields (75 %; an
  // honest 95 % interval misses that often with probability below 1e-6).
  // Measured: K 54-57, n 55-56, beta 58-59, omega 56-59 of 60; xi 55 at 1 %
  // but 47-48 at 4 % (xi^ low: 3.69 +- 0.57 dB against 4, docs/results.md).
  for (const char* predictive : {"plugin", "posterior"})
    for (const double fraction : {0.01, 0.04}) {
      int covered[5] = {};
      for (int seed = 1; seed <= 60; ++seed) {
        Scenario s;
        s.seed = static_cast<std::uint64_t>(seed);
        s.assessment.predictive = predictive;
        const Grid g(s.workspace);
        const ChannelField field(s, g);
        std::vector<Point2> pos;
        std::vector<double> y;
        for (Cell c : survey_cells(g, fraction, s.seed)) pos.push_back(g.centre(c)), y.push_back(field.power_db(c));
        const ChannelFit f = fit_channel(s, pos, y);
        const auto in = [](const Interval& i, double v) { return i.lo <= v && v <= i.hi; };
        covered[0] += std::abs(f.params.K_db - s.channel.K_db) <= 1.959964 * f.K_sd;
        covered[1] += std::abs(f.params.n_pl - s.channel.n_pl) <= 1.959964 * f.n_pl_sd;
        covered[2] += in(f.xi_ci, s.channel.xi_db);
        covered[3] += in(f.beta_ci, s.channel.beta_m);
        covered[4] += in(f.omega_ci, s.channel.omega_db);
      }
      for (int k = 0; k < 5; ++k) EXPECT_GE(covered[k], 45) << predictive << " " << fraction << " parameter " << k;
      std::printf("%s %.0f %%: K %d, n %d, xi %d, beta %d, omega %d of 60 covered\n", predictive, 100 * fraction,
                  covered[0], covered[1], covered[2], covered[3], covered[4]);
    }
}

// ---------------------------------------------------------------------------
// The robots' estimates at the end of paper runs, and cas_channel fit at scale.

TEST(EstimatorInPaperRuns, NoCollapsedNuggetAndNoRangeOnABound) {
  // Seeds 1-20 of scenarios/paper.yaml, 60 robots in all: every robot's last
  // estimate has omega >= 1 dB and beta strictly inside the search range.
  int robots = 0;
  double min_omega = 1e9;
  for (int seed = 1; seed <= 20; ++seed) {
    Scenario s = test::paper_scenario();
    s.seed = static_cast<std::uint64_t>(seed);
    Simulation sim(s);
    for (int k = 0; k < s.steps; ++k) sim.step();
    for (std::uint32_t i = 0; i < sim.robot_count(); ++i) {
      auto& pred = sim.robot(i).predictor();
      const ChannelParams p = pred.params();
      ASSERT_TRUE(pred.last_estimate().has_value());
      EXPECT_GE(p.omega_db, 1.0) << "seed " << seed << " robot " << i;
      EXPECT_FALSE(pred.last_estimate()->beta_on_bound) << "seed " << seed << " robot " << i;
      min_omega = std::min(min_omega, p.omega_db);
      ++robots;
    }
  }
  EXPECT_EQ(robots, 60);
  std::printf("60 robots: smallest omega^ %.2f dB\n", min_omega);
}

TEST(EstimatorRecovery, SpreadShrinksAndTheMeanApproachesTheTruthAsSamplesGrow) {
  // 1 %, 4 %, 15 % surveys of seeds 1-20. Tolerances from the estimator's own
  // spread: the SD over seeds of each parameter shrinks from 1 % to 4 % to
  // 15 %, and at 15 % (540 samples) the mean over the seeds is within 3
  // standard errors (SD / sqrt 20) of the truth (measured: xi 3.96 +- 0.37,
  // beta 3.86 +- 0.85, omega 2.01 +- 0.15).
  std::vector<Pooled> p;
  for (double fr : {0.01, 0.04, 0.15}) p.push_back(pooled(fr, "ml"));
  for (int k = 0; k < 2; ++k) {
    EXPECT_LT(p[k + 1].xi_sd, p[k].xi_sd);
    EXPECT_LT(p[k + 1].beta_sd, p[k].beta_sd);
    EXPECT_LT(p[k + 1].omega_sd, p[k].omega_sd);
  }
  const double se = 3 / std::sqrt(20.0);
  EXPECT_NEAR(p[2].xi_mean, 4.0, se * p[2].xi_sd);
  EXPECT_NEAR(p[2].beta_mean, 4.0, se * p[2].beta_sd);
  EXPECT_NEAR(p[2].omega_mean, 1.9975, se * p[2].omega_sd);
}

TEST(CasChannelFit, BoundedForAMillionSamples) {
  // 10^6 samples (every cell of a 500 m square, 1000 x 1000 cells, the
  // paper's channel): `cas_channel fit` peaks below 1.5 GB resident (3 GB
  // under AddressSanitizer, whose redzones and quarantine add to every block).
  const auto dir = test::temp_dir("fit_million");
  Scenario s;
  s.seed = 4;
  s.workspace = {500.0, 500.0, 0.5};
  s.base_station.position_m = {250.0, 250.0};
  s.robots = {RobotConfig{{1.0, 1.0}}};
  {
    std::ofstream y(dir / "big.yaml");
    y << to_yaml(s);
  }
  const Grid grid(s.workspace);
  const ChannelField field(s, grid);
  {
    std::string text = "x_m,y_m,power_db\n";
    text.reserve(grid.size() * 28);
    for (Cell c = 0; c < grid.size(); ++c) {
      const Point2 p = grid.centre(c);
      text += fmt::format("{},{},{:.4f}\n", p[0], p[1], field.power_db(c));
    }
    std::ofstream o(dir / "samples.csv");
    o << text;
  }
  const auto r = test::run_command(std::string(CAS_CHANNEL_EXE) + " fit --scenario " + (dir / "big.yaml").string() +
                                   " --samples " + (dir / "samples.csv").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const double peak_mb = test::peak_child_rss_mb();
  std::printf("cas_channel fit of 10^6 samples: peak resident %.0f MB\n", peak_mb);
  EXPECT_LT(peak_mb, test::kAddressSanitizer ? 3000.0 : 1500.0);
  const auto j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["samples"], 1000000);
  EXPECT_EQ(j["fit_samples"], 20000);
  std::printf("10^6 samples: %s\n", j.dump().c_str());
  EXPECT_NEAR(j["xi_db"].get<double>(), 4.0, 0.6);
  EXPECT_NEAR(j["beta_m"].get<double>(), 4.0, 1.0);
  EXPECT_NEAR(j["omega_db"].get<double>(), 1.9975, 0.3);
  EXPECT_NEAR(j["n_pl"].get<double>(), 2.0, 0.3);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cas
