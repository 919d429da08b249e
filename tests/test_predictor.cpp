// Probabilistic channel assessment (Sec. IV-A, DESIGN.md section 5):
// parameter estimation from samples of a known field, the kriging mean and
// variance against a dense Eigen evaluation of the paper's formulas (global
// and neighbourhood modes, incremental and batch), prediction quality on
// held-out cells, calibration of the predicted standard deviation, and
// de-duplication of samples.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <optional>
#include <vector>

#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/grid.hpp"
#include "cas/predictor.hpp"
#include "cas/simd.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

// ---------------------------------------------------------------------------
// Dense reference: the formulas of Sec. IV-A written out with Eigen.
//   U = R + omega^2 I,  R_ij = xi^2 exp(-|q_i - q_j| / beta)
//   Gamma = [1, -10 log10 d_i],  Delta = (Gamma^T U^-1 Gamma)^-1,
//   theta = Delta Gamma^T U^-1 Y (GLS)
//   mean(q) = gamma^T theta + phi^T U^-1 (Y - Gamma theta)
//   var(q)  = xi^2 + omega^2 - phi^T U^-1 phi + r^T Delta r,
//   r = gamma - Gamma^T U^-1 phi.
// U^-1 is formed explicitly by LU (independent of the library's Cholesky).
struct Gls {
  Eigen::Vector2d theta;
  Eigen::Matrix2d Delta;
};

double kernel(const ChannelParams& p, const Point2& a, const Point2& b) {
  return p.xi_db * p.xi_db * std::exp(-std::hypot(a[0] - b[0], a[1] - b[1]) / p.beta_m);
}

Eigen::MatrixXd u_matrix(const std::vector<Point2>& pos, const ChannelParams& p) {
  const Eigen::Index n = static_cast<Eigen::Index>(pos.size());
  Eigen::MatrixXd U(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) U(i, j) = kernel(p, pos[i], pos[j]) + (i == j ? p.omega_db * p.omega_db : 0.0);
  return U;
}

Eigen::MatrixXd gamma_matrix(const std::vector<Point2>& pos, const PathLoss& pl) {
  Eigen::MatrixXd G(static_cast<Eigen::Index>(pos.size()), 2);
  for (std::size_t i = 0; i < pos.size(); ++i) G(i, 0) = 1.0, G(i, 1) = pl.log_term(pos[i]);
  return G;
}

Gls dense_gls(const std::vector<Point2>& pos, const std::vector<double>& y, const PathLoss& pl, const ChannelParams& p) {
  const Eigen::MatrixXd Uinv = u_matrix(pos, p).inverse();
  const Eigen::MatrixXd G = gamma_matrix(pos, pl);
  const Eigen::VectorXd Y = Eigen::Map<const Eigen::VectorXd>(y.data(), static_cast<Eigen::Index>(y.size()));
  Gls g;
  g.Delta = (G.transpose() * Uinv * G).inverse();
  g.theta = g.Delta * (G.transpose() * Uinv * Y);
  return g;
}

Prediction dense_krige(const std::vector<Point2>& pos, const std::vector<double>& y, const PathLoss& pl,
                       const ChannelParams& p, const Gls& g, const Point2& q) {
  const Eigen::Index n = static_cast<Eigen::Index>(pos.size());
  const Eigen::MatrixXd Uinv = u_matrix(pos, p).inverse();
  const Eigen::MatrixXd G = gamma_matrix(pos, pl);
  const Eigen::VectorXd Y = Eigen::Map<const Eigen::VectorXd>(y.data(), n);
  Eigen::VectorXd phi(n);
  for (Eigen::Index i = 0; i < n; ++i) phi(i) = kernel(p, pos[i], q);
  const Eigen::Vector2d gam(1.0, pl.log_term(q));
  const double mean = gam.dot(g.theta) + phi.dot(Uinv * (Y - G * g.theta));
  const Eigen::Vector2d r = gam - G.transpose() * Uinv * phi;
  const double var = p.xi_db * p.xi_db + p.omega_db * p.omega_db - phi.dot(Uinv * phi) + r.dot(g.Delta * r);
  return {mean, std::sqrt(var)};
}

// A known field: the paper's channel on a workspace, and samples of it.
struct Field {
  Scenario s;
  Grid grid;
  ChannelField truth;
  PathLoss pl;
  Field(const Scenario& sc)
      : s(sc), grid(sc.workspace), truth(sc, grid), pl{sc.base_station.position_m, sc.channel.min_distance_m} {}
};

Scenario paper_like(std::uint64_t seed, double size_m = 30.0) {
  Scenario s;
  s.seed = seed;
  s.workspace.width_m = s.workspace.height_m = size_m;
  s.base_station.position_m = {size_m / 2, size_m / 2};
  return s;
}

// ---------------------------------------------------------------------------
// estimate_channel_params

struct Recovery {
  double K, n, xi, beta, omega;
  double sd_K, sd_n;  // exact sampling SD of the OLS trend on this design
};

