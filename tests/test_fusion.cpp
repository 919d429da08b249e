// Likelihood-ratio fusion at the base station (eqs. 9-11): log_add_exp, the
// received log-likelihood ratio of eq. 9 against long double evaluations and
// its high-SNR limits, the Bhattacharyya factor and bound (eqs. 10-11,
// s = 1/2), and a Monte Carlo of the whole chain (robot decisions -> soft
// reception z = h u + w -> fused test sum log L_b > t) at low SNR, checked
// against the exact error probability of that test (numerical integration)
// and the exact Chernoff/Bhattacharyya bound of eq. 10 (Lambda by quadrature).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <vector>

#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/detection.hpp"
#include "cas/fusion.hpp"
#include "cas/rng.hpp"

namespace cas {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
using ld = long double;

DetectionLogs logs_of(double pd, double pf) { return {std::log(pd), std::log1p(-pd), std::log(pf), std::log1p(-pf)}; }

// Eq. 9 evaluated directly in long double (exponent range to e^11356, so a up
// to ~1e4 is fine): log[(pi_d e^a + 1 - pi_d) / (pi_f e^a + 1 - pi_f)], each
// of the four probabilities taken from its own log (no 1 - x cancellation).
ld llr_direct(const DetectionLogs& d, ld a) {
  const ld ea = std::exp(a);
  const ld num = std::exp(ld(d.log_pd)) * ea + std::exp(ld(d.log_1m_pd));
  const ld den = std::exp(ld(d.log_pf)) * ea + std::exp(ld(d.log_1m_pf));
  return std::log(num / den);
}

// ---------------------------------------------------------------------------
// log_add_exp

TEST(LogAddExp, TableOfValues) {
  struct V {
    double x, y;
    long double want;
    double tol;  // absolute
  };
  const V table[] = {
      {0.0, 0.0, 0.693147180559945309417L, 2e-16},              // log 2
      {std::log(2.0), std::log(3.0), 1.609437912434100374600L, 4e-16},  // log 5
      {-kInf, 3.0, 3.0L, 0.0},                                  // exact when one term is -inf
      {3.0, -kInf, 3.0L, 0.0},
      {1000.0, 1000.0, 1000.693147180559945309L, 2.3e-13},     // naive exp overflows; 1 ulp of 1000
      {-1000.0, -1000.0, -999.306852819440054691L, 2.3e-13},   // naive exp underflows to 0
      {0.0, -30.0, 9.3576229688397367794e-14L, 1e-28},  // log1p(e^-30) = e^-30 - e^-60/2 + ... (mpmath)
      {0.0, -49.0, 5.2428856633634639e-22L, 1e-36},            // last point with the log1p term
      // d = -51 < -50: the term log1p(e^-51) = 7.1e-23 is dropped by design;
      // the error is the dropped term, < 2e-22 absolute (fusion.hpp).
      {0.0, -51.0, 7.0954741622847041e-23L, 2e-22},
      {1e4, -1e4, 1e4L, 0.0},
  };
  for (const auto& v : table) {
    const double got = log_add_exp(v.x, v.y);
    if (v.tol == 0.0) {
      EXPECT_EQ(got, static_cast<double>(v.want)) << v.x << ", " << v.y;
    } else {
      EXPECT_LE(std::fabs(got - v.want), v.tol) << v.x << ", " << v.y;
    }
    EXPECT_EQ(log_add_exp(v.y, v.x), got) << "symmetric";
  }
  EXPECT_EQ(log_add_exp(-kInf, -kInf), -kInf);
}

TEST(LogAddExp, MatchesLongDoubleOnASweep) {
  // |x - y| up to 50 (the log1p branch): relative error of the result <= 4e-16
  // or absolute 2e-16 near 0. Measured: at most 0.24 of that.
  double worst = 0;
  for (double x = -60.0; x <= 60.0; x += 0.37)
    for (double y = x - 50.0; y <= x; y += 0.29) {
      const ld want = std::log(std::exp(ld(x)) + std::exp(ld(y)));
      const double e = static_cast<double>(std::fabs(log_add_exp(x, y) - want));
      const double tol = 4.5e-16 * static_cast<double>(std::fabs(want)) + 2.3e-16;
      EXPECT_LE(e, tol) << x << ", " << y;
      worst = std::max(worst, e / tol);
    }
  std::printf("log_add_exp: worst error %.2f of tolerance\n", worst);
}

// ---------------------------------------------------------------------------
// log_lr_received (eq. 9)

struct Case {
  double S, prior;
};
const Case kCases[] = {{0.5, 0.5}, {4.0, 0.5}, {16.0, 0.5}, {4.0, 0.1}, {4.0, 0.9}, {1e-8, 0.5}, {100.0, 0.3}};

TEST(LogLrReceived, MatchesLongDoubleAtModerateA) {
  // a = 2 h z / sigma^2 in [-50, 50]: every term representable in double and
  // long double. The result lies between log((1-pd)/(1-pf)) and log(pd/pf),
  // and both log_add_exp calls are accurate to ~1 ulp of |log(.)| <= |a| + 37,
  // so tolerance 4e-16 (|a| + 40). Measured: at most 0.29 of that.
  double worst = 0;
  for (const auto& c : kCases) {
    const auto d = detection_logs(c.S, decision_threshold(c.prior));
    for (double a = -50.0; a <= 50.0; a += 0.125) {
      const ld want = llr_direct(d, a);
      const double got = log_lr_received(d, a);
      const double tol = 4e-16 * (std::fabs(a) + 40.0);
      const double e = static_cast<double>(std::fabs(got - want));
      EXPECT_LE(e, tol) << "S = " << c.S << " pi0 = " << c.prior << " a = " << a;
      worst = std::max(worst, e / tol);
    }
    // a = 0 (z = 0: the bit carries nothing): L_b = 1.
    EXPECT_NEAR(log_lr_received(d, 0.0), 0.0, 2e-16);
  }
  std::printf("log_lr_received, |a| <= 50: worst error %.2f of tolerance\n", worst);
  // A table: pi_d = 0.8, pi_f = 0.1 (given directly).
  //   a = 0: log 1 = 0;  a = log 2: log(1.6 + 0.2)/(0.2 + 0.9) = log(1.8/1.1) = 0.492476;
  //   a = -log 4: log(0.2 + 0.2)/(0.025 + 0.9) = log(0.4/0.925) = -0.838329.
  const auto d = logs_of(0.8, 0.1);
  EXPECT_NEAR(log_lr_received(d, 0.0), 0.0, 1e-16);
  EXPECT_NEAR(log_lr_received(d, std::log(2.0)), std::log(1.8 / 1.1), 1e-15);
  EXPECT_NEAR(log_lr_received(d, -std::log(4.0)), std::log(0.4 / 0.925), 1e-15);
}

TEST(LogLrReceived, FiniteAndCorrectAtLargeA) {
  // a ~ 1e4 (a robot near the base station): e^a overflows a double
  // (e^709.8 is the largest), so the naive formula is inf/inf = NaN; the log
  // domain form must be finite. Against the long double direct evaluation
  // (e^1e4 = 10^4343 fits): tolerance 4e-16 (|a| + 40) as above.
  // Naive evaluation in double, to show what the log domain avoids:
  {
    const auto d = logs_of(0.8, 0.1);
    const double a = 1e4;
    const double naive = std::log((0.8 * std::exp(a) + 0.2) / (0.1 * std::exp(a) + 0.9));
    EXPECT_TRUE(std::isnan(naive));
    // Limits log(pd/pf) = log 8 and log((1 - pd)/(1 - pf)) = log(2/9), up to
    // e^-1e4 = 0. The library forms log pd + a and log pf + a in double, each
    // rounded to ~1/2 ulp(1e4) = 9e-13, and subtracts them: its absolute error
    // is ~ulp(a), here 1.3e-12 measured (see the 60 dB test and the report).
    EXPECT_NEAR(log_lr_received(d, a), std::log(8.0), 4.4e-16 * a);
    EXPECT_NEAR(log_lr_received(d, -a), std::log(0.2 / 0.9), 4.4e-16 * a);
  }
  for (const auto& c : kCases) {
    const auto d = detection_logs(c.S, decision_threshold(c.prior));
    for (double a : {-1e4, -5e3, -1e3, 1e3, 5e3, 1e4}) {
      const double got = log_lr_received(d, a);
      ASSERT_TRUE(std::isfinite(got));
      EXPECT_LE(std::fabs(got - llr_direct(d, a)), 4e-16 * (std::fabs(a) + 40.0)) << c.S << " " << a;
    }
  }
  // S = 1e4, t = 0: log pi_f = log(1 - pi_d) = log Q(50) = -1254.8 (the
  // sensing is far better than any a): at a = +-1e3 the channel limits
  // log L_b to ~ +-a; at +-1e4 the sensing does: log(pi_d/pi_f) = +1254.8.
  const auto strong = detection_logs(1e4, 0.0);
  const double L1 = strong.log_pd - strong.log_pf, L0 = strong.log_1m_pd - strong.log_1m_pf;
  EXPECT_NEAR(L1, 1254.8, 0.1);
  EXPECT_NEAR(log_lr_received(strong, 1e4), L1, 1e-12 * L1);
  EXPECT_NEAR(log_lr_received(strong, -1e4), L0, 1e-12 * L1);
  EXPECT_NEAR(log_lr_received(strong, 1e3), 1e3, 1e-12);
  EXPECT_NEAR(log_lr_received(strong, -1e3), -1e3, 1e-12);
}

TEST(LogLrReceived, SixtyDbSnrGivesTheNoiselessChannelLimit) {
  // sigma_th^2 = -80 dB (1e-8), P = -20 dB: SNR = 60 dB = 1e6, h = 0.1,
  // sigma = 1e-4. z = h u + sigma n gives a = 2 h z / sigma^2 = 2e6 u +
  // 2e3 n, far beyond any double or long double exponential. With
  // |log pi| << |a| the ratio is the noiseless one: u = +1 ->
  // log(pi_d/pi_f), u = -1 -> log((1 - pi_d)/(1 - pi_f)); the neglected terms
  // are e^{-|a| + |log pi|}, i.e. zero. The sign must be right and the value
  // within 2 ulp(a) = 4.4e-16 |a| of the limit: log L_b is computed as the
  // difference of log_add_exp(log pi_d + a, .) and log_add_exp(log pi_f + a, .),
  // two numbers ~a whose rounding (ulp(2e6) = 4.7e-10) does not cancel.
  // Measured: max abs deviation 1.7e-10 (i.e. ~1e-10
  // relative to log(pi_d/pi_f) ~ 1: a precision loss, harmless for decisions).
  ChannelConfig ch;
  ch.noise_db = -80.0;
  const LinkModel link(ch);
  const double h = LinkModel::amplitude(-20.0), sigma = link.noise_std(), var = link.noise_variance();
  EXPECT_NEAR(h, 0.1, 1e-17);
  EXPECT_NEAR(var, 1e-8, 1e-23);
  Rng rng(60, Purpose::receiver);
  double max_dev = 0;
  for (const auto& c : kCases) {
    const auto d = detection_logs(c.S, decision_threshold(c.prior));
    const double L1 = d.log_pd - d.log_pf, L0 = d.log_1m_pd - d.log_1m_pf;
    for (int u : {+1, -1})
      for (int k = 0; k < 8; ++k) {
        const double z = h * u + sigma * rng.normal();
        const double a = 2 * h * z / var;
        ASSERT_GT(std::fabs(a), 1.9e6);
        EXPECT_TRUE(std::isinf(std::exp(a)) || std::exp(a) == 0.0);
        const double got = log_lr_received(d, a);
        const double want = u > 0 ? L1 : L0;
        ASSERT_TRUE(std::isfinite(got));
        const double e = std::fabs(got - want);
        max_dev = std::max(max_dev, e);
        EXPECT_LE(e, 4.4e-16 * std::fabs(a) + 1e-14 * std::fabs(want)) << c.S << " " << u;
        if (std::fabs(want) > 1e-12) {
          EXPECT_EQ(std::signbit(got), std::signbit(want));
        }
      }
  }
  std::printf("60 dB: max |log L_b - noiseless limit| = %.3g\n", max_dev);
  // And where the sensing is better still (S = 1e8: |log pi_f| = 1.25e7 > a),
  // the channel is the limit and log L_b = a to rounding.
  const auto huge = detection_logs(1e8, 0.0);
  EXPECT_NEAR(log_lr_received(huge, 2e6), 2e6, 1e-9);
  EXPECT_NEAR(log_lr_received(huge, -2e6), -2e6, 1e-9);
}

// ---------------------------------------------------------------------------
// Bhattacharyya factor and bound (eqs. 10-11, s = 1/2)

// The saturated shortcut is the general formula bit for bit: information
// sums from 1e-3 to 1e6 at three priors (and S = 0, whose logs are infinite:
// never short-cut), a on a log sweep of both signs up to 1e7, and on and
// around each bound.
TEST(LogLrReceived, SaturationShortcutIsTheGeneralFormulaBitForBit) {
  auto same = [](double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; };
  std::size_t checked = 0, short_cut = 0;
  for (const double prior : {0.5, 0.1, 0.8}) {
    const double t = decision_threshold(prior);
    for (double S = 1e-3; S < 2e6; S *= 1.37) {
      for (const double s_val : {S, 0.0}) {
        const auto d = detection_logs(s_val, t);
        const Saturation sat = saturation(d);
        if (s_val == 0.0) {
          EXPECT_TRUE(std::isnan(sat.above) && std::isnan(sat.below));
        }
        std::vector<double> as = {0.0};
        for (double a = 1e-3; a < 1e7; a *= 1.21) as.insert(as.end(), {a, -a});
        for (const double b : {sat.above, sat.below})
          if (std::isfinite(b)) as.insert(as.end(), {b, std::nextafter(b, -kInf), std::nextafter(b, kInf)});
        for (const double a : as) {
          ++checked;
          const bool cut = a > sat.above || a < sat.below;
          short_cut += cut;
          ASSERT_TRUE(same(log_lr_received(d, sat, a), log_lr_received(d, a))) << "S " << s_val << " prior " << prior << " a " << a;
          // The paper's links give |a| of 300 and more (2 SNR at the 22 dB
          // threshold); from 1e3 on, a cell of S in [1, 1e3] (the disk
          // weights are 4.5 to 25; |log pi| up to ~130) is always short-cut.
          if (s_val >= 1 && s_val <= 1e3 && std::abs(a) >= 1e3) {
            EXPECT_TRUE(cut) << "S " << s_val << " a " << a;
          }
        }
      }
    }
  }
  std::printf("saturation shortcut: %zu of %zu values short-cut\n", short_cut, checked);
}

TEST(Bhattacharyya, MatchesDirectComputation) {
  // B = sqrt(pi_d pi_f) + sqrt((1 - pi_d)(1 - pi_f)).
  // Table: pi_d = 0.8, pi_f = 0.1: sqrt(0.08) + sqrt(0.18) = 0.282843 + 0.424264
  // = 0.707107 = 1/sqrt 2 (exactly: 2 sqrt 0.02 + 3 sqrt 0.02 = 5 sqrt 0.02).
  EXPECT_NEAR(log_bhattacharyya(logs_of(0.8, 0.1)), std::log(5 * std::sqrt(0.02)), 1e-15);
  // pi_d = pi_f: B = 1, no information.
  EXPECT_NEAR(log_bhattacharyya(logs_of(0.3, 0.3)), 0.0, 1e-16);
  // Eq. 7 probabilities over S and priors, against long double, in the log
  // domain for the large S where B underflows a double (S = 2e4: B ~ e^-1250).
  for (double prior : {0.5, 0.1, 0.9, 0.3})
    for (double S = 1e-4; S < 2e4; S *= 1.3) {
      const auto d = detection_logs(S, decision_threshold(prior));
      const ld b = std::exp(0.5L * (ld(d.log_pd) + d.log_pf)) + std::exp(0.5L * (ld(d.log_1m_pd) + d.log_1m_pf));
      const ld want = std::log(b);
      EXPECT_LE(std::fabs(log_bhattacharyya(d) - want), 4e-16 * std::fabs(want) + 2e-16) << S << " " << prior;
      // And information() is its negative (Sec. IV-B).
      EXPECT_EQ(information(S, decision_threshold(prior)), -log_bhattacharyya(d));
    }
}

TEST(ErrorBound, TableOfEq10WithSOneHalf) {
  // log bound = 1/2 log(pi0 (1 - pi0)) + sum_i log B_i.
  struct V {
    double prior, sum_log_b;
    double want;
  };
  const V table[] = {
      {0.5, 0.0, std::log(0.5)},         // no robot: sqrt(1/4) = 1/2 = min(pi0, 1 - pi0)
      {0.1, 0.0, std::log(0.3)},         // sqrt(0.09) = 0.3 (> min = 0.1: s = 1/2 is not the inf over s)
      {0.1, -3.0, std::log(0.3) - 3.0},  // times e^-3
      {0.9, -1000.0, std::log(0.3) - 1000.0},
  };
  for (const auto& v : table) EXPECT_NEAR(log_error_bound(v.prior, v.sum_log_b), v.want, 1e-13) << v.prior;
  // Three robots with S = 2, 4, 9 at pi0 = 0.3: the product form.
  const double t = decision_threshold(0.3);
  double sum = 0, prod = std::sqrt(0.3 * 0.7);
  for (double S : {2.0, 4.0, 9.0}) {
    const auto d = detection_logs(S, t);
    sum += log_bhattacharyya(d);
    const double pd = std::exp(d.log_pd), pf = std::exp(d.log_pf);
    prod *= std::sqrt(pd * pf) + std::sqrt((1 - pd) * (1 - pf));
  }
  EXPECT_NEAR(std::exp(log_error_bound(0.3, sum)), prod, 1e-15);
}

// ---------------------------------------------------------------------------
// The whole chain at low SNR: exact error, exact bound, Monte Carlo.

// One robot's link in normalised units: w = z / sigma ~ N(rho u, 1) with
// rho = h / sigma = sqrt(SNR), and a = 2 h z / sigma^2 = 2 rho w.
struct Link {
  DetectionLogs logs;
  ld pd, qd, pf, qf;  // pi_d, 1 - pi_d, pi_f, 1 - pi_f
  ld rho;
  // Eq. 9 as a function of w, in long double (|a| <= 2 rho (rho + 10) here).
  ld f(ld w) const {
    const ld ea = std::exp(2 * rho * w);
    return std::log((pd * ea + qd) / (pf * ea + qf));
  }
  // P(f(w) > c) for w ~ N(rho u, 1). f increases in w (pi_d > pi_f) from
  // L0 = log(qd/qf) to L1 = log(pd/pf); f(a) = c solves to
  // e^a = (e^c qf - qd) / (pd - e^c pf).
  ld p_exceed(ld c, int u) const {
    const ld L0 = std::log(qd / qf), L1 = std::log(pd / pf);
    if (c <= L0) return 1;
    if (c >= L1) return 0;
    const ld ec = std::exp(c);
    const ld a = std::log((ec * qf - qd) / (pd - ec * pf));
    const ld w = a / (2 * rho);
    return 0.5L * std::erfc((w - rho * u) / std::sqrt(2.0L));
  }
};

Link make_link(double S, double t, double snr_db) {
  Link l;
  l.logs = detection_logs(S, t);
  l.pd = std::exp(ld(l.logs.log_pd)), l.qd = std::exp(ld(l.logs.log_1m_pd));
  l.pf = std::exp(ld(l.logs.log_pf)), l.qf = std::exp(ld(l.logs.log_1m_pf));
  l.rho = std::pow(10.0L, snr_db / 20.0L);
  return l;
}

ld phi(ld x) { return std::exp(-0.5L * x * x) / std::sqrt(2 * 3.14159265358979323846264338L); }

// Composite Simpson nodes and weights on [lo, hi] with n (even) intervals.
void simpson(ld lo, ld hi, int n, std::vector<ld>& x, std::vector<ld>& w) {
  x.resize(n + 1), w.resize(n + 1);
  const ld h = (hi - lo) / n;
  for (int i = 0; i <= n; ++i) {
    x[i] = lo + i * h;
    w[i] = h / 3 * (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2));
  }
}

