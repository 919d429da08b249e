// Probabilistic channel assessment of Sec. IV-A ([5], [14]): from a few
// measurements Y = Gamma theta + Xi + Omega, the MMSE prediction of P_dB at any
// position and its error variance,
//   P^(q)     = gamma^T theta^ + phi^T U^-1 (Y - Gamma theta^)
//   delta^2(q) = xi^2 + omega^2 - phi^T U^-1 phi + r^T Delta_theta r,
//   r = gamma - Gamma^T U^-1 phi,  U = R + omega^2 I,  Delta_theta = (Gamma^T U^-1 Gamma)^-1.
// theta^ is the GLS estimate, kept current incrementally: each new sample adds
// one row to a Cholesky factor of U (O(N^2)) and one term to the 2x2 normal
// equations, never a refactorization. xi, beta, omega come from the MAP
// estimate of estimator.hpp (assessment.estimator: ml, the default) or from an
// exponential semivariogram with nugget fitted to the trend residuals
// (variogram), or are the true values; refitted when the sample count has
// grown by a quarter (ml: warm-started from the last estimate). Once the set is larger than
// the neighbourhood, kriging uses the nearest `neighbourhood` samples only.
//
// assessment.predictive = posterior carries the parameters' uncertainty into
// the prediction instead of plugging the MAP in (all but the prior on n_PL
// with the ml estimator only; that one with any, and with known covariance
// parameters):
//  - (log beta, logit nu) ~ the Laplace approximation N(x^, H^-1) of the
//    estimator's posterior (H its Hessian at the MAP), integrated by the
//    5-node degree-3 rule: the MAP (weight 1/3) and +-sqrt(3) standard
//    deviations along each principal axis (1/6 each), i.e. 3-point
//    Gauss-Hermite per axis. Each node's weight is corrected by the ratio of
//    the exact posterior to the Gaussian there (log ratio clamped to +-3),
//    so a skewed posterior (a track: beta barely identified) moves mass to
//    where the likelihood puts it. s2 is integrated at every node (Student-t
//    with N - 2 + nu0 degrees of freedom, at that node's posterior s2:
//    next item).
//    The predictive is the nodes' mixture: mean sum w_j m_j, variance
//    sum w_j (v_j + m_j^2) - mean^2.
//  - s2 = xi^2 + omega^2 ~ Scaled-Inv-chi^2(nu0 = 4, s0^2 = (5 dB)^2),
//    conjugate, so s2 is still integrated in closed form: Student-t with
//    N - 2 + nu0 degrees of freedom and s2 = (nu0 s0^2 + RSS) / (N - 2 +
//    nu0), RSS the GLS residuals' quadratic form in R^-1, R the correlation
//    (dB^2; VecchiaReml::set_variance_prior);
//    the prior also enters the marginal of (log beta, logit nu), so the MAP
//    moves with it. Its median is a deviation about the trend of 5.5 dB and
//    its central 95 % 3.0-14.4 dB, which contains the 4-13 dB that
//    measurement campaigns report for log-normal shadowing (Goldsmith,
//    Wireless Communications, Sec. 2.7); 4 degrees of freedom weigh as 4
//    samples' worth of sill. Why: samples in a line a cell apart see
//    little of the sill (short lags identify the exponential's sigma^2 /
//    beta, not sigma^2), and under the flat prior xi^ came out 1.9-2.9 dB
//    on fields of 4 dB from a 15-cell track alone (tests/
//    test_estimator_tracks.cpp: z^2 1.44 then, 1.07 with this prior).
//  - n_PL ~ N(3, 1.5^2), added to the GLS normal equations (U is in
//    absolute units, so the prior's precision 1/1.5^2 adds to (Gamma^T U^-1
//    Gamma)_11): path-loss exponents tabulated for real environments run
//    from 1.6 (in-building line of sight) to 6.5 (obstructed urban), 2 in
//    free space (Rappaport, Wireless Communications, 2nd ed., Table 4.2;
//    Goldsmith, Wireless Communications, Table 2.2), all within 2.3 prior
//    SDs of 3. K_dB keeps a flat prior: it holds the transmit power and the
//    antenna gains, which differ by tens of dB between setups.
//  - beta's prior (estimator.hpp) scaled to the workspace's diagonal, not to
//    the samples' extent (VecchiaReml::set_prior_extent): a short track
//    would otherwise pull beta^, and xi^ with it, down to its own length.
// Either way the result is a pure function of the samples in their order
// (the nodes are), so runs stay deterministic and distributed runs equal
// cas_sim's.
// The ml fit needs kMinMlSamples samples (at 4, N - 2 = 2 degrees of freedom
// make the plugin's Student-t variance infinite); below that the covariance
// is the vague default.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/estimator.hpp"
#include "cas/grid.hpp"
#include "cas/point_buckets.hpp"