// Estimates from a survey of `fraction` of the cells, and the exact sampling
// covariance of the OLS trend fit the estimator uses:
//   Cov(theta_OLS) = (G^T G)^-1 G^T Sigma G (G^T G)^-1,
//   Sigma = xi^2 exp(-|q_i - q_j| / beta) + omega^2 I (the true covariance).
// Shadowing is spatially correlated, so the trend of one field is known only
// to this precision whatever the estimator: a few dB in K (the intercept at
// d = 1 m rests on the few samples near the base station).
Recovery estimate_on(const Field& f, double fraction, std::uint64_t survey_seed) {
  std::vector<Point2> pos;
  std::vector<double> y;
  for (Cell c : survey_cells(f.grid, fraction, survey_seed)) pos.push_back(f.grid.centre(c)), y.push_back(f.truth.power_db(c));
  const auto p = estimate_channel_params(pos, y, f.pl, f.grid.cell_m());
  const ChannelParams truth = ChannelParams::from(f.s.channel);
  const Eigen::MatrixXd G = gamma_matrix(pos, f.pl);
  Eigen::MatrixXd SG = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(pos.size()), 2);  // Sigma G
  for (std::size_t i = 0; i < pos.size(); ++i) {
    for (std::size_t j = 0; j < pos.size(); ++j) SG.row(i) += kernel(truth, pos[i], pos[j]) * G.row(j);
    SG.row(i) += truth.omega_db * truth.omega_db * G.row(i);
  }
  const Eigen::Matrix2d A = (G.transpose() * G).inverse();
  const Eigen::Matrix2d C = A * (G.transpose() * SG) * A;
  return {p.K_db, p.n_pl, p.xi_db, p.beta_m, p.omega_db, std::sqrt(C(0, 0)), std::sqrt(C(1, 1))};
}

// The 8 fields of the recovery tests: 100 x 100 cells of 0.5 m (50 m square,
// base station in the middle), the paper's channel (K = -40 dB, n = 2,
// xi = 4 dB, beta = 4 m, omega = 1.9975 dB), 15 % of the cells sampled
// (1500 samples).
const std::vector<Recovery>& recovery_runs() {
  static const std::vector<Recovery> runs = [] {
    std::vector<Recovery> r;
    for (int k = 0; k < 8; ++k) {
      const Field f(paper_like(100 + k, 50.0));
      r.push_back(estimate_on(f, 0.15, 7 + k));
      const auto& e = r.back();
      std::printf("seed %d: K %.3f (sd %.2f) n %.3f (sd %.3f) xi %.3f beta %.3f omega %.3f\n", 100 + k, e.K, e.sd_K,
                  e.n, e.sd_n, e.xi, e.beta, e.omega);
    }
    return r;
  }();
  return runs;
}

TEST(EstimateChannelParams, RecoversTrendAndSillOfAKnownField) {
  // Tolerances (measured worst case over the 8 seeds in brackets):
  //   K and n within 4 exact sampling SDs of the OLS fit (sd_K ~ 3.5 dB,
  //   sd_n ~ 0.27 here) [2.2 SD: K off by 8.0 dB, n by 0.52 at seed 105];
  //   so the brief's "K within 2 dB, n within 0.2" is below the sampling
  //   error of one field and is not asserted;
  //   xi within 25 % per field [21.8 %], its mean over the seeds within 10 % [6.5 %].
  const double xi = 4.0;
  double mean_xi = 0, worst_z = 0, worst_xi = 0;
  for (const auto& e : recovery_runs()) {
    EXPECT_NEAR(e.K, -40.0, 4 * e.sd_K);
    EXPECT_NEAR(e.n, 2.0, 4 * e.sd_n);
    EXPECT_NEAR(e.xi, xi, 0.25 * xi);
    worst_z = std::max({worst_z, std::fabs(e.K + 40.0) / e.sd_K, std::fabs(e.n - 2.0) / e.sd_n});
    worst_xi = std::max(worst_xi, std::fabs(e.xi / xi - 1));
    mean_xi += e.xi / 8;
  }
  EXPECT_NEAR(mean_xi, xi, 0.10 * xi);
  std::printf("trend: worst |error| / sd %.2f; xi: worst %.1f %%, mean %.3f\n", worst_z, 100 * worst_xi, mean_xi);
}

// The nugget (omega) and the range (beta) from 1500 samples of a 50 m field.
// (This test first failed against a variogram of 24 equal bins out to half
// the sample diagonal, which returned omega 0.09 .. 2.92 dB and beta up to
// 9.5 m on these fields. With cell-wide bins out to a sixth of the diagonal,
// Cressie weights and bins of >= 10 pairs it measures omega 1.85 .. 2.01 dB
// and beta 3.0 .. 5.9 m.)
TEST(EstimateChannelParams, RecoversNuggetAndRangeOfAKnownField) {
  for (const auto& e : recovery_runs()) {
    EXPECT_NEAR(e.omega, 1.9975, 0.40 * 1.9975);
    EXPECT_NEAR(e.beta, 4.0, 0.50 * 4.0);
  }
}

