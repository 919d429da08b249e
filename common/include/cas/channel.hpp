// Channel truth and link model (Sec. II-B, eq. 2; DESIGN.md section 3).
//   P_dB(q) = K_dB - 10 n_PL log10 ||q - q_b|| + P_SH(q) + P_MP(q)
// P_SH: zero-mean Gaussian field, cov xi^2 exp(-||q1 - q2|| / beta), generated
// exactly on the grid by circulant embedding; P_MP: i.i.d. N(0, omega^2) per
// cell. Both static: a cell always has the same value for a given seed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "cas/config.hpp"
#include "cas/grid.hpp"

namespace cas {

// The trend regressor gamma(q) = [1, -10 log10 d] with d floored at
// min_distance_m (Sec. IV-A), so that P_dB trend = gamma . [K_dB, n_PL].
struct PathLoss {
  Point2 base_m;
  double min_distance_m;
  double distance_m(const Point2& q) const {
    const double dx = q[0] - base_m[0], dy = q[1] - base_m[1];
    return std::max(std::sqrt(dx * dx + dy * dy), min_distance_m);
  }
  double log_term(const Point2& q) const { return -10.0 * std::log10(distance_m(q)); }
  double trend_db(const Point2& q, double K_db, double n_pl) const { return K_db + n_pl * log_term(q); }
};

struct ShadowingStats {
  int embed_nx = 0, embed_ny = 0;  // circulant embedding size used
  double clipped_fraction = 0.0;   // eigenvalue mass clipped (0 when exact)
};

// Zero-mean Gaussian field on the grid with cov xi^2 exp(-d / beta), row-major,
// by circulant embedding (FFT). The embedding grows until it is non-negative
// definite (exact); if it never is within the size limit, negative eigenvalues
// are clipped and `stats->clipped_fraction` reports the mass lost.
std::vector<double> generate_shadowing(const Grid& grid, double xi_db, double beta_m, std::uint64_t seed,
                                       ShadowingStats* stats = nullptr);

// The true channel of a scenario: per-cell components in dB.
class ChannelField {
 public:
  ChannelField(const Scenario& s, const Grid& grid);
  const std::vector<double>& path_loss_db() const { return path_loss_db_; }
  const std::vector<double>& shadowing_db() const { return shadowing_db_; }
  const std::vector<double>& multipath_db() const { return multipath_db_; }
  double power_db(Cell c) const { return path_loss_db_[c] + shadowing_db_[c] + multipath_db_[c]; }
  const ShadowingStats& shadowing_stats() const { return stats_; }

 private:
  std::vector<double> path_loss_db_, shadowing_db_, multipath_db_;
  ShadowingStats stats_;
};

// The link of eq. 2: a packet is kept iff SNR = P / sigma_th^2 > SNR_TH.
struct LinkModel {
  double noise_db;          // sigma_th^2 in dB
  double snr_threshold_db;  // SNR_TH in dB
  explicit LinkModel(const ChannelConfig& c) : noise_db(c.noise_db), snr_threshold_db(c.snr_threshold_db) {}
  // P_TH,dB = 10 log10(sigma_th^2 SNR_TH)
  double power_threshold_db() const { return noise_db + snr_threshold_db; }
  // Compared in the power domain against P_TH (not SNR against SNR_TH), so
  // kept(power_threshold_db()) is false for every (noise, threshold) pair.
  bool kept(double power_db) const { return power_db > power_threshold_db(); }
  double noise_variance() const { return std::pow(10.0, noise_db / 10.0); }
  double noise_std() const { return std::pow(10.0, noise_db / 20.0); }
  static double amplitude(double power_db) { return std::pow(10.0, power_db / 20.0); }
};

// The field as CSV, one row per cell:
// x_m,y_m,path_loss_db,shadowing_db,multipath_db,power_db
std::string channel_field_csv(const Grid& grid, const ChannelField& field);

// The cells of the a-priori survey: round(fraction * cells) distinct cells,
// drawn from the seed, in draw order.
std::vector<Cell> survey_cells(const Grid& grid, double fraction, std::uint64_t seed);

}  // namespace cas
