// Likelihood-ratio fusion at the base station (eqs. 9-11) in the log domain.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "cas/detection.hpp"

namespace cas {

// Eq. 9: log L_b = log(pi_d e^a + 1 - pi_d) - log(pi_f e^a + 1 - pi_f) with
// a = 2 h z / sigma_th^2. Near the base station |a| exceeds 1e4, so the
// exponentials are never formed; and the two log-sum-exps are differenced by
// their dominant terms symbolically, so a itself cancels exactly instead of
// leaving its rounding error (~1e-12 at a = 1e4) in the result.
inline double log_lr_received(const DetectionLogs& d, double a) {
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  // log(e^x + e^y) = m + log1p(e^-|x - y|), m = max(x, y); r is the log1p part.
  auto tail = [](double x, double y) {
    if (x == kNegInf && y == kNegInf) return 0.0;
    const double d = -std::abs(x - y);
    return d < -50.0 ? 0.0 : std::log1p(std::exp(d));
  };
  const double x1 = d.log_pd + a, y1 = d.log_1m_pd, x2 = d.log_pf + a, y2 = d.log_1m_pf;
  const bool first_x = x1 >= y1, second_x = x2 >= y2;
  double head;
  if (first_x && second_x)
    head = d.log_pd - d.log_pf;  // (log pd + a) - (log pf + a)
  else if (!first_x && !second_x)
    head = d.log_1m_pd - d.log_1m_pf;
  else
    head = (first_x ? x1 : y1) - (second_x ? x2 : y2);
  return head + tail(x1, y1) - tail(x2, y2);
}

// Where eq. 9 saturates. For a > above, log_lr_received(d, a) is `high` bit
// for bit (both log-sum-exps more than 50 nats apart, their first terms the
// larger), for a < below it is `low`; in between, and for every a when a log
// of d is infinite or beyond 1e12 in magnitude (the bounds are then NaN),
// only the general formula answers. The margin of 1 nat on the 50 covers the
// roundings of x - y in log_lr_received for logs up to 1e12.
struct Saturation {
  double below, above, low, high;
};
inline Saturation saturation(const DetectionLogs& d) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  const double logs[] = {d.log_pd, d.log_1m_pd, d.log_pf, d.log_1m_pf};
  for (const double x : logs)
    if (!(std::abs(x) <= 1e12)) return {kNaN, kNaN, kNaN, kNaN};
  const double r1 = d.log_1m_pd - d.log_pd, r2 = d.log_1m_pf - d.log_pf;
  // The general formula's value there: head + 0 - 0 (which turns -0 into +0).
  const double zero = 0.0;
  return {std::min(r1, r2) - 51.0, std::max(r1, r2) + 51.0, (d.log_1m_pd - d.log_1m_pf + zero) - zero,
          (d.log_pd - d.log_pf + zero) - zero};
}
// log_lr_received(d, a) with its saturation s = saturation(d) known: the
// same double, without the general formula's branches where it saturates.
inline double log_lr_received(const DetectionLogs& d, const Saturation& s, double a) {
  if (a > s.above) return s.high;
  if (a < s.below) return s.low;
  return log_lr_received(d, a);
}

// Eq. 10-11 with s = 1/2: log of the bound pi0^1/2 (1 - pi0)^1/2 prod_i B_i,
// given sum_i log B_i.
inline double log_error_bound(double prior, double sum_log_b) {
  return 0.5 * (std::log(prior) + std::log1p(-prior)) + sum_log_b;
}

}  // namespace cas