TEST(EstimateChannelParams, PaperWorkspace) {
  // The 30 m workspace (60 x 60), 20 % sampled (720 samples), 6 seeds:
  // K and n within 4 exact sampling SDs (sd_K ~ 4 dB, sd_n ~ 0.35). The
  // covariance parameters are only required to be sane (positive, omega at
  // least its floor, beta inside the searched range): on this smaller area
  // the coarse variogram (see the known failure above) sometimes runs off to
  // beta ~ 80 m with xi ~ 8.5 dB (seen on other seeds of this workspace, and
  // once in HeldOutErrorAndCalibration). Measured on seeds 300..305: K off
  // by at most 7.4 dB (1.8 SD), n by 0.68 (1.9 SD); omega 0.08 .. 3.08 dB,
  // beta 2.0 .. 6.9 m, xi 2.5 .. 5.1 dB.
  for (int k = 0; k < 6; ++k) {
    const Field f(paper_like(300 + k));
    const Recovery e = estimate_on(f, 0.20, 40 + k);
    std::printf("30 m seed %d: K %.3f (sd %.2f) n %.3f (sd %.3f) xi %.3f beta %.3f omega %.3f\n", 300 + k, e.K, e.sd_K,
                e.n, e.sd_n, e.xi, e.beta, e.omega);
    EXPECT_NEAR(e.K, -40.0, 4 * e.sd_K);
    EXPECT_NEAR(e.n, 2.0, 4 * e.sd_n);
    EXPECT_GT(e.xi, 0.0);
    EXPECT_GE(e.omega, 0.05);
    EXPECT_GE(e.beta, 0.25 * 0.5);
    EXPECT_LE(e.beta, 4 * 0.5 * std::hypot(30.0, 30.0));
  }
}

TEST(EstimateChannelParams, RejectsTooFewSamples) {
  const PathLoss pl{{15.0, 15.0}, 0.1};
  EXPECT_THROW(estimate_channel_params({{1.0, 1.0}, {2.0, 2.0}}, {-50.0, -55.0}, pl, 0.5), std::invalid_argument);
  EXPECT_THROW(estimate_channel_params({{1.0, 1.0}}, {-50.0, -55.0}, pl, 0.5), std::invalid_argument);
}

// ---------------------------------------------------------------------------
// ChannelPredictor against the dense formulas

struct Samples {
  std::vector<Cell> cells;
  std::vector<Point2> pos;
  std::vector<double> y;
};

Samples draw(const Field& f, std::size_t count, std::uint64_t seed) {
  Samples s;
  s.cells = survey_cells(f.grid, static_cast<double>(count) / f.grid.size(), seed);
  for (Cell c : s.cells) s.pos.push_back(f.grid.centre(c)), s.y.push_back(f.truth.power_db(c));
  return s;
}

// The samples to both predictors; `inc` predicts after each one (so that it
// refits as it goes), `batch` only takes them.
void feed_incremental_and_batch(const Field& f, const Samples& smp, ChannelPredictor& inc, ChannelPredictor& batch) {
  const Point2 probe = f.grid.centre(f.grid.index(10, 10));
  for (std::size_t i = 0; i < smp.cells.size(); ++i) {
    inc.add_sample(smp.cells[i], smp.y[i]);
    (void)inc.predict(probe);
    batch.add_sample(smp.cells[i], smp.y[i]);
  }
}

std::vector<Point2> query_points(const Field& f) {
  // Every cell centre, plus off-grid points: the base station itself (d = 0,
  // floored to min_distance), the corners and an arbitrary point.
  std::vector<Point2> q;
  for (Cell c = 0; c < f.grid.size(); ++c) q.push_back(f.grid.centre(c));
  for (Point2 p : {Point2{15.0, 15.0}, Point2{0.0, 0.0}, Point2{30.0, 30.0}, Point2{12.345, 27.01}}) q.push_back(p);
  return q;
}