// Exact error probability of the fused test sum_i f_i(w_i) > t:
//   P_e = pi0 P(sum <= t | H1) + (1 - pi0) P(sum > t | H0),
// enumerating the robots' decisions u in {-1, +1}^n (independent given the
// hypothesis, P(u_i = 1 | H1) = pi_d, | H0 = pi_f) and integrating the noise
// of all robots but the last with Simpson's rule (the last in closed form via
// p_exceed). `intervals` per dimension over [-rho - 10, rho + 10].
ld exact_error(const std::vector<Link>& links, double prior, double t, int intervals) {
  const int n = static_cast<int>(links.size());
  std::vector<std::vector<ld>> xs(n), ws(n), fs(n);
  for (int i = 0; i + 1 < n; ++i) {
    simpson(-links[i].rho - 10, links[i].rho + 10, intervals, xs[i], ws[i]);
    for (ld x : xs[i]) fs[i].push_back(links[i].f(x));
  }
  // P(sum_{k >= i} f_k > c | u)
  std::function<ld(int, ld, const std::vector<int>&)> exceed = [&](int i, ld c, const std::vector<int>& u) -> ld {
    if (i == n - 1) return links[i].p_exceed(c, u[i]);
    ld acc = 0;
    for (std::size_t j = 0; j < xs[i].size(); ++j) {
      const ld wt = ws[i][j] * phi(xs[i][j] - links[i].rho * u[i]);
      if (wt < 1e-30L) continue;
      acc += wt * exceed(i + 1, c - fs[i][j], u);
    }
    return acc;
  };
  ld pe = 0;
  std::vector<int> u(n);
  for (int mask = 0; mask < (1 << n); ++mask) {
    ld p1 = 1, p0 = 1;
    for (int i = 0; i < n; ++i) {
      u[i] = (mask >> i) & 1 ? +1 : -1;
      p1 *= u[i] > 0 ? links[i].pd : links[i].qd;
      p0 *= u[i] > 0 ? links[i].pf : links[i].qf;
    }
    const ld ex = exceed(0, t, u);
    pe += prior * p1 * (1 - ex) + (1 - prior) * p0 * ex;
  }
  return pe;
}

