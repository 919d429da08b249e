#include "cas/detection.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>

#include "cas/simd.hpp"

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
  // slope_bound: each interval's largest slope (exact for a cubic, in S's
  // units), the largest from each interval on, the formula's beyond.
  envelope_.resize(cubic_.size() + 1);
  envelope_.back() = 1.01 * dIdS(kMax);
  for (std::size_t k = cubic_.size(); k-- > 0;) {
    const double h = k < kLow ? 1.0 / kLow : std::ldexp(1.0, static_cast<int>(k - kLow) / kPerOctave) / kPerOctave;
    envelope_[k] = std::max(envelope_[k + 1], cubic_[k].max_slope() / h);
  }
  for (double m : envelope_) inverse_envelope_.push_back(1.0 / m);
}

void InformationTable::increments(double s, const double* w, std::size_t n, double base, double* out) const {
#if defined(CAS_AVX2_PATH)
  if (n >= 4 && avx2_paths()) return increments_avx2(s, w, n, base, out);
#endif
  for (std::size_t i = 0; i < n; ++i) out[i] = (*this)(s + w[i]) - base;
}

#if defined(CAS_AVX2_PATH)
// increments() on four arguments in the table's octaves at once. The interval
// index kLow + e * kPerOctave + (m >> 45) is (bits >> 45) - (1023 * 128 -
// kLow), the exponent and the top mantissa bits in one shift; the fraction's
// integer (< 2^45) becomes a double exactly by the 2^52 trick; the four
// intervals' coefficients are loaded and transposed, and Horner's rule runs
// with separate products and sums, as the scalar code does. A group with an
// argument outside [1, kMax) is done one at a time; the last group overlaps
// the one before it when n is not a multiple of four.
__attribute__((target("avx2"))) void InformationTable::increments_avx2(double s, const double* w, std::size_t n,
                                                                       double base, double* out) const {
  static_assert(sizeof(Cubic) == 4 * sizeof(double), "a cubic is its four coefficients");
  const __m256d one = _mm256_set1_pd(1.0), top = _mm256_set1_pd(kMax);
  const __m256i bias = _mm256_set1_epi64x((std::int64_t{1023} << kOctaveBits) - kLow);
  const __m256i frac_mask = _mm256_set1_epi64x((std::int64_t{1} << (52 - kOctaveBits)) - 1);
  const __m256i two52_bits = _mm256_set1_epi64x(0x4330000000000000);
  const __m256d two52 = _mm256_set1_pd(0x1.0p52), frac_scale = _mm256_set1_pd(kFracScale);
  const __m256d sv = _mm256_set1_pd(s), bv = _mm256_set1_pd(base);
  const Cubic* cubic = cubic_.data();
  for (std::size_t start = 0; start < n; start += 4) {
    const std::size_t i = std::min(start, n - 4);
    const __m256d v = _mm256_add_pd(sv, _mm256_loadu_pd(w + i));
    const __m256d in = _mm256_and_pd(_mm256_cmp_pd(v, one, _CMP_GE_OQ), _mm256_cmp_pd(v, top, _CMP_LT_OQ));
    if (_mm256_movemask_pd(in) != 0xF) {
      for (std::size_t j = i; j < i + 4; ++j) out[j] = (*this)(s + w[j]) - base;
      continue;
    }
    const __m256i bits = _mm256_castpd_si256(v);
    alignas(32) std::int64_t k[4];
    _mm256_store_si256(reinterpret_cast<__m256i*>(k), _mm256_sub_epi64(_mm256_srli_epi64(bits, 52 - kOctaveBits), bias));
    const __m256d fi = _mm256_castsi256_pd(_mm256_or_si256(_mm256_and_si256(bits, frac_mask), two52_bits));
    const __m256d f = _mm256_mul_pd(_mm256_sub_pd(fi, two52), frac_scale);
    const __m256d r0 = _mm256_loadu_pd(&cubic[k[0]].c0), r1 = _mm256_loadu_pd(&cubic[k[1]].c0);
    const __m256d r2 = _mm256_loadu_pd(&cubic[k[2]].c0), r3 = _mm256_loadu_pd(&cubic[k[3]].c0);
    const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);
    const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
    const __m256d c0 = _mm256_permute2f128_pd(t0, t2, 0x20), c2 = _mm256_permute2f128_pd(t0, t2, 0x31);
    const __m256d c1 = _mm256_permute2f128_pd(t1, t3, 0x20), c3 = _mm256_permute2f128_pd(t1, t3, 0x31);
    const __m256d h = _mm256_add_pd(c2, _mm256_mul_pd(f, c3));
    const __m256d g = _mm256_add_pd(c1, _mm256_mul_pd(f, h));
    _mm256_storeu_pd(out + i, _mm256_sub_pd(_mm256_add_pd(c0, _mm256_mul_pd(f, g)), bv));
  }
}
#endif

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
