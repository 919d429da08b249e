// Few-sample estimation of the channel's covariance parameters (xi, beta,
// omega) of Sec. IV-A (the paper's footnote 5 leaves the method open): the
// restricted likelihood (REML) of the samples with the trend theta = [K_dB,
// n_PL] profiled out by GLS, under a Vecchia (nearest-neighbour) approximation,
// maximised together with weak priors (a MAP estimate).
//
// Model: Y = Gamma theta + e, Cov(e) = s2 R, R_ij = (1 - nu) exp(-d_ij / beta)
// + nu [i = j], so xi^2 = s2 (1 - nu) and omega^2 = s2 nu.
//
// Vecchia: in arrival order, sample i is conditioned on its m nearest earlier
// samples N(i) only: b_i = R_NN^-1 r_N, d_i = 1 - r_N^T b_i, and for any vector
// v the whitened value is w_i(v) = (v_i - b_i^T v_N) / sqrt(d_i). This is the
// exact likelihood when every sample has at most m earlier ones, and a sparse
// inverse-Cholesky approximation of it otherwise (Vecchia 1988; the GpGp
// package). With A = sum w(Gamma) w(Gamma)^T, c = sum w(Gamma) w(Y), q = sum
// w(Y)^2, the GLS trend is theta = A^-1 c, RSS = q - c^T A^-1 c, and REML with
// s2 profiled out (s2 = RSS / (N - 2)) is
//   l(beta, nu) = -1/2 [(N - 2) log s2 + sum log d_i + log det A] + const.
//
// Priors (weak, scale-free, stated here because the estimate depends on them
// when samples are few):
//   log beta ~ N(log sqrt(cell_m * D), (log(D / cell_m) / 4)^2), D = the sample
//     extent's diagonal: a range is a priori as likely near the grid's
//     resolution as near the extent, each two standard deviations away;
//   nu ~ Beta(2, 2): the nugget fraction is a priori as likely above as
//     below 1/2, and neither 0 nor 1 (these are where a point estimate from 36
//     samples otherwise collapses: omega -> 0 makes the predictor
//     overconfident at measured cells);
//   log s2 flat (profiled), or with set_variance_prior the conjugate
//     s2 ~ Scaled-Inv-chi^2(nu0, s0^2) (integrated: below).
// beta is searched in [cell_m / 4, 4 D], nu in [1e-4, 1 - 1e-4] (logit scale).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <optional>
#include <unordered_map>
#include <vector>

#include "cas/config.hpp"
#include "cas/point_buckets.hpp"

namespace cas {

struct CovarianceEstimate {
  double xi_db = 0, beta_m = 1, omega_db = 1;
  double K_db = 0, n_pl = 0;  // the GLS trend at the estimate (Vecchia)
  double log_posterior = 0;
  int evaluations = 0;
  bool beta_on_bound = false;
  // The objective's Hessian in (log beta, logit nu) at the estimate (finite
  // differences); a warm-started fit reuses it.
  double h00 = 0, h01 = 0, h11 = 0;
  std::size_t samples = 0;
};

class VecchiaReml {
 public:
  // `neighbours` is m (1..32); `cell_m` is the grid's resolution (the
  // prior's lower scale); samples lie in [0, width_m] x [0, height_m].
  VecchiaReml(int neighbours, double cell_m, double width_m, double height_m);

  // The prior's extent D (and the search's upper end, 4 D): by default the
  // samples' extent; a fixed D (> 0, e.g. the workspace's diagonal) makes the
  // prior on beta independent of where the samples happen to lie (a short
  // track would otherwise pull beta^, and with it xi^, down to its own
  // length). assessment.predictive = posterior sets the workspace's.
  void set_prior_extent(double extent_m) { prior_extent_m_ = extent_m; }

  // A conjugate prior s2 ~ Scaled-Inv-chi^2(dof0, scale_db^2) on the sill
  // s2 = xi^2 + omega^2 (dof0 >= 0; 0, the default, is the flat prior on log
  // s2). s2 is integrated out: the objective's REML term becomes
  // -(N - 2 + dof0) / 2 log(dof0 scale^2 + RSS) + ..., the reported s2 the
  // posterior scale (dof0 scale^2 + RSS) / (N - 2 + dof0), and the
  // predictive Student-t has N - 2 + dof0 degrees of freedom (Eval::dof).
  // Contiguous samples (a short track) see little of the sill: without the
  // prior s2^ comes out a fraction of the field's. assessment.predictive =
  // posterior sets kPriorSillDof, kPriorSillDb (predictor.hpp).
  // Throws std::invalid_argument for dof0 < 0, or dof0 > 0 with scale_db <= 0.
  void set_variance_prior(double dof0, double scale_db);
  double variance_prior_dof() const { return prior_dof_; }

