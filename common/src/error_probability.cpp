#include "cas/error_probability.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "cas/fusion.hpp"

namespace cas {
namespace {
constexpr double kKappa = 9.0;           // box half-width in standard deviations
constexpr double kDropPattern = 1e-18;   // patterns less likely than this under both hypotheses
constexpr double kQuadratureTol = 1e-10;
constexpr double kInvSqrt2Pi = 0.39894228040143267794;

// Eq. 9 at a, with the fusion's own function (so ties and saturation agree
// with the decision the base station takes); the saturated value without the
// log1p/exp where both log-sum-exps are 50 nats apart.
double term(const DetectionLogs& d, double a) {
  const double r1 = a + d.log_pd - d.log_1m_pd, r2 = a + d.log_pf - d.log_1m_pf;
  if (r1 > 50 && r2 > 50) return d.log_pd - d.log_pf;
  if (r1 < -50 && r2 < -50) return d.log_1m_pd - d.log_1m_pf;
  return log_lr_received(d, a);
}

struct Gauss {
  const DetectionLogs* d;
  double m, s;
};

// log(e^x - e^y), x > y.
double log_sub_exp(double x, double y) { return x + std::log1p(-std::exp(y - x)); }

double p_above(const Gauss* g, int n, double t);

// Adaptive Simpson of phi(z) P(rest > t - g_0(m + s z)) over z.
double integrand(const Gauss* g, int n, double t, double z) {
  return kInvSqrt2Pi * std::exp(-0.5 * z * z) * p_above(g + 1, n - 1, t - term(*g->d, g->m + g->s * z));
}
double simpson(const Gauss* g, int n, double t, double a, double b, double fa, double fm, double fb, double whole,
               double tol, int depth) {
  const double m = 0.5 * (a + b), lm = 0.5 * (a + m), rm = 0.5 * (m + b);
  const double flm = integrand(g, n, t, lm), frm = integrand(g, n, t, rm);
  const double left = (m - a) / 6 * (fa + 4 * flm + fm), right = (b - m) / 6 * (fm + 4 * frm + fb);
  if (depth <= 0 || std::abs(left + right - whole) <= 15 * tol) return left + right + (left + right - whole) / 15;
  return simpson(g, n, t, a, m, fa, flm, fm, left, tol / 2, depth - 1) +
         simpson(g, n, t, m, b, fm, frm, fb, right, tol / 2, depth - 1);
}

double p_above(const Gauss* g, int n, double t) {
  if (n == 0) return 0.0 > t ? 1.0 : 0.0;
  double lo = 0, hi = 0;
  for (int i = 0; i < n; ++i) lo += term(*g[i].d, g[i].m - kKappa * g[i].s), hi += term(*g[i].d, g[i].m + kKappa * g[i].s);
  if (lo > t) return 1.0;
  if (hi <= t) return 0.0;
  if (n == 1) {
    // g(a) = t at a* = log(e^t (1 - pf) - (1 - pd)) - log(pd - e^t pf); here
    // g(lo) <= t < g(hi) so t lies strictly between the limits of g.
    const DetectionLogs& d = *g->d;
    const double a = log_sub_exp(t + d.log_1m_pf, d.log_1m_pd) - log_sub_exp(d.log_pd, t + d.log_pf);
    return q_function((a - g->m) / g->s);
  }
  const double fa = integrand(g, n, t, -kKappa), fm = integrand(g, n, t, 0.0), fb = integrand(g, n, t, kKappa);
  const double whole = 2 * kKappa / 6 * (fa + 4 * fm + fb);
  return std::clamp(simpson(g, n, t, -kKappa, kKappa, fa, fm, fb, whole, kQuadratureTol, 24), 0.0, 1.0);
}

Gauss gauss_of(const FusedTerm& f, int bit) {
  const double m = 2 * f.snr, s = 2 * std::sqrt(f.snr);
  return {&f.logs, bit ? m : -m, s};
}
}  // namespace

double fused_present_probability(const std::vector<FusedTerm>& terms, const std::vector<int>& bits, double t) {
  std::vector<Gauss> g;
  for (std::size_t i = 0; i < terms.size(); ++i) g.push_back(gauss_of(terms[i], bits[i]));
  return p_above(g.data(), static_cast<int>(g.size()), t);
}

namespace {
// Over all snr >= snr_min, a with bit 1 stays above a_min = min over snr of
// 2 snr - kappa 2 sqrt(snr) (and symmetrically below -a_min with bit 0).
double a_min_of(double snr_min) {
  return snr_min >= kKappa * kKappa / 4 ? 2 * snr_min - 2 * kKappa * std::sqrt(snr_min) : -kKappa * kKappa / 2;
}
}  // namespace

TermBounds term_bounds(const DetectionLogs& d, double snr_min) {
  const double a_min = a_min_of(snr_min);
  TermBounds p;
  p.w1[1] = std::exp(d.log_pd), p.w1[0] = std::exp(d.log_1m_pd);
  // With pi0 = 1/2, pi_f = 1 - pi_d bit for bit (detection_logs): no new exponentials.
  p.w0[1] = d.log_pf == d.log_1m_pd ? p.w1[0] : std::exp(d.log_pf);
  p.w0[0] = d.log_1m_pf == d.log_pd ? p.w1[1] : std::exp(d.log_1m_pf);
  p.lo[1] = term(d, a_min), p.hi[1] = d.log_pd - d.log_pf;
  p.lo[0] = d.log_1m_pd - d.log_1m_pf, p.hi[0] = term(d, -a_min);
  return p;
}

CellErrorProbability fused_error_probability(const std::vector<FusedTerm>& terms, double prior, double t,
                                             double snr_min) {
  thread_local std::vector<PreparedTerm> prepared;
  prepared.clear();
  // Beyond kMaxExactTerms the bounds are not used.
  const bool exact = static_cast<int>(terms.size()) <= kMaxExactTerms;
  for (const FusedTerm& f : terms) prepared.push_back({f, exact ? term_bounds(f.logs, snr_min) : TermBounds{}});
  return prepared_error_probability(prepared, prior, t);
}

CellErrorProbability prepared_error_probability(const std::vector<PreparedTerm>& terms, double prior, double t) {
  const int n = static_cast<int>(terms.size());
  CellErrorProbability out;
  if (n == 0) {
    out.p = 0.0 > t ? 1 - prior : prior;  // the prior's decision
    return out;
  }
  // The sum over bit patterns is exponential in the number of maps fused at
  // the cell: beyond kMaxExactTerms (a large team's crowded cells) the cell
  // gets the s = 1/2 bound of eqs. 10-11 instead, which does not depend on
  // the links (README, "The exact error probability").
  if (n > kMaxExactTerms) {
    double log_b = 0.5 * (std::log(prior) + std::log1p(-prior));
    for (const PreparedTerm& f : terms) {
      const DetectionLogs& d = f.term.logs;
      log_b += log_add_exp(0.5 * (d.log_pd + d.log_pf), 0.5 * (d.log_1m_pd + d.log_1m_pf));
    }
    out.p = std::clamp(std::exp(log_b), 0.0, 1.0);
    out.exact = false;
    return out;
  }
  if (n == 1) {
    // One robot (most cells): the fused decision is the robot's bit whenever
    // g(a_min) > t >= g(-a_min), and the error is that of eq. 8.
    const TermBounds& p = terms[0].bounds;
    if (p.lo[1] > t && p.hi[0] <= t) {  // the usual case
      out.p = std::clamp(prior * p.w1[0] + (1 - prior) * p.w0[1], 0.0, 1.0);
      return out;
    }
    double present[2];
    for (int b = 0; b < 2; ++b) {
      if (p.lo[b] > t) {
        present[b] = 1;
      } else if (p.hi[b] <= t) {
        present[b] = 0;
      } else if (p.w1[b] < kDropPattern && p.w0[b] < kDropPattern) {
        present[b] = 0;
      } else {
        out.snr_free = false;
        const Gauss g = gauss_of(terms[0].term, b);
        present[b] = p_above(&g, 1, t);
      }
    }
    double err = 0;
    for (int b = 0; b < 2; ++b) err += prior * p.w1[b] * (1 - present[b]) + (1 - prior) * p.w0[b] * present[b];
    out.p = std::clamp(err, 0.0, 1.0);
    return out;
  }
  // Depth-first over the bit patterns.
  thread_local std::vector<int> bits;
  bits.assign(static_cast<std::size_t>(n), 0);
  double err = 0;
  struct Frame {
    int i;
    double w1, w0, lo, hi;
  };
  auto visit = [&](auto&& self, const Frame& f) -> void {
    if (f.w1 < kDropPattern && f.w0 < kDropPattern) return;
    if (f.i == n) {
      double present;
      if (f.lo > t) {
        present = 1;
      } else if (f.hi <= t) {
        present = 0;
      } else {
        out.snr_free = false;
        thread_local std::vector<Gauss> g;
        g.clear();
        for (int i = 0; i < n; ++i) g.push_back(gauss_of(terms[static_cast<std::size_t>(i)].term, bits[static_cast<std::size_t>(i)]));
        present = p_above(g.data(), n, t);
      }
      err += prior * f.w1 * (1 - present) + (1 - prior) * f.w0 * present;
      return;
    }
    const TermBounds& p = terms[static_cast<std::size_t>(f.i)].bounds;
    for (int b = 0; b < 2; ++b) {
      bits[static_cast<std::size_t>(f.i)] = b;
      self(self, Frame{f.i + 1, f.w1 * p.w1[b], f.w0 * p.w0[b], f.lo + p.lo[b], f.hi + p.hi[b]});
    }
  };
  visit(visit, Frame{0, 1.0, 1.0, 0.0, 0.0});
  out.p = std::clamp(err, 0.0, 1.0);
  return out;
}

}  // namespace cas