TEST(ChannelPredictor, GlobalModeIsTheGlsKrigingFormula) {
  // 25 samples <= neighbourhood (set to 32 here; the default is smaller):
  // every sample is used; true covariance parameters; theta by GLS.
  // Tolerance 1e-9 dB on mean and std at all 3604 query points.
  // Measured: 2.1e-13 (mean), 3.0e-14 (std).
  const Field f(paper_like(5));
  const Samples smp = draw(f, 25, 77);
  ASSERT_EQ(smp.cells.size(), 25u);
  const ChannelParams truth = ChannelParams::from(f.s.channel);
  AssessmentConfig cfg;
  cfg.neighbourhood = 32;
  ChannelPredictor pred(f.grid, f.pl, cfg, truth);
  for (std::size_t i = 0; i < smp.cells.size(); ++i) ASSERT_TRUE(pred.add_sample(smp.cells[i], smp.y[i]));
  const Gls g = dense_gls(smp.pos, smp.y, f.pl, truth);
  const ChannelParams est = pred.params();
  EXPECT_NEAR(est.K_db, g.theta(0), 1e-9);
  EXPECT_NEAR(est.n_pl, g.theta(1), 1e-9);
  EXPECT_EQ(est.xi_db, truth.xi_db);
  EXPECT_EQ(est.beta_m, truth.beta_m);
  EXPECT_EQ(est.omega_db, truth.omega_db);
  const auto D = pred.trend_covariance();
  EXPECT_NEAR(D[0], g.Delta(0, 0), 1e-9 * std::fabs(g.Delta(0, 0)));
  EXPECT_NEAR(D[1], g.Delta(0, 1), 1e-9 * std::fabs(g.Delta(0, 0)));
  EXPECT_NEAR(D[2], g.Delta(1, 0), 1e-9 * std::fabs(g.Delta(0, 0)));
  EXPECT_NEAR(D[3], g.Delta(1, 1), 1e-9 * std::fabs(g.Delta(1, 1)));
  double dm = 0, ds = 0;
  for (const auto& q : query_points(f)) {
    const Prediction got = pred.predict(q);
    const Prediction want = dense_krige(smp.pos, smp.y, f.pl, truth, g, q);
    dm = std::max(dm, std::fabs(got.mean_db - want.mean_db));
    ds = std::max(ds, std::fabs(got.std_db - want.std_db));
  }
  EXPECT_LT(dm, 1e-9);
  EXPECT_LT(ds, 1e-9);
  std::printf("global mode vs dense: max |mean diff| %.3g dB, max |std diff| %.3g dB\n", dm, ds);

  // A 100 x 100 grid: cell pairs more than 64 cells apart leave the
  // predictor's covariance lookup table for the direct formula; both must
  // give the dense result. 30 samples, every 7th cell queried.
  const Field big(paper_like(15, 50.0));
  const Samples bs = draw(big, 30, 90);
  cfg.neighbourhood = 30;
  ChannelPredictor bp(big.grid, big.pl, cfg, truth);
  for (std::size_t i = 0; i < bs.cells.size(); ++i) bp.add_sample(bs.cells[i], bs.y[i]);
  const Gls bg = dense_gls(bs.pos, bs.y, big.pl, truth);
  double bd = 0;
  for (Cell c = 0; c < big.grid.size(); c += 7) {
    const Point2 q = big.grid.centre(c);
    const Prediction got = bp.predict(q), want = dense_krige(bs.pos, bs.y, big.pl, truth, bg, q);
    bd = std::max({bd, std::fabs(got.mean_db - want.mean_db), std::fabs(got.std_db - want.std_db)});
  }
  EXPECT_LT(bd, 1e-9);
  std::printf("global mode vs dense on 100 x 100: max diff %.3g dB\n", bd);
}

TEST(ChannelPredictor, IncrementalUpdatesMatchDenseAndBatch) {
  // Samples added one at a time with predictions in between (each prediction
  // extends the Cholesky factor by the new rows): after every addition from
  // N = 3 on, 40 query cells agree with the dense formula on the first N
  // samples to 1e-9 (measured 6.7e-11, at N = 3 where Delta is large and
  // r^T Delta r cancels against the rest); at the end the predictor equals
  // one that received all
  // 32 samples at once. True parameters; neighbourhood 40 (global mode
  // throughout). Measured: incremental vs batch 1.9e-13.
  const Field f(paper_like(6));
  const Samples smp = draw(f, 32, 78);
  const ChannelParams truth = ChannelParams::from(f.s.channel);
  AssessmentConfig cfg;
  cfg.neighbourhood = 40;
  ChannelPredictor inc(f.grid, f.pl, cfg, truth), batch(f.grid, f.pl, cfg, truth);
  std::vector<Point2> qs;
  for (Cell c = 0; c < f.grid.size(); c += 90) qs.push_back(f.grid.centre(c));
  double worst = 0;
  for (std::size_t n = 1; n <= smp.cells.size(); ++n) {
    inc.add_sample(smp.cells[n - 1], smp.y[n - 1]);
    if (n < 3) {
      (void)inc.predict(qs[0]);
      continue;
    }
    const std::vector<Point2> pos(smp.pos.begin(), smp.pos.begin() + n);
    const std::vector<double> y(smp.y.begin(), smp.y.begin() + n);
    const Gls g = dense_gls(pos, y, f.pl, truth);
    for (const auto& q : qs) {
      const Prediction got = inc.predict(q), want = dense_krige(pos, y, f.pl, truth, g, q);
      worst = std::max({worst, std::fabs(got.mean_db - want.mean_db), std::fabs(got.std_db - want.std_db)});
    }
  }
  EXPECT_LT(worst, 1e-9);
  for (std::size_t i = 0; i < smp.cells.size(); ++i) batch.add_sample(smp.cells[i], smp.y[i]);
  double diff = 0;
  for (const auto& q : qs) {
    const Prediction a = inc.predict(q), b = batch.predict(q);
    diff = std::max({diff, std::fabs(a.mean_db - b.mean_db), std::fabs(a.std_db - b.std_db)});
  }
  EXPECT_LT(diff, 1e-12);
  std::printf("incremental vs dense: max diff %.3g; incremental vs batch: max diff %.3g\n", worst, diff);
}

