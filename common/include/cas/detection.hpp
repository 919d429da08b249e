// Sequential detection at a robot and its performance (eqs. 3-8, 11, 16 and
// the KL sensing objective of Sec. IV-B), computed in the log domain so that
// information sums S from 0 to 1e6 and beyond stay finite and accurate.
//
// Notation: S = sum over the instants a cell was sensed of A^2 / sigma^2 (the
// "information"); t = log((1 - pi0) / pi0) the decision threshold of eq. 4/6.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>
#include <memory>
#include <vector>

#include "cas/config.hpp"
#include "cas/grid.hpp"

namespace cas {

// Q(x) = P(N(0, 1) > x) = erfc(x / sqrt 2) / 2.
double q_function(double x);
// log Q(x) for every finite x: erfc in the bulk, log1p(-Q(-x)) for x << 0 and
// a continued fraction for x > 25, where erfc underflows; relative accuracy
// ~1e-15 everywhere (tested).
double log_q(double x);
namespace detail {
// log1p(1) = log 2 as the library computes it at run time (so that the
// shortcut below returns the very double the general formula would).
inline double log1p_of_one() {
  static const double v = [] {
    volatile double one = 1.0;
    return std::log1p(one);
  }();
  return v;
}
}  // namespace detail

// log(e^x + e^y) without overflow; exact when one term is -inf. Equal finite
// terms (eq. 11's two at pi0 = 1/2) skip the exp and log1p of e^0 = 1: the
// same result, bit for bit.
inline double log_add_exp(double x, double y) {
  if (x < y) std::swap(x, y);
  if (y == -std::numeric_limits<double>::infinity()) return x;
  if (x == y && x < std::numeric_limits<double>::infinity()) return x + detail::log1p_of_one();
  return x + std::log1p(std::exp(y - x));
}

// The decision threshold t = log((1 - pi0) / pi0) of eq. 4.
inline double decision_threshold(double prior) { return std::log1p(-prior) - std::log(prior); }

// log pi_d, log(1 - pi_d), log pi_f, log(1 - pi_f) of eq. 7 for information S:
// pi_d = Q((t - S/2)/sqrt S), pi_f = Q((t + S/2)/sqrt S). For S = 0 the decision
// is the prior's: pi_d = pi_f = 1 if t < 0 (pi0 > 1/2), else 0 (ties go to
// "absent", as in the robots' strict test llr > t).
struct DetectionLogs {
  double log_pd, log_1m_pd, log_pf, log_1m_pf;
};
DetectionLogs detection_logs(double S, double t);

// Eq. 8: pi_e = pi0 (1 - pi_d) + (1 - pi0) pi_f.
double local_error_probability(double S, double prior);

// log of the s = 1/2 factor of eq. 11: B = sqrt(pi_d pi_f) + sqrt((1-pi_d)(1-pi_f)).
double log_bhattacharyya(const DetectionLogs& d);

// The information a map carries about a cell, I(S) = -log B(S). With pi0 = 1/2
// it is exactly the paper's KL(pi_d) = -log(2 sqrt(pi_d (1 - pi_d))) (Sec. IV-B);
// for pi0 != 1/2 it is the same Bhattacharyya exponent that eq. 11 sums.
double information(double S, double t);
// dI/du at u = sqrt(S) (for the interpolation table; tested by finite differences).
double information_du(double u, double t);
// The paper's KL(pi_d) computed directly from pi_d (valid for pi_d in (0, 1)).
double kl_from_half(double pd);

// One interval of a cubic Hermite interpolant, in monomial form in the
// interval's own coordinate f in [0, 1): from the values va, vb at its ends
// and the derivatives da, db there (in units of f, i.e. times the width).
struct HermiteCubic {
  double c0, c1, c2, c3;
  static HermiteCubic of(double va, double vb, double da, double db) {
    return {va, da, 3 * (vb - va) - 2 * da - db, 2 * (va - vb) + da + db};
  }
  double operator()(double f) const { return c0 + f * (c1 + f * (c2 + f * c3)); }
  // The largest dp/df on f in [0, 1] (p' is a quadratic: its ends or its
  // vertex), raised by a margin above the rounding of the coefficients' sums.
  double max_slope() const {
    auto slope = [this](double f) { return c1 + f * (2 * c2 + 3 * c3 * f); };
    double hi = std::max(slope(0.0), slope(1.0));
    if (c3 != 0) {
      const double f = -c2 / (3 * c3);
      if (f > 0 && f < 1) hi = std::max(hi, slope(f));
    }
    return hi + 1e-9 * (std::abs(c1) + 2 * std::abs(c2) + 3 * std::abs(c3));
  }
};

// I(S) by cubic Hermite interpolation on a table in S itself: 256 intervals
// on [0, 1), then 128 per octave [2^e, 2^(e+1)) up to S = 4096, the exact
// formula beyond. The octave and the position in it come from the bits of the
// double, so a lookup costs no square root or division (the planner makes
// millions). Absolute error below 1e-9 (tested).
class InformationTable {
 public:
  explicit InformationTable(double t);
  // One table per threshold, built once per process and shared (thread-safe).
  static std::shared_ptr<const InformationTable> shared(double t);
  double operator()(double S) const {
    if (S < 1.0) {
      const double u = S * kLow;
      const int k = static_cast<int>(u);
      return eval(cubic_[k], u - k);
    }
    if (S >= kMax) return information(S, t_);
    std::uint64_t bits;
    std::memcpy(&bits, &S, sizeof bits);
    const std::uint64_t m = bits & ((std::uint64_t{1} << 52) - 1);  // (S / 2^e - 1) * 2^52
    const double f = static_cast<double>(m & ((std::uint64_t{1} << (52 - kOctaveBits)) - 1)) * kFracScale;
    return eval(cubic_[octave_interval(bits)], f);
  }
  // out[i] = (*this)(s + w[i]) - base for i < n, bit for bit: four at a time
  // with AVX2 where the processor has it (the same IEEE operations in each
  // lane, no fused multiply-add), one at a time elsewhere and for arguments
  // outside [1, 4096). out must not overlap w.
  void increments(double s, const double* w, std::size_t n, double base, double* out) const;
  double threshold() const { return t_; }
  // An upper bound on dI/dS over S >= 0 (of the table and of the exact
  // function), with a margin: I(S + w) - I(S) <= w * max_slope().
  double max_slope() const { return max_slope_; }
  // An upper bound on dI/dS over [S, infinity) (the table's intervals from
  // S's on, and the exact function beyond): I(S + w) - I(S) <= w *
  // slope_bound(S) + 1e-8 for w >= 0, as operator() computes both (the 1e-8
  // covers rounding and the join of the table and the formula at 4096).
  double slope_bound(double S) const {
    if (!(S >= 0)) return std::numeric_limits<double>::infinity();
    return S < kMax ? envelope_[interval(S)] : envelope_.back();
  }
  // 1 / slope_bound(S), rounded (for S >= 0).
  double inverse_slope_bound(double S) const {
    return S < kMax ? inverse_envelope_[interval(S)] : inverse_envelope_.back();
  }