  // Adds a sample with its path-loss regressor g = -10 log10 d; its
  // conditioning set (the m nearest earlier samples) is found once, here.
  void add(const Point2& p, double y, double g);
  std::size_t size() const { return y_.size(); }

  // MAP estimate; starts from `start` (a previous estimate) when given.
  // Needs at least 4 samples. Throws std::invalid_argument otherwise.
  CovarianceEstimate fit(const std::optional<CovarianceEstimate>& start = std::nullopt);

  // The objective at log beta, logit nu: -(REML + log prior); also the profile
  // s2 and theta. Public for the tests (against a dense evaluation).
  // a00, a01, a11: the whitened normal equations A = sum w(Gamma) w(Gamma)^T
  // (correlation units: Cov(theta^) = s2 A^-1).
  // dof: the degrees of freedom of s2's posterior, N - 2 + dof0.
  struct Eval {
    double objective, s2, K, n, reml;
    double a00 = 0, a01 = 0, a11 = 0;
    double dof = 0;
  };
  Eval evaluate(double log_beta, double logit_nu) const;
  // The blocks' correlations of the last evaluation, (1 - nu) e^(-d / beta)
  // per distance (for the tests: they must not depend on what came before).
  const std::vector<double>& last_correlations() const { return corr_; }
  // Every block's pairwise distances, lower triangle row by row, block after
  // block (for the tests).
  const std::vector<double>& block_distances() const { return block_dist_; }
  // log prior of (log beta, logit nu) (up to a constant).
  double log_prior(double log_beta, double logit_nu) const;
  double log_beta_min() const;
  double log_beta_max() const;

 private:
  // evaluate()'s work for samples i and i + 1, whose blocks both have n
  // members, in the two lanes of SSE2 registers: w[lane] = {w(1), w(g), w(y),
  // d} of each, the same doubles as the scalar loop's.
  void block_pair(std::size_t i, int n, double (&w)[2][4]) const;
  // The same for samples i .. i + 7 (blocks of one size), in two sets of four
  // AVX2 lanes whose dependency chains interleave (where the processor has it).
  void block_octet(std::size_t i, int n, double (&w)[8][4]) const;
  // The extent D of the prior and of the search range.
  double extent() const;
  int m_;
  double cell_m_;
  double prior_extent_m_ = 0;  // 0: the samples' extent
  double prior_dof_ = 0, prior_scale2_ = 0;  // s2's prior (0 dof: flat on log s2)
  std::vector<Point2> pos_;
  std::vector<double> y_, g_;
  // Per sample i with k earlier neighbours: the block [N(i), i] as ids, and
  // its pairwise distances (lower triangle, row by row), found once.
  std::vector<std::uint32_t> block_ids_;
  std::vector<double> block_dist_;
  std::vector<std::uint32_t> id_start_, dist_start_;
  mutable std::vector<double> corr_;  // scratch: the correlations of block_dist_
  // The distinct values among block_dist_ and each entry's index into them:
  // samples on grid cells have few distances, and evaluate() exponentiates
  // those instead of every entry.
  std::vector<double> dist_values_;
  std::vector<std::uint32_t> dist_index_;
  std::unordered_map<std::uint64_t, std::uint32_t> dist_lookup_;
  mutable std::vector<double, Eigen::aligned_allocator<double>> dist_arg_, dist_exp_;  // scratch
  // e^(-d / beta) of block_dist_ at the last two log betas evaluated.
  struct ExpCache {
    double log_beta = std::numeric_limits<double>::quiet_NaN();
    std::uint64_t last_use = 0;
    std::vector<double, Eigen::aligned_allocator<double>> values;  // aligned: Eigen's pairs start at 0
  };
  mutable ExpCache exp_cache_[2];
  mutable std::uint64_t exp_clock_ = 0;
  double xmin_ = 1e300, xmax_ = -1e300, ymin_ = 1e300, ymax_ = -1e300;
  // The samples' ids for the neighbour search.
  PointBuckets buckets_;
};

// The names assessment.estimator accepts (for validation).
std::vector<std::string> known_estimators();

}  // namespace cas