TEST(ChannelPredictor, IncrementalMatchesBatchAtARefitWithEstimatedParameters) {
  // With estimated parameters the variogram is refitted when the sample count
  // has grown by a quarter since the last fit (4 N >= 5 N_fit, header), so a
  // predictor fed one sample per prediction refits at N = 1, 2, 3, 4, 5, 7, 9,
  // 12, 15, 19, 24, 30. At N = 30 it has refitted on exactly the samples a
  // batch predictor fits on, and rebuilt its factor: the two must agree
  // (parameters and predictions to 1e-12). (Between refits the estimated
  // parameters depend on when the samples arrived.)
  // Default neighbourhood: the predictions beyond it are in local mode.
  // (The variogram estimator; the ml one is warm-started, see the next test.)
  const Field f(paper_like(7));
  const Samples smp = draw(f, 30, 79);
  AssessmentConfig cfg;
  cfg.estimator = "variogram";
  ChannelPredictor inc(f.grid, f.pl, cfg, std::nullopt), batch(f.grid, f.pl, cfg, std::nullopt);
  feed_incremental_and_batch(f, smp, inc, batch);
  const ChannelParams a = inc.params(), b = batch.params();
  EXPECT_NEAR(a.K_db, b.K_db, 1e-12);
  EXPECT_NEAR(a.n_pl, b.n_pl, 1e-12);
  EXPECT_EQ(a.xi_db, b.xi_db);
  EXPECT_EQ(a.beta_m, b.beta_m);
  EXPECT_EQ(a.omega_db, b.omega_db);
  for (Cell c = 0; c < f.grid.size(); c += 37) {
    const Prediction pa = inc.predict(f.grid.centre(c)), pb = batch.predict(f.grid.centre(c));
    EXPECT_NEAR(pa.mean_db, pb.mean_db, 1e-12);
    EXPECT_NEAR(pa.std_db, pb.std_db, 1e-12);
  }
  // And the estimated parameters are those of estimate_channel_params on the
  // same samples (K and n then come from GLS, not the OLS of the estimator).
  const ChannelParams direct = estimate_channel_params(smp.pos, smp.y, f.pl, f.grid.cell_m());
  EXPECT_EQ(b.xi_db, direct.xi_db);
  EXPECT_EQ(b.beta_m, direct.beta_m);
  EXPECT_EQ(b.omega_db, direct.omega_db);
}

TEST(ChannelPredictor, MlRefitsWarmStartedAgreeWithABatchFit) {
  // The ml estimator refits on the same schedule, each fit starting from the
  // last: the optimum is found to its stop criterion (a Newton step below
  // 0.02 on the log scale), so incremental and batch agree to a few percent
  // in the parameters and to a twentieth of the predicted std in the predictions
  // (measured: 1.1 % in xi, 0.4 % in beta, 1.7 % in omega).
  const Field f(paper_like(7));
  const Samples smp = draw(f, 30, 79);
  AssessmentConfig cfg;
  ChannelPredictor inc(f.grid, f.pl, cfg, std::nullopt), batch(f.grid, f.pl, cfg, std::nullopt);
  feed_incremental_and_batch(f, smp, inc, batch);
  const ChannelParams a = inc.params(), b = batch.params();
  EXPECT_NEAR(a.xi_db, b.xi_db, 0.04 * b.xi_db);
  EXPECT_NEAR(a.beta_m, b.beta_m, 0.04 * b.beta_m);
  EXPECT_NEAR(a.omega_db, b.omega_db, 0.04 * b.omega_db);
  for (Cell c = 0; c < f.grid.size(); c += 37) {
    const Prediction pa = inc.predict(f.grid.centre(c)), pb = batch.predict(f.grid.centre(c));
    EXPECT_NEAR(pa.mean_db, pb.mean_db, 0.05 * pb.std_db);
    EXPECT_NEAR(pa.std_db, pb.std_db, 0.05 * pb.std_db);
  }
}

