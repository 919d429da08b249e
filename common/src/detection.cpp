#include "cas/detection.hpp"

#include <cmath>
#include <limits>
#include <map>
#include <mutex>

namespace cas {
namespace {
constexpr double kInvSqrt2 = 0.70710678118654752440;
constexpr double kLogSqrt2Pi = 0.91893853320467274178;  // log sqrt(2 pi)
constexpr double kNegInf = -std::numeric_limits<double>::infinity();
}  // namespace

double q_function(double x) { return 0.5 * std::erfc(x * kInvSqrt2); }

double log_q(double x) {
  if (std::isnan(x)) return x;
  if (x == std::numeric_limits<double>::infinity()) return kNegInf;
  if (x < 0.0) return std::log1p(-q_function(-x));  // relative accuracy where Q is near 1
  if (x <= 25.0) return std::log(q_function(x));
  // Q(x) = phi(x) / (x + 1/(x + 2/(x + 3/(x + ...)))), evaluated backwards;
  // 40 terms are exact to rounding for x > 25.
  double t = x;
  for (int k = 40; k >= 1; --k) t = x + k / t;
  return -0.5 * x * x - kLogSqrt2Pi - std::log(t);
}

namespace {
// (log Q(x), log Q(-x)) from one evaluation of the smaller tail q = Q(|x|):
// the other is log1p(-q), exact where 1 - q rounds.
std::pair<double, double> log_q_pair(double x) {
  const double ax = std::abs(x);
  double q, log_small;
  if (ax <= 25.0) {
    q = q_function(ax);
    log_small = std::log(q);
  } else {
    log_small = log_q(ax);
    q = std::exp(log_small);
  }
  const double log_large = std::log1p(-q);
  return x >= 0 ? std::pair{log_small, log_large} : std::pair{log_large, log_small};
}
}  // namespace

DetectionLogs detection_logs(double S, double t) {
  if (!(S > 0)) {
    // No observation: the decision is the prior's (eq. 4 with L = 1).
    const bool present = 0.0 > t;
    return present ? DetectionLogs{0.0, kNegInf, 0.0, kNegInf} : DetectionLogs{kNegInf, 0.0, kNegInf, 0.0};
  }
  const double r = std::sqrt(S);
  const double ad = (t - 0.5 * S) / r;  // pi_d = Q(ad)
  const double af = (t + 0.5 * S) / r;  // pi_f = Q(af)
  const auto [lpd, l1pd] = log_q_pair(ad);
  if (t == 0.0) return {lpd, l1pd, l1pd, lpd};  // pi0 = 1/2: pi_f = 1 - pi_d
  const auto [lpf, l1pf] = log_q_pair(af);
  return {lpd, l1pd, lpf, l1pf};
}

double local_error_probability(double S, double prior) {
  const auto d = detection_logs(S, decision_threshold(prior));
  return prior * std::exp(d.log_1m_pd) + (1 - prior) * std::exp(d.log_pf);
}

double log_bhattacharyya(const DetectionLogs& d) {
  return log_add_exp(0.5 * (d.log_pd + d.log_pf), 0.5 * (d.log_1m_pd + d.log_1m_pf));
}

double information(double S, double t) {
  if (!(S > 0)) return 0.0;
  return -log_bhattacharyya(detection_logs(S, t));
}

double information_du(double u, double t) {
  if (!(u > 0)) return 0.0;
  const double ad = t / u - 0.5 * u, af = t / u + 0.5 * u;
  const double dad = -t / (u * u) - 0.5, daf = -t / (u * u) + 0.5;
  const double lpd = log_q(ad), l1pd = log_q(-ad), lpf = log_q(af), l1pf = log_q(-af);
  // d/du log Q(a) = -phi(a)/Q(a) a'; the ratio in the log domain.
  auto mills = [](double a, double logq) { return std::exp(-0.5 * a * a - kLogSqrt2Pi - logq); };
  const double d_lpd = -mills(ad, lpd) * dad, d_l1pd = mills(-ad, l1pd) * dad;
  const double d_lpf = -mills(af, lpf) * daf, d_l1pf = mills(-af, l1pf) * daf;
  const double a1 = 0.5 * (lpd + lpf), a2 = 0.5 * (l1pd + l1pf);
  const double w1 = 1.0 / (1.0 + std::exp(a2 - a1));
  const double w2 = 1.0 - w1;
  return -(w1 * 0.5 * (d_lpd + d_lpf) + w2 * 0.5 * (d_l1pd + d_l1pf));
}

double kl_from_half(double pd) { return -std::log(2.0 * std::sqrt(pd * (1.0 - pd))); }

InformationTable::InformationTable(double t) : t_(t) {
  // dI/dS = (dI/du) / (2u); at S = 0 the limit is 1/(4 pi) for pi0 = 1/2 (I ~
  // S / (4 pi)) and 0 otherwise (I is flat to all orders there).
  constexpr double kPi = 3.14159265358979323846;
  auto dIdS = [t](double S) {
    if (S > 0) return information_du(std::sqrt(S), t) / (2.0 * std::sqrt(S));
    return t == 0.0 ? 1.0 / (4.0 * kPi) : 0.0;
  };
  auto add = [&](double a, double b) {
    const double h = b - a, va = information(a, t), vb = information(b, t);
    const double da = dIdS(a) * h, db = dIdS(b) * h;
    const Cubic c = Cubic::of(va, vb, da, db);
    cubic_.push_back(c);
    // The interpolant's slope (c1 + 2 c2 f + 3 c3 f^2) / h, sampled finely.
    for (int q = 0; q <= 8; ++q) {
      const double f = q / 8.0;
      max_slope_ = std::max(max_slope_, (c.c1 + 2 * c.c2 * f + 3 * c.c3 * f * f) / h);
    }
  };
  for (int k = 0; k < kLow; ++k) add(static_cast<double>(k) / kLow, static_cast<double>(k + 1) / kLow);
  for (int e = 0; e < kOctaves; ++e) {
    const double base = std::ldexp(1.0, e), h = base / kPerOctave;
    for (int k = 0; k < kPerOctave; ++k) add(base + k * h, base + (k + 1) * h);
  }
  // Beyond the table the slope tends to 1/16 from above; a 1 % margin covers
  // the sampling of the interpolant's slope.
  max_slope_ = 1.01 * std::max(max_slope_, dIdS(kMax));
}

std::shared_ptr<const InformationTable> InformationTable::shared(double t) {
  static std::mutex mutex;
  static std::map<double, std::shared_ptr<const InformationTable>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto& slot = cache[t];
  if (!slot) slot = std::make_shared<const InformationTable>(t);
  return slot;
}

SensingModel::SensingModel(const SensingConfig& cfg, const Grid& grid)
    : A_(cfg.A), nu_(cfg.nu), epsilon_(cfg.epsilon) {
  for (const auto& o : grid.disk(cfg.range_m, /*inclusive=*/false)) {
    const double var = noise_variance(o.distance_m);
    disk_.push_back({o.dx, o.dy, A_ * A_ / var, std::sqrt(var)});
  }
}

}  // namespace cas