// Lambda(h, sigma, pi_d, pi_f, s = 1/2) of eq. 10: with a = 2 h z / sigma^2,
// N(z; -h, sigma^2) e^a = N(z; h, sigma^2), so the paper's integrand is
// sqrt(p1(z) p0(z)) with p1 = pi_d N(z; h) + (1 - pi_d) N(z; -h) the density
// of the received z under H1 (p0 likewise with pi_f): the Bhattacharyya
// coefficient of the two received mixtures. (The paper's prefactor
// 1/sqrt(2 pi sigma) is a typo for 1/sqrt(2 pi sigma^2).) In w = z/sigma:
// Simpson over [-rho - 14, rho + 14] with 8000 intervals.
ld lambda_exact(const Link& l) {
  std::vector<ld> x, w;
  simpson(-l.rho - 14, l.rho + 14, 8000, x, w);
  ld acc = 0;
  for (std::size_t j = 0; j < x.size(); ++j) {
    const ld np = phi(x[j] - l.rho), nm = phi(x[j] + l.rho);
    acc += w[j] * std::sqrt((l.pd * np + l.qd * nm) * (l.pf * np + l.qf * nm));
  }
  return acc;
}

struct ChainCase {
  double prior;
  std::vector<double> S, snr_db;
};

void run_chain(const ChainCase& cc, std::uint64_t seed, int trials) {
  const double t = decision_threshold(cc.prior);
  const int n = static_cast<int>(cc.S.size());
  std::vector<Link> links;
  for (int i = 0; i < n; ++i) links.push_back(make_link(cc.S[i], t, cc.snr_db[i]));

  // Exact error, and its quadrature error estimated by halving the step
  // (400 -> 800 intervals). Measured: < 1e-18 with two robots (1-D Simpson on
  // a Gaussian-weighted analytic integrand converges spectrally), 6.8e-8 with
  // three (the inner closed form saturates at 0 and 1, which slows Simpson
  // down). Required: < 1e-6, 300 times below the Monte Carlo standard error.
  const ld pe = exact_error(links, cc.prior, t, 800);
  const ld pe_coarse = exact_error(links, cc.prior, t, 400);
  EXPECT_LT(std::fabs(pe - pe_coarse), 1e-6L);

  // Exact bound (eq. 10, s = 1/2) and the high-SNR approximation (eq. 11).
  ld log_lambda = 0;
  double sum_log_b = 0;
  for (const auto& l : links) {
    const ld lam = lambda_exact(l);
    const double B = std::exp(log_bhattacharyya(l.logs));
    // Channel noise only garbles the bit: Lambda >= B (data processing for
    // the Bhattacharyya coefficient), and Lambda <= 1.
    EXPECT_GE(lam, B * (1 - 1e-12));
    EXPECT_LE(lam, 1 + 1e-12L);
    log_lambda += std::log(lam);
    sum_log_b += log_bhattacharyya(l.logs);
  }
  const ld bound_exact = std::exp(0.5L * std::log(ld(cc.prior) * (1 - cc.prior)) + log_lambda);
  const double bound_eq11 = std::exp(log_error_bound(cc.prior, sum_log_b));
  EXPECT_LE(pe, bound_exact);

  // Monte Carlo of the chain with the library's pieces: the robot's decision
  // is correct with the probabilities of eq. 7; z = h u + sigma n with the
  // physical h, sigma of a -80 dB receiver; the base station sums
  // log_lr_received(logs, 2 h z / sigma^2) and decides sum > t.
  ChannelConfig ch;
  ch.noise_db = -80.0;
  const LinkModel link(ch);
  const double sigma = link.noise_std(), var = link.noise_variance();
  std::vector<double> h(n);
  for (int i = 0; i < n; ++i) h[i] = LinkModel::amplitude(ch.noise_db + cc.snr_db[i]);
  Rng rng(seed, Purpose::receiver);
  long errors = 0;
  for (int k = 0; k < trials; ++k) {
    const bool target = rng.uniform() < cc.prior;
    double sum = 0;
    for (int i = 0; i < n; ++i) {
      const double p1 = static_cast<double>(target ? links[i].pd : links[i].pf);
      const int u = rng.uniform() < p1 ? +1 : -1;
      const double z = h[i] * u + sigma * rng.normal();
      sum += log_lr_received(links[i].logs, 2 * h[i] * z / var);
    }
    if ((sum > t) != target) ++errors;
  }
  const double emp = static_cast<double>(errors) / trials;
  const double se = std::sqrt(static_cast<double>(pe * (1 - pe)) / trials);
  // Empirical vs exact: within 4.5 binomial standard errors.
  EXPECT_NEAR(emp, static_cast<double>(pe), 4.5 * se);
  // Empirical below the exact bound by more than 4.5 standard errors.
  EXPECT_LT(emp + 4.5 * se, static_cast<double>(bound_exact));
  std::printf(
      "pi0 %.2f, n %d: exact P_e %.6f (quadrature step change %.1e), MC %.6f (%+.2f se, se %.1e); "
      "bound: exact Lambda %.6f, eq. 11 approx %.6f\n",
      cc.prior, n, static_cast<double>(pe), static_cast<double>(std::fabs(pe - pe_coarse)), emp,
      (emp - static_cast<double>(pe)) / se, se, static_cast<double>(bound_exact), bound_eq11);
}