void check_local_mode(const Field& f, const Samples& smp, const AssessmentConfig& cfg, double& worst) {
  const ChannelParams truth = ChannelParams::from(f.s.channel);
  ChannelPredictor pred(f.grid, f.pl, cfg, truth);
  for (std::size_t i = 0; i < smp.cells.size(); ++i) pred.add_sample(smp.cells[i], smp.y[i]);
  // theta and Delta: GLS over the first max_trend_samples samples.
  const std::size_t nt = std::min<std::size_t>(smp.cells.size(), static_cast<std::size_t>(cfg.max_trend_samples));
  const Gls g = dense_gls({smp.pos.begin(), smp.pos.begin() + nt}, {smp.y.begin(), smp.y.begin() + nt}, f.pl, truth);
  EXPECT_NEAR(pred.params().K_db, g.theta(0), 1e-9);
  EXPECT_NEAR(pred.params().n_pl, g.theta(1), 1e-9);
  // Anchors (the planner's current cell) and their candidate cells within 2 m.
  const Grid& grid = f.grid;
  for (auto [ax, ay] : {std::pair{3, 4}, {30, 30}, {59, 0}, {17, 44}, {45, 12}}) {
    const Cell anchor = grid.index(ax, ay);
    std::vector<Point2> queries;
    for (const auto& o : grid.disk(2.0, true))
      if (grid.contains(ax + o.dx, ay + o.dy)) queries.push_back(grid.centre(grid.index(ax + o.dx, ay + o.dy)));
    std::vector<Prediction> got, scalar;
    pred.predict(grid.centre(anchor), queries, got);
    ASSERT_EQ(got.size(), queries.size());
    // The SSE2 lanes give the scalar loop's doubles (blocks of 8 queries,
    // and last blocks of 1 to 7 at the edges and corners).
    set_vector_paths(false);
    pred.predict(grid.centre(anchor), queries, scalar);
    set_vector_paths(true);
    for (std::size_t j = 0; j < queries.size(); ++j) {
      EXPECT_EQ(got[j].mean_db, scalar[j].mean_db) << ax << "," << ay << " q " << j;
      EXPECT_EQ(got[j].std_db, scalar[j].std_db) << ax << "," << ay << " q " << j;
    }
    const auto ids = test::k_nearest(smp.pos, grid.centre(anchor), static_cast<std::size_t>(cfg.neighbourhood));
    std::vector<Point2> pos;
    std::vector<double> y;
    for (std::size_t i : ids) pos.push_back(smp.pos[i]), y.push_back(smp.y[i]);
    for (std::size_t j = 0; j < queries.size(); ++j) {
      const Prediction want = dense_krige(pos, y, f.pl, truth, g, queries[j]);
      worst = std::max({worst, std::fabs(got[j].mean_db - want.mean_db), std::fabs(got[j].std_db - want.std_db)});
      EXPECT_NEAR(got[j].mean_db, want.mean_db, 1e-9) << ax << "," << ay << " q " << j;
      EXPECT_NEAR(got[j].std_db, want.std_db, 1e-9) << ax << "," << ay << " q " << j;
    }
  }
}

TEST(ChannelPredictor, NeighbourhoodModeIsTheDenseFormulaOnTheNearestSamples) {
  // N = 200 > neighbourhood (the default, 24): each prediction uses the 24
  // samples nearest the anchor, with the global theta and Delta (all 200
  // samples, below max_trend_samples). Then a second configuration where the
  // trend uses only the first 50 of 80 samples (max_trend_samples = 50) and
  // the neighbourhood is 20.
  // Tolerance 1e-9 dB. Measured: 7.1e-14.
  double worst = 0;
  {
    const Field f(paper_like(8));
    AssessmentConfig cfg;
    check_local_mode(f, draw(f, 200, 80), cfg, worst);
  }
  {
    const Field f(paper_like(9));
    AssessmentConfig cfg;
    cfg.max_trend_samples = 50;
    cfg.neighbourhood = 20;
    check_local_mode(f, draw(f, 80, 81), cfg, worst);
  }
  std::printf("neighbourhood mode vs dense: max diff %.3g dB\n", worst);
}

// ---------------------------------------------------------------------------
// Prediction quality and calibration

TEST(ChannelPredictor, HeldOutErrorAndCalibration) {
  // The paper's channel on the 30 m workspace, 10 % of the cells sampled
  // (360), predictions at the 3240 others, 6 seeds. Three predictors of the
  // true P_dB (shadowing and multipath included):
  //   trend alone: gamma^T theta^ (theta^ of the estimating predictor);
  //   kriging with the true xi, beta, omega;
  //   kriging with estimated parameters.
  // Expected MSE: trend ~ xi^2 + omega^2 = 20 dB^2; kriging ~ omega^2 + the
  // unexplained shadowing (nearest sample ~0.8 m away) ~ 8-9 dB^2.
  // Required (pooled over seeds): MSE(estimated) within 10 % of MSE(true)
  // (the brief suggested 25 %); both below 0.6 x MSE(trend). Calibration: the
  // mean of (err / std)^2 is within 0.1 of 1 with the true parameters and 0.2
  // with estimated ones (errors of neighbouring cells are correlated, so
  // these means have an SD of a few percent rather than sqrt(2 / 19440)).
  // Measured: MSE true 9.22, estimated 9.52 (+3.3 %; per seed up to +8.7 %),
  // trend 19.19 dB^2; mean z^2 true 1.037 (per seed 0.96 .. 1.09), estimated
  // 1.078 (per seed 0.78 .. 1.35: the fitted omega ranged 0.61 .. 2.92 dB and
  // one seed fitted xi = 8.7 dB, beta = 83 m; kriging is robust to that, the
  // predicted std less so).
  double se_true = 0, se_est = 0, se_trend = 0, z2_true = 0, z2_est = 0;
  long n = 0;
  for (int k = 0; k < 6; ++k) {
    const Field f(paper_like(20 + k));
    const Samples smp = draw(f, 360, 200 + k);
    AssessmentConfig cfg;
    ChannelPredictor pt(f.grid, f.pl, cfg, ChannelParams::from(f.s.channel));
    ChannelPredictor pe(f.grid, f.pl, cfg, std::nullopt);
    std::vector<bool> sampled(f.grid.size(), false);
    for (std::size_t i = 0; i < smp.cells.size(); ++i) {
      pt.add_sample(smp.cells[i], smp.y[i]);
      pe.add_sample(smp.cells[i], smp.y[i]);
      sampled[smp.cells[i]] = true;
    }
    const ChannelParams est = pe.params();
    double a = 0, b = 0, c = 0, za = 0, zb = 0;
    long m = 0;
    for (Cell cell = 0; cell < f.grid.size(); ++cell) {
      if (sampled[cell]) continue;
      const Point2 q = f.grid.centre(cell);
      const double truth = f.truth.power_db(cell);
      const Prediction t = pt.predict(q), e = pe.predict(q);
      const double trend = f.pl.trend_db(q, est.K_db, est.n_pl);
      a += (t.mean_db - truth) * (t.mean_db - truth);
      b += (e.mean_db - truth) * (e.mean_db - truth);
      c += (trend - truth) * (trend - truth);
      za += std::pow((t.mean_db - truth) / t.std_db, 2);
      zb += std::pow((e.mean_db - truth) / e.std_db, 2);
      ++m;
    }
    std::printf("seed %d: MSE true %.3f, estimated %.3f, trend %.3f; mean z^2 true %.3f, estimated %.3f "
                "(xi %.2f beta %.2f omega %.2f)\n",
                20 + k, a / m, b / m, c / m, za / m, zb / m, est.xi_db, est.beta_m, est.omega_db);
    se_true += a, se_est += b, se_trend += c, z2_true += za, z2_est += zb, n += m;
  }
  const double mse_true = se_true / n, mse_est = se_est / n, mse_trend = se_trend / n;
  EXPECT_NEAR(mse_est, mse_true, 0.10 * mse_true);
  EXPECT_LT(mse_true, 0.6 * mse_trend);
  EXPECT_LT(mse_est, 0.6 * mse_trend);
  EXPECT_NEAR(z2_true / n, 1.0, 0.10);
  EXPECT_NEAR(z2_est / n, 1.0, 0.20);
  std::printf("pooled: MSE true %.3f, estimated %.3f (%+.1f %%), trend %.3f; mean z^2 true %.3f, estimated %.3f\n",
              mse_true, mse_est, 100 * (mse_est / mse_true - 1), mse_trend, z2_true / n, z2_est / n);
}