namespace cas {

// The fewest samples the ml estimator fits (and cas_channel accepts).
constexpr std::size_t kMinMlSamples = 5;
// The weak prior on the path-loss exponent (assessment.predictive = posterior).
constexpr double kPriorNplMean = 3.0, kPriorNplSd = 1.5;
// The weak prior on the sill s2 = xi^2 + omega^2 (assessment.predictive =
// posterior, ml): s2 ~ Scaled-Inv-chi^2(kPriorSillDof, kPriorSillDb^2).
constexpr double kPriorSillDof = 4.0, kPriorSillDb = 5.0;

struct ChannelParams {
  double K_db = 0.0, n_pl = 0.0, xi_db = 0.0, beta_m = 1.0, omega_db = 1.0;
  static ChannelParams from(const ChannelConfig& c) { return {c.K_db, c.n_pl, c.xi_db, c.beta_m, c.omega_db}; }
};

// Ordinary least-squares trend [K_dB, n_PL] and the semivariogram fit of
// (xi, beta, omega) to its residuals. `cell_m` bounds the smallest beta tried.
// Needs at least 3 samples at 2 or more distinct distances.
ChannelParams estimate_channel_params(const std::vector<Point2>& positions, const std::vector<double>& power_db,
                                      const PathLoss& path_loss, double cell_m);

struct Prediction {
  double mean_db = 0.0;
  double std_db = 0.0;
};

class ChannelPredictor {
 public:
  // With `true_params` the covariance parameters are fixed to them (theta is
  // still estimated by GLS); otherwise they are estimated from the samples.
  ChannelPredictor(const Grid& grid, PathLoss path_loss, const AssessmentConfig& cfg,
                   std::optional<ChannelParams> true_params);

  // Adds a measurement; a cell already sampled is ignored (its value is static).
  bool add_sample(Cell cell, double power_db);
  // Adds a measurement at any point of the workspace (not deduplicated).
  // Throws std::out_of_range for a point outside it.
  void add_sample_at(const Point2& position, double power_db);
  std::size_t size() const { return pos_.size(); }

  // Predictions at `queries`, all using the neighbourhood of `anchor` when the
  // set is large (the planner passes its current cell and its candidates).
  void predict(const Point2& anchor, const std::vector<Point2>& queries, std::vector<Prediction>& out);
  Prediction predict(const Point2& q);

  // Changes whenever a prediction could change (a sample added, a refit).
  std::uint64_t generation() const { return generation_; }
  // Current estimates: theta^ (GLS) and the covariance parameters.
  ChannelParams params();
  // The ml estimator's last estimate (none before its first fit, or with
  // another estimator or the true parameters).
  const std::optional<CovarianceEstimate>& last_estimate() const { return last_fit_; }
  // Delta_theta, the error covariance of theta^ (row-major 2x2).
  std::array<double, 4> trend_covariance();
  // The Student-t variance factor dof / (dof - 2) of the last ml fit, dof =
  // N - 2 (plugin) or N - 2 + nu0 (posterior); 1 otherwise.
  double variance_factor() const { return var_scale_; }
  // assessment.predictive = posterior: the quadrature's nodes' parameters
  // and normalised weights (node 0 is the MAP; empty before the first fit).
  struct Node {
    ChannelParams params;
    double weight = 0;
  };
  std::vector<Node> posterior_nodes();