TEST(FusionChain, ThreeRobotsLowSnrMatchesExactErrorAndStaysBelowTheBound) {
  // S = 2, 4, 9 (pi_d = Q(-0.71) = 0.760, Q(-1) = 0.841, Q(-1.5) = 0.933 at
  // pi0 = 1/2) over links at SNR 0, 3, 6 dB (rho = 1, 1.41, 2: raw bit error
  // Q(rho) = 0.16, 0.079, 0.023). 1,000,000 trials: se 2.7e-4.
  // Measured: exact P_e 0.076507, MC 0.076768 (+0.98 se); exact bound
  // (Lambda) 0.1980; the eq. 11 value 0.1558 is also above P_e here.
  run_chain({0.5, {2.0, 4.0, 9.0}, {0.0, 3.0, 6.0}}, 11, 1000000);
}

TEST(FusionChain, TwoRobotsWithAnUnequalPrior) {
  // pi0 = 0.3 (t = log(7/3) = 0.847), S = 3, 6 over SNR 1, 4 dB; 1,000,000 trials.
  // Measured: exact P_e 0.125852, MC 0.126153 (+0.91 se, se 3.3e-4); exact
  // bound 0.2869, eq. 11 value 0.2362.
  run_chain({0.3, {3.0, 6.0}, {1.0, 4.0}}, 12, 1000000);
}