 private:
  static constexpr int kLow = 256;        // intervals on [0, 1)
  static constexpr int kOctaveBits = 7;   // 128 intervals per octave
  static constexpr int kPerOctave = 1 << kOctaveBits;
  static constexpr int kOctaves = 12;     // up to 2^12
  static constexpr double kMax = 4096.0;
  static constexpr double kFracScale = 1.0 / static_cast<double>(std::uint64_t{1} << (52 - kOctaveBits));
  using Cubic = HermiteCubic;  // one per interval, Horner evaluation
  static double eval(const Cubic& c, double f) { return c(f); }
  // The interval of S in [1, kMax) from its bits: the octave e (S in [2^e,
  // 2^(e+1))) and the top mantissa bits.
  static int octave_interval(std::uint64_t bits) {
    const int e = static_cast<int>(bits >> 52) - 1023;
    return kLow + e * kPerOctave + static_cast<int>((bits & ((std::uint64_t{1} << 52) - 1)) >> (52 - kOctaveBits));
  }
  // The interval of S in [0, kMax).
  static int interval(double S) {
    if (S < 1.0) return static_cast<int>(S * kLow);
    std::uint64_t bits;
    std::memcpy(&bits, &S, sizeof bits);
    return octave_interval(bits);
  }
  void increments_avx2(double s, const double* w, std::size_t n, double base, double* out) const;
  double t_;
  std::vector<Cubic> cubic_;
  double max_slope_ = 0.0;
  std::vector<double> envelope_;  // per interval: the largest slope from it on; last: beyond kMax
  std::vector<double> inverse_envelope_;
};

// One cell of the sensing disk: offset and its information weight A^2/sigma^2.
struct DiskCell {
  int dx, dy;
  double weight;     // A^2 / sigma^2(d)
  double noise_std;  // sigma(d)
};

// Eq. 16: sigma^2(d) = nu d^2 + epsilon for d < range_m, infinite beyond.
class SensingModel {
 public:
  SensingModel(const SensingConfig& cfg, const Grid& grid);
  const std::vector<DiskCell>& disk() const { return disk_; }
  double A() const { return A_; }
  double noise_variance(double d_m) const { return nu_ * d_m * d_m + epsilon_; }
  // Calls f(cell, disk_cell) for every in-grid cell of the disk around `pose`,
  // in the disk's fixed order.
  template <class F> void for_each(const Grid& g, Cell pose, F&& f) const {
    const int px = g.ix(pose), py = g.iy(pose);
    for (const auto& d : disk_) {
      const int x = px + d.dx, y = py + d.dy;
      if (g.contains(x, y)) f(g.index(x, y), d);
    }
  }

 private:
  double A_, nu_, epsilon_;
  std::vector<DiskCell> disk_;
};

}  // namespace cas
