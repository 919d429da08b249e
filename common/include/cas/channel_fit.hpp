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

struct ChannelFit {
  ChannelParams params;         // K_db, n_pl (trend), xi_db, beta_m, omega_db
  std::size_t samples = 0;      // measurements given
  std::size_t fit_samples = 0;  // ml: those used (at most kMaxFitSamples); variogram: 0
  std::string estimator;        // s.assessment.estimator
};

// The parameters of measurements `power_db` at `positions` (in the
// workspace), with the base station, workspace, estimator and seed of `s`:
// ml (the estimator.hpp MAP fit of a seeded random order of at most
// kMaxFitSamples) or variogram (the trend from the first
// assessment.max_trend_samples). The sizes must match.
ChannelFit fit_channel(const Scenario& s, const std::vector<Point2>& positions, const std::vector<double>& power_db);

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

}  // namespace cas