TEST(FusionChain, Eq11IsAnApproximationThatFailsAtLowSnr) {
  // Eq. 11 replaces Lambda by B, valid when SNR >> log(1/pi_f),
  // log(1/(1 - pi_d)) (paper, Sec. III-C). Where the sensing is much better
  // than the channel it is not a bound: three robots with S = 25 (pi_d =
  // Q(-2.5) = 0.9938, B = 0.157 each) over 0 dB links (raw bit error 0.16):
  // eq. 11 gives 0.5 * 0.157^3 = 0.0019, while the exact error of the fused
  // test is ~0.06 (about the chance that two of three bits flip) and the exact
  // bound with Lambda is above it. Documented here as a property of the
  // paper's approximation, not of the code. Measured: exact P_e 0.0460,
  // exact bound 0.1230, eq. 11 0.00194.
  const double t = 0.0;
  std::vector<Link> links(3, make_link(25.0, t, 0.0));
  const ld pe = exact_error(links, 0.5, t, 800);
  const double eq11 = std::exp(log_error_bound(0.5, 3 * log_bhattacharyya(links[0].logs)));
  const ld exact_bound = 0.5L * std::pow(lambda_exact(links[0]), 3);
  EXPECT_GT(pe, 10 * eq11);
  EXPECT_LE(pe, exact_bound);
  std::printf("S = 25 x 3 at 0 dB: exact P_e %.5f, exact bound %.5f, eq. 11 %.6f\n", static_cast<double>(pe),
              static_cast<double>(exact_bound), eq11);

  // At the simulator's own threshold SNR_TH = 22 dB (rho = 12.6), a cell with
  // S = 2000 has log B = -S/8 + ... = -128 while the channel alone limits
  // Lambda to >= e^{-SNR/2} = e^{-79}: eq. 11 underestimates log Lambda by
  // ~47 there (harmless in the spatial average, whose terms are ~e^-79).
  // Measured: log B = -126.32, log Lambda = -79.24 (= -SNR/2 to 0.01).
  const Link good = make_link(2000.0, 0.0, 22.0);
  const double log_b = log_bhattacharyya(good.logs);
  const ld log_lam = std::log(lambda_exact(good));
  EXPECT_LT(log_b, -120.0);
  EXPECT_GT(log_lam, -80.0);
  std::printf("S = 2000 at 22 dB: log B (eq. 11) = %.2f, log Lambda (exact) = %.2f, -SNR/2 = %.2f\n", log_b,
              static_cast<double>(log_lam), -0.5 * std::pow(10.0, 2.2));
  // Where the channel is good relative to the sensing (S = 16 at 22 dB), they agree:
  const Link ok = make_link(16.0, 0.0, 22.0);
  EXPECT_NEAR(static_cast<double>(lambda_exact(ok)), std::exp(log_bhattacharyya(ok.logs)), 1e-12);
}

}  // namespace
}  // namespace cas
