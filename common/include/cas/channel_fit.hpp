// The channel tools on plain arrays: the estimated channel parameters of a
// set of measurements, and predictions from them at any points (Sec. IV-A).
// What `cas_channel fit` and `cas_channel predict` print, and what the
// Python module's cas.channel returns.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "cas/config.hpp"
#include "cas/predictor.hpp"

namespace cas {

// The ml fit uses at most this many samples, in a seeded random order (a good
// Vecchia ordering): memory and time stay bounded (O(n m^2)) whatever the
// input holds, and beyond ~10^4 samples the covariance parameters are
// determined far more tightly than they vary between fields.
constexpr std::size_t kMaxFitSamples = 20000;

// Repeated positions: the readings in one grid cell are one site (the cell's
// power is static: shadowing and multipath are per cell), valued by their
// mean, at their mean position (the position itself when they share one).
// A robot sampling at 10 Hz gives many readings of a cell whose differences
// are measurement noise only; fitting them as separate samples would read
// that noise as a nugget at lag 0 and the cell's mean as a range below the
// cell (issue 25: beta^ 0.27 m). The mean of n readings carries tau^2 / n of
// measurement noise, tau^2 the pooled within-cell variance
//   tau^2 = sum_sites sum_readings (y - site mean)^2 / (readings - sites),
// which the site-level nugget omega^2 absorbs (homoscedastic: sites of very
// different counts get one nugget, a stated approximation); a single new
// reading's variance is the prediction's plus tau^2.
struct ChannelSites {
  std::vector<Point2> pos;
  std::vector<double> mean_db;
  std::vector<std::size_t> count;
  double within_ss = 0;  // sum of the readings' squared deviations from their site's mean
  std::size_t readings = 0;  // the readings behind within_ss (0: means given without them)
};
// Sites in the order of their first reading. The sizes must match.
ChannelSites group_by_cell(const Scenario& s, const std::vector<Point2>& positions, const std::vector<double>& power_db);

// A 95 % interval.
struct Interval {
  double lo = 0, hi = 0;
};

struct ChannelFit {
  ChannelParams params;         // K_db, n_pl (trend), xi_db, beta_m, omega_db
  std::size_t samples = 0;      // measurements given
  std::size_t fit_samples = 0;  // ml: sites used (at most kMaxFitSamples); variogram: 0
  std::string estimator;        // s.assessment.estimator
  std::size_t sites = 0;        // distinct cells among the samples
  double repeat_noise_db = -1;  // tau, the within-cell SD of repeated readings (-1: no repeats)
  // ml: the posterior's spread (predictor.hpp, channel_fit.cpp): standard
  // deviations of K_db and n_pl (GLS at the estimate, s2 integrated) and
  // 95 % intervals of xi_db, beta_m, omega_db (Laplace approximation in
  // log beta, logit nu; s2 ~ scaled inverse chi-square with N - 2 degrees
  // of freedom, N + 2 under predictive = posterior's prior on the sill, as a
  // log-normal). Zero for the variogram.
  double K_sd = 0, n_pl_sd = 0;
  Interval xi_ci, beta_ci, omega_ci;
};

// The parameters of measurements `power_db` at `positions` (in the
// workspace), with the base station, workspace, estimator and seed of `s`:
// ml (the estimator.hpp MAP fit of a seeded random order of at most
// kMaxFitSamples sites) or variogram (the trend from the first
// assessment.max_trend_samples). Readings are grouped by cell first
// (group_by_cell). The sizes must match; ml needs kMinMlSamples sites.
ChannelFit fit_channel(const Scenario& s, const std::vector<Point2>& positions, const std::vector<double>& power_db);
// The same from sites (means with their counts): equal to the fit of the
// readings they summarise (within_ss, with `readings`, only sets
// repeat_noise_db).
ChannelFit fit_channel(const Scenario& s, const ChannelSites& sites);

struct PointPrediction {
  double mean_db = 0, std_db = 0;
  double p_connected = 0;  // Q((P_TH - mean_db) / std_db), eq. 13, P_TH = noise_db + snr_threshold_db
};

// Kriging predictions at `queries` from the measurements, each anchored at
// its own point; with `true_params` the covariance parameters are s.channel's
// xi, beta, omega (theta is always estimated), otherwise estimated from the
// measurements by the predictor.
std::vector<PointPrediction> predict_channel(const Scenario& s, const std::vector<Point2>& positions,
                                             const std::vector<double>& power_db, const std::vector<Point2>& queries,
                                             bool true_params);

// predict_channel with what it used: the samples are grouped by cell and
// given to the predictor in fit_channel's seeded order (so its estimate is
// fit_channel's), and the report carries the parameters and the threshold.
struct ChannelPredictionReport {
  std::vector<PointPrediction> points;
  ChannelParams params;       // theta^ and the covariance parameters used (MAP or given)
  double power_threshold_db;  // P_TH = noise_db + snr_threshold_db behind p_connected
  std::size_t samples = 0, sites = 0;
  std::string predictive;     // assessment.predictive
};
ChannelPredictionReport predict_channel_report(const Scenario& s, const std::vector<Point2>& positions,
                                               const std::vector<double>& power_db,
                                               const std::vector<Point2>& queries, bool true_params);

}  // namespace cas