 private:
  void refresh();
  // The nodes of the quadrature over (log beta, logit nu) at the last fit.
  void update_nodes();
  // Fixed covariance parameters and Student-t factor (a node's predictor).
  void set_covariance(const ChannelParams& p, double var_scale);
  void rebuild_factor();
  void extend_factor(std::size_t n_new);
  // A point with its cell coordinates when it is a cell centre (robots only
  // ever sample and query cell centres): their covariance is a table lookup.
  struct Site {
    Point2 p;
    int ix = kOffGrid, iy = kOffGrid;
  };
  static constexpr int kOffGrid = -(1 << 30);
  static constexpr int kTableCells = 64;
  Site site_of(const Point2& p) const;
  void ensure_table();
  // The shadowing covariance xi^2 exp(-|a - b| / beta): a table lookup for
  // two cell centres up to kTableCells apart (inline: the kriging loops call
  // it K^2 + K Q times per prediction).
  double cov(const Site& a, const Site& b) const {
    if (a.ix != kOffGrid && b.ix != kOffGrid) {
      const int dx = a.ix > b.ix ? a.ix - b.ix : b.ix - a.ix, dy = a.iy > b.iy ? a.iy - b.iy : b.iy - a.iy;
      if (dx <= kTableCells && dy <= kTableCells)
        return cov_table_[static_cast<std::size_t>(dy) * (kTableCells + 1) + static_cast<std::size_t>(dx)];
    }
    return cov_off_grid(a, b);
  }
  double cov_off_grid(const Site& a, const Site& b) const;
  void predict_global(const std::vector<Point2>& queries, std::vector<Prediction>& out);
  void predict_local(const Point2& anchor, const std::vector<Point2>& queries, std::vector<Prediction>& out);
  void factor_local(const Point2& anchor);
  // predict_local's forward substitution of a block of 8 queries, its lanes
  // in AVX2 registers (the same doubles as the scalar loop): fills V and the
  // four sums per lane (acc[0..8) |v|^2, [8..16) and [16..24) Gw, [24..32)
  // the mean term).
  void query_block_avx2(const Site* q, double* V, double* acc) const;

  Grid grid_;
  PathLoss path_loss_;
  AssessmentConfig cfg_;
  bool estimate_;
  ChannelParams p_;
  // The ml estimator's likelihood (its conditioning sets are found once per
  // sample) and its last estimate, the next fit's start.
  VecchiaReml reml_;
  std::optional<CovarianceEstimate> last_fit_;
  double var_scale_ = 1.0;  // predictive variance / kriging variance (see refresh())
  bool trend_prior_ = false;  // the prior on n_PL in the GLS (predictive = posterior)
  // predictive = posterior: the predictors at nodes 1..4 (node 0 is this
  // one), which hold every sample too, their weights (node 0 first), and
  // scratch for their predictions.
  std::vector<ChannelPredictor> nodes_;
  std::vector<double> node_weight_;
  std::vector<Prediction> node_out_;
  // Samples in arrival order.
  std::vector<Point2> pos_;
  std::vector<Site> site_;
  std::vector<double> cov_table_;  // xi^2 exp(-h sqrt(dx^2 + dy^2) / beta), |dx|, |dy| <= kTableCells
  double table_xi_ = -1, table_beta_ = -1;
  std::vector<double> y_, g_;  // value and path-loss regressor -10 log10 d
  std::vector<bool> sampled_;
  // The samples' ids for the nearest-neighbour search, in square buckets of
  // kBucketCells cells.
  static constexpr int kBucketCells = 8;
  PointBuckets buckets_;
  // Incremental GLS over the first max_trend_samples samples: lower Cholesky
  // factor L of U (the top-left factored_ x factored_ block of L_), Gw =
  // L^-1 Gamma, yw = L^-1 Y, and the normal equations A = Gw^T Gw, b = Gw^T yw.
  // New samples extend L by a block (one row in the usual case).
  Eigen::MatrixXd L_;
  Eigen::MatrixXd gw_;  // factored_ x 2
  Eigen::VectorXd yw_;
  double a00_ = 0, a01_ = 0, a11_ = 0, b0_ = 0, b1_ = 0;
  std::size_t factored_ = 0;
  std::size_t fitted_at_ = 0;
  bool fitted_ = false;
  // alpha = U^-1 (Y - Gamma theta^) for the global mode, valid while clean.
  std::vector<double> alpha_;
  bool alpha_valid_ = false;
  std::uint64_t generation_ = 0;
  // Scratch of predict_local (kept: a robot predicts every step).
  std::vector<std::uint32_t> local_ids_;
  std::vector<double> local_L_, local_inv_diag_, local_w_, local_v_;
  // What the factor above was made for: generation_, the anchor, xi, omega,
  // beta, theta (by their bits).
  std::uint64_t local_generation_ = ~std::uint64_t{0};
  std::array<double, 7> local_key_{};
  double theta0_ = 0, theta1_ = 0, d00_ = 0, d01_ = 0, d11_ = 0;
};

}  // namespace cas
