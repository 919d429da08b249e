// Likelihood-ratio fusion at the base station (eqs. 9-11) in the log domain.
#pragma once

#include <cmath>
#include <limits>

#include "cas/detection.hpp"

namespace cas {

// log(e^x + e^y) without overflow; exact when one term is -inf.
inline double log_add_exp(double x, double y) {
  if (x < y) std::swap(x, y);
  if (y == -std::numeric_limits<double>::infinity()) return x;
  const double d = y - x;
  // Below -50 the neglected term log1p(e^d) < 2e-22 (absolute); skipping it
  // saves the exp/log1p on almost every cell at high SNR.
  if (d < -50.0) return x;
  return x + std::log1p(std::exp(d));
}

// Eq. 9: log L_b = log(pi_d e^a + 1 - pi_d) - log(pi_f e^a + 1 - pi_f) with
// a = 2 h z / sigma_th^2. Near the base station a exceeds 1e4, so the
// exponentials are never formed.
inline double log_lr_received(const DetectionLogs& d, double a) {
  return log_add_exp(d.log_pd + a, d.log_1m_pd) - log_add_exp(d.log_pf + a, d.log_1m_pf);
}

// Eq. 10-11 with s = 1/2: log of the bound pi0^1/2 (1 - pi0)^1/2 prod_i B_i,
// given sum_i log B_i.
inline double log_error_bound(double prior, double sum_log_b) {
  return 0.5 * (std::log(prior) + std::log1p(-prior)) + sum_log_b;
}

}  // namespace cas
