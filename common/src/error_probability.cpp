#include "cas/error_probability.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iterator>
#include <limits>

#include "cas/fusion.hpp"
#include "cas/simd.hpp"

namespace cas {
namespace {
constexpr double kKappa = 9.0;           // box half-width in standard deviations
constexpr double kDropPattern = 1e-18;   // patterns less likely than this under both hypotheses
constexpr double kQuadratureTol = 1e-10;
// Patterns left undecided by the box (links near the SNR threshold of low
// thresholds) are integrated for up to this many maps; beyond, the nested
// quadrature would cost exponentially and the cell goes to the grid method.
constexpr int kMaxQuadratureTerms = 2;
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

// The inverse of eq. 9: g(a) = x at a = log(e^x (1 - pf) - (1 - pd)) - log(pd -
// e^x pf), for x strictly inside g's range (log((1 - pd)/(1 - pf)), log(pd / pf)).
double term_inverse(const DetectionLogs& d, double x) {
  return log_sub_exp(x + d.log_1m_pf, d.log_1m_pd) - log_sub_exp(d.log_pd, x + d.log_pf);
}

// The error of the prior's decision alone (no map at the cell).
double prior_error(double prior, double t) { return 0.0 > t ? 1 - prior : prior; }

// The least and the greatest sum of g[0..n) over the box.
struct BoxSums {
  double lo = 0, hi = 0;
};
BoxSums box_sums(const Gauss* g, int n) {
  BoxSums b;
  for (int i = 0; i < n; ++i) b.lo += term(*g[i].d, g[i].m - kKappa * g[i].s), b.hi += term(*g[i].d, g[i].m + kKappa * g[i].s);
  return b;
}
// The z where g's term takes the value x, clipped to the box.
double z_where(const Gauss& g, double x) {
  const DetectionLogs& d = *g.d;
  if (!(x > d.log_1m_pd - d.log_1m_pf)) return -kKappa;
  if (!(x < d.log_pd - d.log_pf)) return kKappa;
  return std::clamp((term_inverse(d, x) - g.m) / g.s, -kKappa, kKappa);
}
// P(sum of g[0..n) > t), given their box sums.
double p_above_in(const Gauss* g, int n, double t, const BoxSums& box);

// phi(z) P(rest > t - g_0(m + s z)): the integrand over robot 0's z (the
// rest's box sums computed once per integral).
double integrand(const Gauss* g, int n, double t, double z, const BoxSums& rest) {
  return kInvSqrt2Pi * std::exp(-0.5 * z * z) * p_above_in(g + 1, n - 1, t - term(*g->d, g->m + g->s * z), rest);
}

// Globally adaptive Gauss-Kronrod (7 and 15 points, QUADPACK's nodes and
// weights) of the integrand over [a, b]: the interval whose two rules differ
// most is halved until the differences add up to at most tol (|K15 - G7|
// bounds G7's error, so K15's is far smaller). The integrand is smooth
// between the split points p_above integrates between: a few intervals
// suffice where adaptive Simpson needed thousands of evaluations.
constexpr double kKronrodX[8] = {0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
                                 0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
                                 0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
                                 0.207784955007898467600689403773245, 0.0};
constexpr double kKronrodW[8] = {0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
                                 0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
                                 0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
                                 0.204432940075298892414161999234649, 0.209482141084727828012999174891714};
constexpr double kGaussW[4] = {0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
                               0.381830050505118944950369775488975, 0.417959183673469387755102040816327};
constexpr int kMaxPanels = 256;
struct Panel {
  double a, b, k, err;
};
template <class F>
Panel kronrod_panel(const F& f, double a, double b) {
  const double c = 0.5 * (a + b), h = 0.5 * (b - a);
  const double fc = f(c);
  double k = kKronrodW[7] * fc, gs = kGaussW[3] * fc;
  for (int j = 0; j < 7; ++j) {
    const double x = h * kKronrodX[j];
    const double fx = f(c - x) + f(c + x);
    k += kKronrodW[j] * fx;
    if (j % 2 == 1) gs += kGaussW[j / 2] * fx;
  }
  return {a, b, k * h, std::abs(k - gs) * h};
}
// The integral of f over [a, b] to tol.
template <class F>
double kronrod(const F& f, double a, double b, double tol) {
  Panel panels[kMaxPanels];
  int count = 1;
  panels[0] = kronrod_panel(f, a, b);
  for (;;) {
    int worst = 0;
    double err = 0;
    for (int i = 0; i < count; ++i) {
      err += panels[i].err;
      if (panels[i].err > panels[worst].err) worst = i;
    }
    if (err <= tol || count == kMaxPanels) break;
    const Panel p = panels[worst];
    const double m = 0.5 * (p.a + p.b);
    panels[worst] = kronrod_panel(f, p.a, m);
    panels[count++] = kronrod_panel(f, m, p.b);
  }
  // Summed in order of position, whatever the order of the splits.
  std::sort(panels, panels + count, [](const Panel& x, const Panel& y) { return x.a < y.a; });
  double sum = 0;
  for (int i = 0; i < count; ++i) sum += panels[i].k;
  return sum;
}
// Over robot 0's z, the rest's probability (its box sums computed once).
double kronrod(const Gauss* g, int n, double t, double a, double b, double tol) {
  const BoxSums rest = box_sums(g + 1, n - 1);
  return kronrod([&](double z) { return integrand(g, n, t, z, rest); }, a, b, tol);
}

double p_above(const Gauss* g, int n, double t) { return p_above_in(g, n, t, box_sums(g, n)); }

double p_above_in(const Gauss* g, int n, double t, const BoxSums& box) {
  if (n == 0) return 0.0 > t ? 1.0 : 0.0;
  const double lo = box.lo, hi = box.hi;
  if (lo > t) return 1.0;
  if (hi <= t) return 0.0;
  if (n == 1) {
    // Here g(lo) <= t < g(hi), so t lies strictly between the limits of g.
    return q_function((term_inverse(*g->d, t) - g->m) / g->s);
  }
  // Over robot 0's a = m + s z: the others' probability is 1 where g_0(a) >
  // t - (their least sum) and 0 where g_0(a) <= t - (their greatest), so
  // the quadrature runs only between those two points (z_lo, z_hi) and the
  // part above z_hi is a Gaussian tail in closed form. (Across the whole box
  // the integrand would be nearly a step, which adaptive Simpson misses by a
  // few 1e-9.)
  const double rest_lo = lo - term(*g->d, g->m - kKappa * g->s), rest_hi = hi - term(*g->d, g->m + kKappa * g->s);
  const double z_lo = z_where(*g, t - rest_hi), z_hi = z_where(*g, t - rest_lo);
  double p = q_function(z_hi) - q_function(kKappa);
  if (z_hi > z_lo) p += kronrod(g, n, t, z_lo, z_hi, kQuadratureTol);
  return std::clamp(p, 0.0, 1.0);
}

// A link at snr >= kNoiselessSnr counts as noiseless (error_probability.hpp).
bool noiseless(const FusedTerm& f) { return f.snr >= kNoiselessSnr; }
// Eq. 9's limit for bit b: the map's own log ratio, what a noiseless link delivers.
double bit_value(const DetectionLogs& d, int b) { return b ? d.log_pd - d.log_pf : d.log_1m_pd - d.log_1m_pf; }

Gauss gauss_of(const FusedTerm& f, int bit) {
  const double m = 2 * f.snr, s = 2 * std::sqrt(f.snr);
  return {&f.logs, bit ? m : -m, s};
}

// The grid method. The fused sum S = sum_i g_i(a_i) is the exact log
// likelihood ratio of everything the base station received at the cell
// (eq. 9 is each link's exact LLR), so an outcome whose sum is S errs with
// probability min(pi0 p1, (1 - pi0) p0) = (1 - pi0) p0 min(1, e^(S - t)),
// p1, p0 its probabilities with and without a target. Each term's value is
// binned on a grid of step h (bin k holds the values in [k h, (k + 1) h))
// and the distribution of the binned sum convolved term by term, keeping in
// each bin both hypotheses' masses and the least and greatest true sum of
// the outcomes in it, exactly. A bin wholly on one side of t contributes its
// error exactly; a bin across t is bounded by the identity above, so the
// bracket's width is the mass of the bins across t times e^(their width) - 1
// (second order). Where the links' SNR is left open (snr_free), a bit's value
// is anywhere in the interval [lo_b, hi_b] eq. 9 can take over snr >=
// snr_min; otherwise the link's own a ~ N(+-m, s) spreads it over bins by
// the Gaussian CDF at the inverse of eq. 9. Bins decided whatever the
// remaining terms add are folded in as soon as that is so, and bins below
// 1e-24 under both hypotheses dropped (their error added to the upper end).
//
// An SNR-free bin holds bit patterns u, not outcomes: the noise of each
// pattern's outcomes is left open, so the identity above does not bound it.
// A pattern's own ratio is exact, though: pi0 P(u | target) / ((1 - pi0)
// P(u | none)) = e^(s_u - t), with s_u its sum of the bits' log ratios (an
// end of each bit's interval, so s_u is in the bin's range), and its error is
// somewhere between the least and the greatest of its two masses, as the
// noise decides: exactly the least where the pattern's whole range is on one
// side of t. A pattern's range is at most w wide (w: the sum over the terms
// of their bits' widest range), and only one whose range holds t can go the
// other way, with |s_u - t| <= w: its greater mass is at most e^w times its
// least. So a bin across t is bounded from above by e^w times the bound of
// outcomes, and by its greater masses (a + b, and the ratios at its ends):
// at the kept SNRs w is tiny and the bracket as tight as for outcomes; on
// soft links it is wide, and the SNR-dependent grid serves.
struct Bracket {
  double lo = 0, hi = 0;
  // w < 0: the bin is a set of outcomes (the SNR-dependent grid); else of
  // bit patterns whose ranges are at most w wide (the SNR-free one).
  void add(double m1, double m0, double s_lo, double s_hi, double prior, double t, double w) {
    const double a = prior * m1, b = (1 - prior) * m0;  // the error if "absent" / if "present"
    if (s_lo > t) {
      lo += b, hi += b;
    } else if (s_hi <= t) {
      lo += a, hi += a;
    } else {
      // Both: sum min(a_u, b_u) >= these, each pattern or outcome having
      // a_u / b_u = e^(s_u - t) with s_u in [s_lo, s_hi].
      lo += std::max(b * std::exp(std::min(0.0, s_lo - t)), a * std::exp(std::min(0.0, t - s_hi)));
      // An outcome errs with exactly min(a_u, b_u).
      const double least = std::min({a, b, b * std::exp(std::min(0.0, s_hi - t)), a * std::exp(std::min(0.0, t - s_lo))});
      if (w < 0)
        hi += least;
      else  // a pattern with at most max(a_u, b_u) <= e^w min(a_u, b_u)
        hi += std::min({least * std::exp(w), a + b, b * std::exp(std::max(0.0, s_hi - t)),
                        a * std::exp(std::max(0.0, t - s_lo))});
    }
  }
};

struct GridBin {
  double m1, m0;  // probability with and without a target
  double lo, hi;  // the range of the true values (+inf, -inf when empty)
};
struct GridEntry {
  std::int64_t k;
  GridBin v;
};
struct GridTerm {
  std::vector<GridEntry> entries;  // by k, one per k
  std::int64_t kmin = 0, kmax = 0;
  double vmin = 0, vmax = 0;  // the range of the term's true value
  double width = 0;           // SNR-free: the widest range of one bit's value
};

// The live bins of the convolution, one array per field: a term's entry
// meets four consecutive bins in one AVX2 register of each.
struct GridBins {
  std::vector<double> m1, m0, lo, hi;
  void assign_empty(std::size_t n) {
    m1.assign(n, 0.0), m0.assign(n, 0.0), lo.assign(n, std::numeric_limits<double>::infinity()),
        hi.assign(n, -std::numeric_limits<double>::infinity());
  }
  GridBin at(std::size_t j) const { return {m1[j], m0[j], lo[j], hi[j]}; }
  void swap(GridBins& o) { m1.swap(o.m1), m0.swap(o.m0), lo.swap(o.lo), hi.swap(o.hi); }
};

// Bins y[j] (j < width, from y0) meet entry e times bins x[j] (from x0): the
// masses' products added, the ranges' sums' least and greatest kept. The
// AVX2 lanes compute the scalar loop's operations bin by bin (min_pd(v, y)
// is std::min(y, v), max_pd(v, y) is std::max(y, v)), so the same doubles.
void convolve_scalar(const GridBin& e, const GridBins& x, std::size_t x0, GridBins& y, std::size_t y0, std::size_t width) {
  const double *xm1 = x.m1.data() + x0, *xm0 = x.m0.data() + x0, *xlo = x.lo.data() + x0, *xhi = x.hi.data() + x0;
  double *ym1 = y.m1.data() + y0, *ym0 = y.m0.data() + y0, *ylo = y.lo.data() + y0, *yhi = y.hi.data() + y0;
  for (std::size_t j = 0; j < width; ++j) {
    ym1[j] += e.m1 * xm1[j], ym0[j] += e.m0 * xm0[j];
    ylo[j] = std::min(ylo[j], xlo[j] + e.lo), yhi[j] = std::max(yhi[j], xhi[j] + e.hi);
  }
}
#ifdef CAS_AVX2_PATH
__attribute__((target("avx2"))) void convolve_avx2(const GridBin& e, const GridBins& x, std::size_t x0, GridBins& y,
                                                   std::size_t y0, std::size_t width) {
  const double *xm1 = x.m1.data() + x0, *xm0 = x.m0.data() + x0, *xlo = x.lo.data() + x0, *xhi = x.hi.data() + x0;
  double *ym1 = y.m1.data() + y0, *ym0 = y.m0.data() + y0, *ylo = y.lo.data() + y0, *yhi = y.hi.data() + y0;
  const __m256d em1 = _mm256_set1_pd(e.m1), em0 = _mm256_set1_pd(e.m0), elo = _mm256_set1_pd(e.lo),
                ehi = _mm256_set1_pd(e.hi);
  std::size_t j = 0;
  for (; j + 4 <= width; j += 4) {
    _mm256_storeu_pd(ym1 + j, _mm256_add_pd(_mm256_loadu_pd(ym1 + j), _mm256_mul_pd(em1, _mm256_loadu_pd(xm1 + j))));
    _mm256_storeu_pd(ym0 + j, _mm256_add_pd(_mm256_loadu_pd(ym0 + j), _mm256_mul_pd(em0, _mm256_loadu_pd(xm0 + j))));
    _mm256_storeu_pd(ylo + j, _mm256_min_pd(_mm256_add_pd(_mm256_loadu_pd(xlo + j), elo), _mm256_loadu_pd(ylo + j)));
    _mm256_storeu_pd(yhi + j, _mm256_max_pd(_mm256_add_pd(_mm256_loadu_pd(xhi + j), ehi), _mm256_loadu_pd(yhi + j)));
  }
  for (; j < width; ++j) {
    ym1[j] += e.m1 * xm1[j], ym0[j] += e.m0 * xm0[j];
    ylo[j] = std::min(ylo[j], xlo[j] + e.lo), yhi[j] = std::max(yhi[j], xhi[j] + e.hi);
  }
}
// Four entries of consecutive k at once, each bin of y loaded and stored
// once for the four: bin y0 + r meets e[b] times x[r - b], for b = 0..3 in
// that order (the order of four calls of convolve_avx2). x is padded with
// kPad neutral bins on each side (masses 0, ranges +inf / -inf), whose
// products add +0 and whose sums leave the least and greatest as they were
// (a NaN from inf - inf too: min_pd and max_pd then return y), so every
// entry runs over the block's whole range [0, width + 3).
constexpr std::size_t kPad = 3;
__attribute__((target("avx2"))) void convolve4_avx2(const GridBin* e, const GridBins& xp, GridBins& y, std::size_t y0,
                                                    std::size_t width) {
  double *ym1 = y.m1.data() + y0, *ym0 = y.m0.data() + y0, *ylo = y.lo.data() + y0, *yhi = y.hi.data() + y0;
  const double *xm1 = xp.m1.data() + kPad, *xm0 = xp.m0.data() + kPad, *xlo = xp.lo.data() + kPad,
               *xhi = xp.hi.data() + kPad;
  const std::size_t n = width + 3;
  std::size_t r = 0;
  for (; r + 4 <= n; r += 4) {
    __m256d m1 = _mm256_loadu_pd(ym1 + r), m0 = _mm256_loadu_pd(ym0 + r), lo = _mm256_loadu_pd(ylo + r),
            hi = _mm256_loadu_pd(yhi + r);
    for (std::size_t b = 0; b < 4; ++b) {
      const std::ptrdiff_t at = static_cast<std::ptrdiff_t>(r) - static_cast<std::ptrdiff_t>(b);  // >= -kPad: the padding
      m1 = _mm256_add_pd(m1, _mm256_mul_pd(_mm256_set1_pd(e[b].m1), _mm256_loadu_pd(xm1 + at)));
      m0 = _mm256_add_pd(m0, _mm256_mul_pd(_mm256_set1_pd(e[b].m0), _mm256_loadu_pd(xm0 + at)));
      lo = _mm256_min_pd(_mm256_add_pd(_mm256_loadu_pd(xlo + at), _mm256_set1_pd(e[b].lo)), lo);
      hi = _mm256_max_pd(_mm256_add_pd(_mm256_loadu_pd(xhi + at), _mm256_set1_pd(e[b].hi)), hi);
    }
    _mm256_storeu_pd(ym1 + r, m1), _mm256_storeu_pd(ym0 + r, m0), _mm256_storeu_pd(ylo + r, lo),
        _mm256_storeu_pd(yhi + r, hi);
  }
  for (; r < n; ++r)
    for (std::size_t b = 0; b < 4; ++b) {
      const std::ptrdiff_t at = static_cast<std::ptrdiff_t>(r) - static_cast<std::ptrdiff_t>(b);
      ym1[r] += e[b].m1 * xm1[at], ym0[r] += e[b].m0 * xm0[at];
      ylo[r] = std::min(ylo[r], xlo[at] + e[b].lo), yhi[r] = std::max(yhi[r], xhi[at] + e[b].hi);
    }
}
#endif

constexpr double kGridDrop = 1e-24;
constexpr double kGridFirstBins = 32, kGridMaxBins = 1 << 20;  // bins over the terms' extent
constexpr double kGridTolerance = 1e-8;                        // the half-width sought
constexpr std::int64_t kGridWork = 5'000'000;                 // bins x entries per bracket
constexpr double kTailMass = 1.1285884059538425e-19;           // Q(9): a beyond m +- 9 s, per bit
constexpr double kInf = std::numeric_limits<double>::infinity();

void grid_term(const PreparedTerm& pt, double h, bool snr_free, GridTerm& out, double& tails) {
  const TermBounds& p = pt.bounds;
  const DetectionLogs& d = pt.term.logs;
  out.entries.clear();
  out.vmin = kInf, out.vmax = -kInf;
  out.width = 0;
  auto bin_of = [h](double v) { return static_cast<std::int64_t>(std::floor(v / h)); };
  // The inverse of eq. 9 at a bin's upper edge does not depend on the bit:
  // computed once for both bits' boxes (they overlap at low SNR).
  thread_local std::vector<double> inverse;
  std::int64_t inv_k0 = 0, inv_k1 = 0;  // inverse[k - inv_k0] for k in [inv_k0, inv_k1): computed
  thread_local std::vector<GridEntry> run[2];  // each bit's entries, by k
  for (int b = 0; b < 2; ++b) {
    run[b].clear();
    if (p.w1[b] == 0 && p.w0[b] == 0) continue;
    if (!std::isinf(pt.term.snr)) tails += 2 * kTailMass * std::max(p.w1[b], p.w0[b]);
    if (snr_free) {
      run[b].push_back({bin_of(p.lo[b]), {p.w1[b], p.w0[b], p.lo[b], p.hi[b]}});
      out.width = std::max(out.width, p.hi[b] - p.lo[b]);
      out.vmin = std::min(out.vmin, p.lo[b]), out.vmax = std::max(out.vmax, p.hi[b]);
      continue;
    }
    if (std::isinf(pt.term.snr)) {  // a noiseless link (hard_terms): the bit's own value, exactly
      const double v = bit_value(d, b);
      out.vmin = std::min(out.vmin, v), out.vmax = std::max(out.vmax, v);
      run[b].push_back({bin_of(v), {p.w1[b], p.w0[b], v, v}});
      continue;
    }
    const Gauss g = gauss_of(pt.term, b);
    const double gl = term(d, g.m - kKappa * g.s), gu = term(d, g.m + kKappa * g.s);
    out.vmin = std::min(out.vmin, gl), out.vmax = std::max(out.vmax, gu);
    const std::int64_t k0 = bin_of(gl), k1 = bin_of(gu);
    if (k1 > k0) {  // the edges (k + 1) h for k in [k0, k1)
      if (inv_k1 <= inv_k0) inv_k0 = inv_k1 = k0;
      const std::int64_t lo = std::min(k0, inv_k0), hi = std::max(k1, inv_k1);
      if (lo < inv_k0 || hi > inv_k1) {
        thread_local std::vector<double> grown;
        grown.resize(static_cast<std::size_t>(hi - lo));
        for (std::int64_t k = lo; k < hi; ++k)
          grown[static_cast<std::size_t>(k - lo)] =
              k >= inv_k0 && k < inv_k1 ? inverse[static_cast<std::size_t>(k - inv_k0)]
                                        : term_inverse(d, static_cast<double>(k + 1) * h);
        inverse.swap(grown);
        inv_k0 = lo, inv_k1 = hi;
      }
    }
    double below = 0;  // P(value below the bin | bit), from the box's lower end
    for (std::int64_t k = k0; k <= k1; ++k) {
      double next = 1;
      const double x = static_cast<double>(k + 1) * h;
      if (k < k1) {
        next = q_function((g.m - inverse[static_cast<std::size_t>(k - inv_k0)]) / g.s);  // Phi(z) = Q(-z); x inside g's range
        if (!(next >= below)) next = below;  // monotone, and no NaN at g's limits
      }
      const double mass = next - below;
      below = next;
      if (mass > 0)
        run[b].push_back(
            {k, {p.w1[b] * mass, p.w0[b] * mass, std::max(gl, static_cast<double>(k) * h), std::min(gu, x)}});
    }
  }
  // In order of k (the two bits' runs may interleave), equal k merged (the
  // sums, least and greatest of two: the same whichever comes first).
  std::merge(run[0].begin(), run[0].end(), run[1].begin(), run[1].end(), std::back_inserter(out.entries),
             [](const GridEntry& x, const GridEntry& y) { return x.k < y.k; });
  std::size_t m = 0;
  for (const GridEntry& e : out.entries) {
    if (m > 0 && out.entries[m - 1].k == e.k) {
      GridBin& v = out.entries[m - 1].v;
      v.m1 += e.v.m1, v.m0 += e.v.m0, v.lo = std::min(v.lo, e.v.lo), v.hi = std::max(v.hi, e.v.hi);
    } else {
      out.entries[m++] = e;
    }
  }
  out.entries.resize(m);
  if (m == 0) out.entries.push_back({0, {0, 0, 0, 0}}), out.vmin = out.vmax = 0;
  out.kmin = out.entries.front().k, out.kmax = out.entries.back().k;
}

struct GridResult {
  double lo = 0, hi = 1;
  std::int64_t work = 0;  // entries x live bins convolved
};

GridResult grid_bracket(const std::vector<PreparedTerm>& terms, double prior, double t, double h, bool snr_free) {
  const std::size_t n = terms.size();
  thread_local std::vector<GridTerm> gt;
  gt.resize(n);
  double tails = 0, scale = std::abs(t);
  for (std::size_t i = 0; i < n; ++i) {
    grid_term(terms[i], h, snr_free, gt[i], tails);
    scale += std::max(std::abs(gt[i].vmin), std::abs(gt[i].vmax));
  }
  // The rounding of the sums of doubles, kept out of the decisions.
  const double eps = 1e-13 * scale;
  // rest_lo[i], rest_hi[i]: the range of the true sum of terms i..n-1.
  thread_local std::vector<double> rest_lo, rest_hi;
  rest_lo.assign(n + 1, 0.0), rest_hi.assign(n + 1, 0.0);
  for (std::size_t i = n; i-- > 0;) rest_lo[i] = rest_lo[i + 1] + gt[i].vmin, rest_hi[i] = rest_hi[i + 1] + gt[i].vmax;

  Bracket br;
  GridResult out;
  thread_local GridBins cur, next;
  cur.assign_empty(1);
  cur.m1[0] = cur.m0[0] = 1, cur.lo[0] = cur.hi[0] = 0;
  std::ptrdiff_t first = 0, last = 0;  // the live bins, none when first > last
  double dropped = 0;
#ifdef CAS_AVX2_PATH
  const bool avx2 = avx2_paths();
  const auto convolve = avx2 ? convolve_avx2 : convolve_scalar;
#else
  const auto convolve = convolve_scalar;
#endif
  for (std::size_t i = 0; i < n && first <= last; ++i) {
    const GridTerm& g = gt[i];
    const std::ptrdiff_t width = last - first + 1, grow = static_cast<std::ptrdiff_t>(g.kmax - g.kmin);
    next.assign_empty(static_cast<std::size_t>(width + grow));
    std::size_t j = 0;
    const std::size_t entries = g.entries.size();
#ifdef CAS_AVX2_PATH
    if (avx2 && entries >= 4) {
      // The live bins padded for convolve4_avx2.
      thread_local GridBins padded;
      const auto w = static_cast<std::size_t>(width);
      padded.assign_empty(w + 2 * kPad);
      for (std::size_t b = 0; b < w; ++b) {
        const std::size_t from = static_cast<std::size_t>(first) + b;
        padded.m1[kPad + b] = cur.m1[from], padded.m0[kPad + b] = cur.m0[from];
        padded.lo[kPad + b] = cur.lo[from], padded.hi[kPad + b] = cur.hi[from];
      }
      GridBin block[4];
      while (j < entries) {
        const GridEntry* e = &g.entries[j];
        if (j + 4 <= entries && e[3].k - e[0].k == 3) {
          for (int b = 0; b < 4; ++b) block[b] = e[b].v;
          convolve4_avx2(block, padded, next, static_cast<std::size_t>(e[0].k - g.kmin), w);
          j += 4;
        } else {  // a gap in k: this entry alone
          convolve_avx2(e->v, cur, static_cast<std::size_t>(first), next, static_cast<std::size_t>(e->k - g.kmin), w);
          ++j;
        }
      }
    }
#endif
    for (; j < entries; ++j) {
      const GridEntry& e = g.entries[j];
      convolve(e.v, cur, static_cast<std::size_t>(first), next, static_cast<std::size_t>(e.k - g.kmin),
               static_cast<std::size_t>(width));
    }
    out.work += static_cast<std::int64_t>(width) * static_cast<std::int64_t>(g.entries.size());
    cur.swap(next);
    first = 0, last = width + grow - 1;
    // Fold in the bins decided whatever terms i+1.. add (at the top: present
    // even if they all take their least value; at the bottom: absent even if
    // they all take their greatest), and drop the negligible ones at the ends.
    const double r_lo = rest_lo[i + 1], r_hi = rest_hi[i + 1];
    auto settle = [&](const GridBin& b) {
      if (b.m1 == 0 && b.m0 == 0) return true;
      if (b.lo + r_lo > t + eps) return br.add(b.m1, b.m0, kInf, kInf, prior, t, -1), true;
      if (b.hi + r_hi <= t - eps) return br.add(b.m1, b.m0, -kInf, -kInf, prior, t, -1), true;
      if (std::max(b.m1, b.m0) < kGridDrop)  // at most min (outcomes) or max (patterns) of its two errors
        return dropped += snr_free ? std::max(prior * b.m1, (1 - prior) * b.m0) : std::min(prior * b.m1, (1 - prior) * b.m0), true;
      return false;
    };
    while (first <= last && settle(cur.at(static_cast<std::size_t>(last)))) --last;
    while (first <= last && settle(cur.at(static_cast<std::size_t>(first)))) ++first;
  }
  // SNR-free: no bit pattern's range is wider than the sum of the terms'
  // widest (plus the rounding of its ends).
  double w = -1;
  if (snr_free) {
    w = 2 * eps;
    for (const GridTerm& g : gt) w += g.width;
  }
  for (std::ptrdiff_t j = first; j <= last; ++j) {
    const GridBin b = cur.at(static_cast<std::size_t>(j));
    if (b.m1 != 0 || b.m0 != 0) br.add(b.m1, b.m0, b.lo - eps, b.hi + eps, prior, t, w);
  }
  // The outcomes beyond the links' +-9 s boxes are counted in the end bins,
  // whose ranges leave them out: their mass is taken off the lower end too.
  out.lo = std::clamp(br.lo - tails, 0.0, 1.0);
  out.hi = std::clamp(br.hi + dropped + tails, 0.0, 1.0);
  return out;
}
}  // namespace

CellErrorProbability grid_error_probability(const std::vector<PreparedTerm>& all, double prior, double t) {
  // A map with pi_d = pi_f at the cell (no information: S = 0) adds exactly 0
  // to the fused sum whatever it received; left out.
  thread_local std::vector<PreparedTerm> terms;
  terms.clear();
  for (const PreparedTerm& pt : all) {
    const DetectionLogs& d = pt.term.logs;
    if (!(d.log_pd == d.log_pf && d.log_1m_pd == d.log_1m_pf)) terms.push_back(pt);
  }
  if (terms.empty()) {
    CellErrorProbability out;
    out.p = prior_error(prior, t);
    out.exact = false;
    return out;
  }
  // The grid's extent: the sum of the terms' ranges (over snr >= snr_min).
  double extent = 0, open = 0;
  for (const PreparedTerm& pt : terms) {
    const TermBounds& p = pt.bounds;
    extent += std::max(p.hi[0], p.hi[1]) - std::min(p.lo[0], p.lo[1]);
    open = std::max({open, p.hi[0] - p.lo[0], p.hi[1] - p.lo[1]});
  }
  if (!(extent > 0)) extent = 1;
  CellErrorProbability out;
  GridResult best;
  // Each refinement multiplies the work by 4 with the SNR-free terms (two
  // entries each) and by 16 with the links' distributions (spread over bins
  // in proportion to the grid): refined while the next grid stays within
  // kGridWork.
  std::int64_t free_work = 0, snr_work = 0;
  for (double bins = kGridFirstBins; bins <= kGridMaxBins; bins *= 4) {
    const double h = extent / bins;
    GridResult r = grid_bracket(terms, prior, t, h, true);
    free_work = r.work;
    bool free = true;
    // Where the links' SNR leaves a term more open than a bin, the
    // SNR-dependent distributions can narrow the bracket.
    const bool wide = r.hi - r.lo > 2 * kGridTolerance && open > h;
    if (wide && snr_work * 16 <= kGridWork) {
      const GridResult s = grid_bracket(terms, prior, t, h, false);
      snr_work = s.work;
      if (s.hi - s.lo < r.hi - r.lo) r = s, free = false;
    }
    const bool improved = r.hi - r.lo < best.hi - best.lo;
    if (improved) best = r, out.snr_free = free;
    if (best.hi - best.lo <= 2 * kGridTolerance || free_work * 4 > kGridWork) break;
    // The SNR-dependent grid's budget spent: the SNR-free one refines on
    // only while it is the best bracket (on soft links its bins across t
    // weigh e^w times their least mass, and finer bins do not narrow that).
    if (wide && snr_work * 16 > kGridWork && !improved) break;
  }
  out.p = 0.5 * (best.lo + best.hi);
  out.halfwidth = 0.5 * (best.hi - best.lo);
  out.exact = false;
  return out;
}

namespace {
// The grid for a cell of 3+ soft links: its noiseless links (snr >=
// kNoiselessSnr) enter as their bits' exact values (snr = inf in grid_term,
// bounds of width 0), and the bracket widened by Q(9) for each of them (a
// noiseless link errs less, and at most Q(sqrt snr) less: error_probability.hpp).
CellErrorProbability grid_with_noiseless_links(const std::vector<PreparedTerm>& terms, double prior, double t) {
  thread_local std::vector<PreparedTerm> reduced;
  reduced.assign(terms.begin(), terms.end());
  int fixed = 0;
  for (PreparedTerm& pt : reduced) {
    if (!noiseless(pt.term)) continue;
    ++fixed;
    pt.term.snr = std::numeric_limits<double>::infinity();
    for (int b = 0; b < 2; ++b) pt.bounds.lo[b] = pt.bounds.hi[b] = bit_value(pt.term.logs, b);
  }
  CellErrorProbability out = grid_error_probability(reduced, prior, t);
  const double widen = 0.5 * fixed * kTailMass;
  out.p = std::min(out.p + widen, 1.0), out.halfwidth += widen;
  return out;
}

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
  for (const FusedTerm& f : terms) prepared.push_back({f, term_bounds(f.logs, snr_min)});
  return prepared_error_probability(prepared, prior, t);
}

namespace {
// Two maps on soft links with a pattern the bounds leave open: over the
// lower-SNR (outer) link's z, for each of its bits, the two patterns of the
// other link's bits in one integral. (With the lower-SNR link outside, the
// integrand's features, where the other's probability moves over about
// s_inner / s_outer in z, are wider than 1 and a few Kronrod panels
// suffice; the other order needs ten or more bisections.) They share the outer term and the
// inverse of eq. 9 of the inner one at t - g_outer, and the integrand is
// each pattern's probability of "present" times its share of the error,
// (1 - pi0) w0 - pi0 w1, so its tolerance is the cell's: kQuadratureTol per
// outer bit. Each pattern's own part is as p_above_in's: 0 below its z_lo,
// 1 above its z_hi (the tail in closed form above the patterns' greatest).
CellErrorProbability two_soft_links(const std::vector<PreparedTerm>& terms, double prior, double t) {
  CellErrorProbability out;
  out.snr_free = false;
  const bool swap = gauss_of(terms[0].term, 1).s > gauss_of(terms[1].term, 1).s;
  const FusedTerm &outer = terms[swap ? 1 : 0].term, &inner = terms[swap ? 0 : 1].term;
  const TermBounds &p0 = terms[0].bounds, &p1 = terms[1].bounds;
  double err = 0;
  for (int bo = 0; bo < 2; ++bo) {
    const Gauss go = gauss_of(outer, bo);
    const double go_lo = term(*go.d, go.m - kKappa * go.s), go_hi = term(*go.d, go.m + kKappa * go.s);
    struct Open {
      Gauss g;
      double lo, hi, share;  // the inner term at its box's ends; (1 - pi0) w0 - pi0 w1
    };
    Open open[2];
    int count = 0;
    double z_lo = kKappa, z_hi = -kKappa;
    for (int bn = 0; bn < 2; ++bn) {
      const int b0 = swap ? bn : bo, b1 = swap ? bo : bn;
      const double w1 = p0.w1[b0] * p1.w1[b1], w0 = p0.w0[b0] * p1.w0[b1];
      if (w1 < kDropPattern && w0 < kDropPattern) continue;
      err += prior * w1;  // the error if "absent"; "present" adds its share
      const double share = (1 - prior) * w0 - prior * w1;
      if (p0.lo[b0] + p1.lo[b1] > t) {
        err += share;
        continue;
      }
      if (p0.hi[b0] + p1.hi[b1] <= t) continue;
      const Gauss gi = gauss_of(inner, bn);
      const double lo = term(*gi.d, gi.m - kKappa * gi.s), hi = term(*gi.d, gi.m + kKappa * gi.s);
      if (go_lo + lo > t) {  // decided inside the links' own boxes
        err += share;
        continue;
      }
      if (go_hi + hi <= t) continue;
      open[count++] = {gi, lo, hi, share};
      z_lo = std::min(z_lo, z_where(go, t - hi)), z_hi = std::max(z_hi, z_where(go, t - lo));
    }
    if (count == 0) continue;
    const double tail = q_function(z_hi) - q_function(kKappa);
    for (int k = 0; k < count; ++k) err += open[k].share * tail;
    if (!(z_hi > z_lo)) continue;
    auto f = [&](double z) {
      const double y = t - term(*go.d, go.m + go.s * z);
      double a = 0, sum = 0;
      bool inverted = false;
      for (int k = 0; k < count; ++k) {
        const Open& o = open[k];
        double present;
        if (o.lo > y) {
          present = 1;
        } else if (o.hi <= y) {
          present = 0;
        } else {
          if (!inverted) a = term_inverse(inner.logs, y), inverted = true;
          present = q_function((a - o.g.m) / o.g.s);
        }
        sum += o.share * present;
      }
      return kInvSqrt2Pi * std::exp(-0.5 * z * z) * sum;
    };
    err += kronrod(f, z_lo, z_hi, kQuadratureTol);
  }
  out.p = std::clamp(err, 0.0, 1.0);
  return out;
}
}  // namespace

CellErrorProbability prepared_error_probability(const std::vector<PreparedTerm>& terms, double prior, double t) {
  const int n = static_cast<int>(terms.size());
  CellErrorProbability out;
  if (n == 0) {
    out.p = prior_error(prior, t);
    return out;
  }
  // The sum over bit patterns is exponential in the number of maps fused at
  // the cell: beyond kMaxExactTerms (a large team's crowded cells) the
  // distribution of the fused sum is convolved on a grid instead.
  if (n > kMaxExactTerms) return grid_error_probability(terms, prior, t);
  if (n == 1) {
    // One robot (most cells): the fused decision is the robot's bit whenever
    // g(a_min) > t >= g(-a_min), and the error is that of eq. 8.
    const TermBounds& p = terms[0].bounds;
    if (single_map_error_probability(p, prior, t, out.p)) return out;  // the usual case
    double present[2];
    for (int b = 0; b < 2; ++b) {
      if (p.lo[b] > t) {
        present[b] = 1;
      } else if (p.hi[b] <= t) {
        present[b] = 0;
      } else if (p.w1[b] < kDropPattern && p.w0[b] < kDropPattern) {
        present[b] = 0;
      } else if (noiseless(terms[0].term)) {
        out.snr_free = false;
        present[b] = bit_value(terms[0].term.logs, b) > t ? 1 : 0;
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
  if (n <= 3) {
    // Two or three maps, every pattern decided whatever the links' SNR (the
    // usual case): the depth-first sum below, pattern by pattern in its
    // order (map 0's bit outermost) and with its products and sums, without
    // the recursion. A pattern whose partial weights fall below kDropPattern
    // has its full ones below it too (weights are at most 1), so dropping at
    // the leaves drops what the search prunes. Any undecided pattern: the
    // search.
    double err = 0;
    bool decided = true;
    for (int k = 0; k < (1 << n) && decided; ++k) {
      double w1 = 1.0, w0 = 1.0, lo = 0.0, hi = 0.0;
      for (int i = 0; i < n; ++i) {
        const int b = (k >> (n - 1 - i)) & 1;
        const TermBounds& p = terms[static_cast<std::size_t>(i)].bounds;
        w1 *= p.w1[b], w0 *= p.w0[b], lo += p.lo[b], hi += p.hi[b];
      }
      if (w1 < kDropPattern && w0 < kDropPattern) continue;
      double present;
      if (lo > t) {
        present = 1;
      } else if (hi <= t) {
        present = 0;
      } else {
        decided = false;
        break;
      }
      err += prior * w1 * (1 - present) + (1 - prior) * w0 * present;
    }
    if (decided) {
      out.p = std::clamp(err, 0.0, 1.0);
      return out;
    }
  }
  if (n == 2 && !noiseless(terms[0].term) && !noiseless(terms[1].term)) return two_soft_links(terms, prior, t);
  // Depth-first over the bit patterns. Beside the bounds over every snr >=
  // snr_min (lo, hi) each frame carries them with the noiseless links at
  // their bits' values (nlo, nhi): a pattern those decide needs no integral,
  // and only its soft links are integrated, at t less the noiseless values.
  int bits[kMaxExactTerms] = {};
  double err = 0;
  struct Frame {
    int i;
    double w1, w0, lo, hi, nlo, nhi, fixed;  // fixed: the noiseless links' values summed
  };
  bool soft = false;
  auto visit = [&](auto&& self, const Frame& f) -> void {
    if (soft || (f.w1 < kDropPattern && f.w0 < kDropPattern)) return;
    if (f.i == n) {
      double present;
      if (f.lo > t) {
        present = 1;
      } else if (f.hi <= t) {
        present = 0;
      } else if (f.nlo > t) {
        out.snr_free = false;
        present = 1;
      } else if (f.nhi <= t) {
        out.snr_free = false;
        present = 0;
      } else {
        out.snr_free = false;
        thread_local std::vector<Gauss> g;
        g.clear();
        for (int i = 0; i < n; ++i)
          if (!noiseless(terms[static_cast<std::size_t>(i)].term))
            g.push_back(gauss_of(terms[static_cast<std::size_t>(i)].term, bits[i]));
        // Nested quadrature over 3+ soft links costs exponentially, and over
        // two beside a noiseless one it is done once for each of the
        // latter's bits: the grid instead (≈ 4-12 us a cell against 50-100).
        if (static_cast<int>(g.size()) > kMaxQuadratureTerms || (g.size() > 1 && n > kMaxQuadratureTerms)) {
          soft = true;
          return;
        }
        present = p_above(g.data(), static_cast<int>(g.size()), t - f.fixed);
      }
      err += prior * f.w1 * (1 - present) + (1 - prior) * f.w0 * present;
      return;
    }
    const PreparedTerm& pt = terms[static_cast<std::size_t>(f.i)];
    const TermBounds& p = pt.bounds;
    const bool fixed = noiseless(pt.term);
    for (int b = 0; b < 2; ++b) {
      bits[f.i] = b;
      const double v = bit_value(pt.term.logs, b);
      self(self, Frame{f.i + 1, f.w1 * p.w1[b], f.w0 * p.w0[b], f.lo + p.lo[b], f.hi + p.hi[b],
                       f.nlo + (fixed ? v : p.lo[b]), f.nhi + (fixed ? v : p.hi[b]), f.fixed + (fixed ? v : 0.0)});
    }
  };
  visit(visit, Frame{0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0});
  if (soft) return grid_with_noiseless_links(terms, prior, t);
  out.p = std::clamp(err, 0.0, 1.0);
  return out;
}

namespace {
// Only the soft cells are worth keeping: one map (a closed form) and
// patterns all decided by the bounds cost less than the look-up.
bool worth_keeping(const std::vector<PreparedTerm>& terms, const CellErrorProbability& e) {
  return terms.size() > 1 && (!e.snr_free || !e.exact);
}
std::uint64_t hash_doubles(const double* x, std::size_t n) {
  std::uint64_t h = 0x9e3779b97f4a7c15ULL ^ n;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t v;
    std::memcpy(&v, &x[i], sizeof v);
    h ^= v + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
    h *= 0xff51afd7ed558ccdULL;
  }
  return h ^ (h >> 33);
}
}  // namespace

ErrorProbabilityMemo::ErrorProbabilityMemo(std::size_t capacity) : capacity_(std::max<std::size_t>(capacity, 1)) {}

void ErrorProbabilityMemo::clear() {
  std::fill(slots_.begin(), slots_.end(), Slot{});
  keys_.clear();
  used_ = 0;
}

CellErrorProbability ErrorProbabilityMemo::operator()(const std::vector<PreparedTerm>& terms, double prior, double t) {
  if (terms.size() < 2) return prepared_error_probability(terms, prior, t);
  // The key: prior and t, then each term's four logs and its SNR, inf for a
  // noiseless link (the bounds follow from them).
  scratch_.assign({prior, t});
  for (const PreparedTerm& pt : terms) {
    const DetectionLogs& d = pt.term.logs;
    const double snr = noiseless(pt.term) ? std::numeric_limits<double>::infinity() : pt.term.snr;
    scratch_.insert(scratch_.end(), {d.log_pd, d.log_1m_pd, d.log_pf, d.log_1m_pf, snr});
  }
  const std::size_t n = scratch_.size();
  const std::uint64_t h = hash_doubles(scratch_.data(), n);
  if (slots_.empty()) {  // allocated when first used: most runs have no soft cell
    std::size_t size = 2;
    while (size < 2 * capacity_) size *= 2;
    slots_.resize(size);
  }
  const std::size_t mask = slots_.size() - 1;
  std::size_t i = static_cast<std::size_t>(h) & mask;
  for (; slots_[i].size != 0; i = (i + 1) & mask) {
    const Slot& s = slots_[i];
    if (s.hash == h && s.size == n && std::memcmp(&keys_[s.key], scratch_.data(), n * sizeof(double)) == 0) {
      ++hits_;
      return s.value;
    }
  }
  const CellErrorProbability e = prepared_error_probability(terms, prior, t);
  if (!worth_keeping(terms, e)) return e;
  if (used_ == capacity_) {
    clear();
    i = static_cast<std::size_t>(h) & mask;
  }
  slots_[i] = Slot{h, static_cast<std::uint32_t>(keys_.size()), static_cast<std::uint32_t>(n), e};
  keys_.insert(keys_.end(), scratch_.begin(), scratch_.end());
  ++used_;
  return e;
}

}  // namespace cas