// ---------------------------------------------------------------------------
// Samples

// predict_local keeps its neighbourhood and factor while the samples, the
// anchor and the parameters stay (a planner asks once per depth of its
// search): the answers are those of a twin that refactors at every call (a
// call at another anchor in between), bit for bit, through repeated and
// alternating anchors, new samples and a refit of the estimated parameters.
TEST(ChannelPredictor, KeptLocalFactorIsTheFreshOne) {
  const Field f(paper_like(12));
  AssessmentConfig cfg;
  cfg.max_trend_samples = 40;  // theta stays after 40: a sample then changes only the samples (generation)
  ChannelPredictor kept(f.grid, f.pl, cfg, std::nullopt), fresh(f.grid, f.pl, cfg, std::nullopt);
  const Samples smp = draw(f, 120, 13);
  std::vector<Point2> q;
  for (int k = 0; k < 11; ++k) q.push_back(f.grid.centre(f.grid.index(3 + 4 * k, 50 - 3 * k)));
  const Point2 a = f.grid.centre(f.grid.index(20, 20)), b = f.grid.centre(f.grid.index(40, 45));
  const Point2 elsewhere = f.grid.centre(f.grid.index(1, 58));
  std::size_t next = 0;
  auto add = [&](std::size_t n) {
    for (; n > 0; --n, ++next) kept.add_sample(smp.cells[next], smp.y[next]), fresh.add_sample(smp.cells[next], smp.y[next]);
  };
  add(60);
  int compared = 0;
  for (const auto& [anchor, more] : std::vector<std::pair<Point2, std::size_t>>{
           {a, 0}, {a, 0}, {b, 0}, {a, 0}, {a, 1}, {a, 0}, {a, 99}, {b, 20}, {b, 0}, {a, 0}}) {
    if (more == 99) {  // a sample beside the anchor, no refit (61 < 1.25 x 60): the neighbourhood changes
      const Cell near = f.grid.index(21, 21);
      ASSERT_TRUE(kept.add_sample(near, -50.0) && fresh.add_sample(near, -50.0));
    } else {
      add(more);
    }
    std::vector<Prediction> got, want, scratch;
    kept.predict(anchor, q, got);
    fresh.predict(elsewhere, {elsewhere}, scratch);
    fresh.predict(anchor, q, want);
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t i = 0; i < got.size(); ++i, ++compared) {
      EXPECT_EQ(std::memcmp(&got[i].mean_db, &want[i].mean_db, sizeof(double)), 0) << i;
      EXPECT_EQ(std::memcmp(&got[i].std_db, &want[i].std_db, sizeof(double)), 0) << i;
    }
  }
  EXPECT_EQ(compared, 110);
  EXPECT_GT(kept.size(), static_cast<std::size_t>(cfg.neighbourhood));  // the neighbourhood mode
}

TEST(ChannelPredictor, AddSampleDedupesACell) {
  const Field f(paper_like(10));
  AssessmentConfig cfg;
  ChannelPredictor pred(f.grid, f.pl, cfg, ChannelParams::from(f.s.channel));
  const Cell c = f.grid.index(12, 40), d = f.grid.index(40, 12), e = f.grid.index(5, 5);
  EXPECT_TRUE(pred.add_sample(c, -55.0));
  EXPECT_FALSE(pred.add_sample(c, -70.0));  // the cell's value is static: the second is ignored
  EXPECT_TRUE(pred.add_sample(d, -60.0));
  EXPECT_TRUE(pred.add_sample(e, -62.0));
  EXPECT_EQ(pred.size(), 3u);
  // The prediction is that of the three distinct samples with the first value.
  const std::vector<Point2> pos{f.grid.centre(c), f.grid.centre(d), f.grid.centre(e)};
  const std::vector<double> y{-55.0, -60.0, -62.0};
  const ChannelParams truth = ChannelParams::from(f.s.channel);
  const Gls g = dense_gls(pos, y, f.pl, truth);
  const Prediction got = pred.predict(f.grid.centre(c)), want = dense_krige(pos, y, f.pl, truth, g, f.grid.centre(c));
  EXPECT_NEAR(got.mean_db, want.mean_db, 1e-9);
  EXPECT_NEAR(got.std_db, want.std_db, 1e-9);
  // add_sample_at does not dedupe (any point of the workspace).
  pred.add_sample_at(f.grid.centre(c), -55.0);
  EXPECT_EQ(pred.size(), 4u);
  // Outside the grid / workspace: thrown.
  EXPECT_THROW(pred.add_sample(static_cast<Cell>(f.grid.size()), -50.0), std::out_of_range);
  EXPECT_THROW(pred.add_sample_at({-0.1, 3.0}, -50.0), std::out_of_range);
  EXPECT_THROW(pred.add_sample_at({3.0, 30.1}, -50.0), std::out_of_range);
  EXPECT_THROW(pred.add_sample_at({3.0, 3.0}, std::nan("")), std::invalid_argument);
  // No samples: nothing to predict from.
  ChannelPredictor empty(f.grid, f.pl, cfg, truth);
  EXPECT_THROW(empty.predict({1.0, 1.0}), std::logic_error);
}

}  // namespace
}  // namespace cas

namespace cas {
namespace {

// assessment.predictive = posterior (issue 25): the prediction is the
// mixture of the quadrature's nodes, each the GLS kriging at that node's
// (xi, beta, omega) with the n_PL prior, its variance times the Student-t
// factor. Rebuilt here from posterior_nodes() with fixed-parameter
// predictors (their factor is 1: multiplied in by hand), in the global mode
// (30 samples) and the neighbourhood mode (80): equal to 1e-9 relative.
TEST(ChannelPredictor, PosteriorIsTheMixtureOfItsNodes) {
  const Field f(paper_like(6));
  AssessmentConfig cfg;
  cfg.predictive = "posterior";
  for (const std::size_t count : {30u, 80u}) {
    const Samples smp = draw(f, count, 12);
    ChannelPredictor post(f.grid, f.pl, cfg, std::nullopt);
    for (std::size_t i = 0; i < smp.cells.size(); ++i) post.add_sample(smp.cells[i], smp.y[i]);
    const std::vector<Point2> q{{3.25, 4.75}, {15.25, 15.25}, {29.75, 0.25}, {12.345, 27.01}};
    std::vector<Prediction> mix;
    post.predict(q[0], q, mix);
    const auto nodes = post.posterior_nodes();
    ASSERT_EQ(nodes.size(), 5u);
    std::vector<double> mean(q.size(), 0.0), second(q.size(), 0.0);
    for (const auto& n : nodes) {
      EXPECT_GT(n.weight, 0.0);
      ChannelPredictor fixed(f.grid, f.pl, cfg, n.params);
      for (std::size_t i = 0; i < smp.cells.size(); ++i) fixed.add_sample(smp.cells[i], smp.y[i]);
      std::vector<Prediction> p;
      fixed.predict(q[0], q, p);
      for (std::size_t c = 0; c < q.size(); ++c) {
        const double v = p[c].std_db * p[c].std_db * post.variance_factor();
        mean[c] += n.weight * p[c].mean_db, second[c] += n.weight * (v + p[c].mean_db * p[c].mean_db);
      }
    }
    for (std::size_t c = 0; c < q.size(); ++c) {
      const double sd = std::sqrt(second[c] - mean[c] * mean[c]);
      EXPECT_NEAR(mix[c].mean_db, mean[c], 1e-9 * std::abs(mean[c])) << count << " samples, query " << c;
      EXPECT_NEAR(mix[c].std_db, sd, 1e-7 * sd) << count << " samples, query " << c;  // E[x^2] - E[x]^2: ~1e-10
    }
    // Node 0 is the MAP; the Student-t factor is dof / (dof - 2), dof = N -
    // 2 + nu0 with the sill's prior (nu0 = kPriorSillDof).
    EXPECT_EQ(nodes[0].params.beta_m, post.params().beta_m);
    const double dof = count - 2.0 + kPriorSillDof;
    EXPECT_NEAR(post.variance_factor(), dof / (dof - 2.0), 1e-15);
  }
}

}  // namespace
}  // namespace cas
