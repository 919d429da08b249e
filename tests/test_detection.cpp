// Sequential detection at a robot (eqs. 3-8, 16) and the information
// objective of Sec. IV-B: log Q, eq. 7 in the log domain, eq. 8 against a
// Monte Carlo of the detector itself, I(S, t) and its derivative, the
// interpolation table, and the sensing disk of eq. 16.
//
// Reference values marked "mpmath" were computed with mpmath at 30-40
// significant digits (Q(x) = erfc(x / sqrt 2) / 2); the others are derived in
// the comments or computed here in long double, independently of the library.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "cas/config.hpp"
#include "cas/detection.hpp"
#include "cas/grid.hpp"
#include "cas/rng.hpp"

namespace cas {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
const double kLog9 = std::log(9.0);

// ---------------------------------------------------------------------------
// Independent references in long double (x86-64: 64-bit mantissa, exponent
// down to 1e-4951, so Q(x) itself is representable up to x ~ 150).

long double q_ref(long double x) { return 0.5L * std::erfc(x / std::sqrt(2.0L)); }

// log Q(x) for large x from the asymptotic (Mills ratio) series
//   Q(x) = phi(x)/x * sum_k (-1)^k (2k-1)!! / x^(2k),
// truncated after 12 terms: for x >= 25 the first neglected term is
// 25!!/25^26 < 1e-20 relative, below long double rounding.
long double log_q_series(long double x) {
  long double sum = 1.0L, term = 1.0L;
  for (int k = 1; k <= 12; ++k) {
    term *= -(2.0L * k - 1.0L) / (x * x);
    sum += term;
  }
  const long double log_sqrt_2pi = 0.918938533204672741780329736406L;
  return -0.5L * x * x - std::log(x) - log_sqrt_2pi + std::log(sum);
}

// log Q(x) for every x used here: erfc for x <= 100 (positive x), log1p(-Q(-x))
// for x < 0 (so that log(1 - tiny) keeps its relative accuracy), the series
// beyond 100.
long double log_q_ref(long double x) {
  if (x > 100.0L) return log_q_series(x);
  if (x < 0.0L) return std::log1p(-q_ref(-x));
  return std::log(q_ref(x));
}

// Relative error with a floor for values that are (or round to) zero.
double rel_err(double got, long double want) {
  const long double d = std::fabs(static_cast<long double>(got) - want);
  const long double w = std::fabs(want);
  return static_cast<double>(w > 1e-300L ? d / w : d);
}

// ---------------------------------------------------------------------------
// log_q

TEST(LogQ, KnownValues) {
  // mpmath (40 digits): log Q(x).
  struct V {
    double x, log_q;
  };
  const V table[] = {
      {-4.0, -3.167174337748926386e-5},  // log(1 - Q(4)), Q(4) = 3.1671242e-5
      {0.0, -0.69314718055994530942},  // log(1/2)
      {5.0, -15.064998393988725736},
      {25.0, -316.63940800802025894},  // the last point of the erfc branch
      {30.0, -454.32124395634319711},  // continued fraction branch
      {100.0, -5005.5242086942050886},
      {1000.0, -500007.82669481218431},  // -x^2/2 - log(x sqrt(2 pi)) - 1/x^2 ...
  };
  for (const auto& v : table) {
    // x = -4 is on the log(q_function(x)) branch with q = 0.99997: its
    // logarithm keeps the absolute, not the relative, accuracy of q.
    const double tol = v.x < 0 ? 3e-16 / std::fabs(v.log_q) : 2e-15;
    EXPECT_LE(rel_err(log_q(v.x), v.log_q), tol) << "x = " << v.x;
  }
  // x = -5 (the last point of that branch): log Q(-5) = -2.8665161296376359e-7
  // (mpmath); absolute error ~1e-16, i.e. 1.5e-10 relative (see the sweep).
  EXPECT_NEAR(log_q(-5.0), -2.8665161296376359338e-7, 3e-16);
  // Q(40) = 3.7e-350 is below the smallest subnormal: log Q(-40) = -Q(40) rounds to 0.
  EXPECT_EQ(log_q(-40.0), 0.0);
  EXPECT_EQ(log_q(kInf), -kInf);
  EXPECT_EQ(log_q(-kInf), 0.0);
  EXPECT_TRUE(std::isnan(log_q(std::numeric_limits<double>::quiet_NaN())));
}

TEST(LogQ, MatchesLongDoubleReferenceFromMinus40To1000) {
  // Dense sweep (step 0.01) against the long double reference, with the
  // tolerance each branch can deliver:
  //  * x >= 0: relative 4e-15 (log of an accurate Q, or the continued fraction).
  //  * -5 <= x < 0: the library takes log(Q(x)) of a Q close to 1, which keeps
  //    only the absolute accuracy of Q (~1.1e-16): absolute 3e-16.
  //  * x < -5: log1p(-Q(-x)) = -Q(|x|)(1 + ...). Q(|x|) = erfc(|x| / sqrt 2)/2
  //    is evaluated at the rounded argument |x| * (1/sqrt 2), and
  //    d log Q / d log x ~ x^2, so one rounding of the argument costs a
  //    relative x^2 * 1.1e-16 (1.6e-13 at x = -38). Tolerance: relative
  //    4e-15 + 2.5e-16 x^2, plus 2 subnormal ulps (1e-323) below x = -37.5,
  //    where Q(|x|) < 1e-307 loses digits to gradual underflow.
  // Measured: max relative error 4.4e-16 for x >= 0; max absolute error
  // 1.4e-16 on [-5, 0), where the relative error reaches 1.5e-10 just above
  // x = -5 (log Q(-5) = -2.9e-7 formed as log(0.99999971...)); on x < -5 at
  // most 0.69 of the x^2 allowance.
  double max_rel_pos = 0, max_abs_neg = 0, max_rel_neg = 0, max_ratio_tail = 0;
  for (int i = 0; i <= 104000; ++i) {
    const double x = -40.0 + i * 0.01;
    const long double want = log_q_ref(x);
    const double got = log_q(x);
    ASSERT_TRUE(std::isfinite(got)) << x;
    if (x >= 0.0) {
      const double e = rel_err(got, want);
      max_rel_pos = std::max(max_rel_pos, e);
      EXPECT_LE(e, 4e-15) << x;
    } else if (x >= -5.0) {
      const double e = static_cast<double>(std::fabs(got - want));
      max_abs_neg = std::max(max_abs_neg, e);
      max_rel_neg = std::max(max_rel_neg, rel_err(got, want));
      EXPECT_LE(e, 3e-16) << x;
    } else {
      const long double tol = (4e-15L + 2.5e-16L * x * x) * std::fabs(want) + 1e-323L;
      const long double e = std::fabs(got - want);
      max_ratio_tail = std::max(max_ratio_tail, static_cast<double>(e / tol));
      EXPECT_LE(e, tol) << x;
    }
  }
  std::printf("log_q: max rel err %.3g (x >= 0); max abs err %.3g, rel %.3g on [-5, 0); x < -5: %.2f of tolerance\n",
              max_rel_pos, max_abs_neg, max_rel_neg, max_ratio_tail);
}

TEST(LogQ, ReferenceBranchesAgree) {
  // The two references overlap on [25, 100]: erfc in long double and the
  // asymptotic series. They agree to 1e-18 relative, so neither is the source
  // of an error the other test reports.
  for (double x = 25.0; x <= 100.0; x += 0.25) {
    const long double a = std::log(q_ref(x)), b = log_q_series(x);
    EXPECT_LE(std::fabs(a - b) / std::fabs(a), 1e-17L) << x;
  }
}

TEST(LogQ, ContinuousAtTheBranchPoints) {
  // The library switches formulas at x = -5 and x = 25. Across each switch the
  // value must move by no more than the function itself does over one ulp:
  // |log Q(x+) - log Q(x-)| <= |d/dx log Q| ulp + rounding. d/dx log Q(x) =
  // -phi(x)/Q(x): about -25.04 at x = 25 and -5.1e-6... tiny at x = -5.
  for (double x0 : {-5.0, 25.0}) {
    const double below = std::nextafter(x0, -kInf), above = std::nextafter(x0, kInf);
    const double lb = log_q(below), l0 = log_q(x0), la = log_q(above);
    EXPECT_GE(lb, l0) << "log Q is decreasing";
    EXPECT_GE(l0, la) << "log Q is decreasing";
    // Against the reference, with the branch tolerances of the sweep above.
    for (double x : {below, x0, above}) {
      const long double want = log_q_ref(x);
      EXPECT_LE(std::fabs(log_q(x) - want), std::max(3e-16L, 4e-15L * std::fabs(want)) + 2.5e-16L * x * x * std::fabs(want))
          << x;
    }
    // Jump over the switch relative to the value.
    EXPECT_LE(std::fabs(la - lb), 1e-14 * std::fabs(l0) + 1e-15) << x0;
  }
  // Slightly wider: 1e-9 either side, against the reference.
  for (double x0 : {-5.0, 25.0})
    for (double dx : {-1e-9, 1e-9}) {
      const long double want = log_q_ref(x0 + dx);
      EXPECT_LE(std::fabs(log_q(x0 + dx) - want), std::max(3e-16L, 1e-14L * std::fabs(want))) << x0 + dx;
    }
}

// log_add_exp of two equal finite terms (eq. 11's two at pi0 = 1/2) takes a
// shortcut: the same double as the general formula with e^0 = 1, bit for bit;
// and the infinite and one-sided cases are as before.
TEST(LogAddExp, EqualTermsGiveTheGeneralFormulasDouble) {
  Rng rng(5, Purpose::planner);
  for (int i = 0; i < 10000; ++i) {
    const double x = -std::exp(40 * rng.uniform() - 20) * (i % 3 == 0 ? 1e-300 : 1.0);
    volatile double zero = x - x;
    const double general = x + std::log1p(std::exp(zero));
    const double shortcut = log_add_exp(x, x);
    ASSERT_EQ(std::memcmp(&general, &shortcut, sizeof general), 0) << x;
  }
  EXPECT_EQ(log_add_exp(-kInf, -kInf), -kInf);
  EXPECT_EQ(log_add_exp(-3.0, -kInf), -3.0);
  EXPECT_TRUE(std::isnan(log_add_exp(kInf, kInf)));  // inf - inf, as the formula gives
  EXPECT_DOUBLE_EQ(log_add_exp(0.0, 0.0), std::log(2.0));
}

TEST(QFunction, KnownValues) {
  // mpmath: Q(1) = 0.15865525393145705, Q(2) = 0.022750131948179207, Q(0) = 1/2.
  EXPECT_DOUBLE_EQ(q_function(0.0), 0.5);
  // Tolerance: 4 ulp relative (erfc in glibc is within ~1 ulp; the argument
  // x / sqrt 2 is rounded once).
  EXPECT_LE(rel_err(q_function(1.0), 0.15865525393145705L), 9e-16);
  EXPECT_LE(rel_err(q_function(2.0), 0.022750131948179207L), 9e-16);
  EXPECT_LE(rel_err(q_function(-1.0), 0.84134474606854295L), 9e-16);
}

TEST(DecisionThreshold, LogOddsOfAbsence) {
  // t = log((1 - pi0)/pi0): 0 for pi0 = 1/2 (exactly: log(1/2) - log(1/2)),
  // log 9 = 2.1972245773362196 for pi0 = 0.1, -log 9 for 0.9.
  EXPECT_EQ(decision_threshold(0.5), 0.0);
  EXPECT_NEAR(decision_threshold(0.1), kLog9, 1e-15);
  EXPECT_NEAR(decision_threshold(0.9), -kLog9, 1e-15);
}

// ---------------------------------------------------------------------------
// detection_logs (eq. 7)

TEST(DetectionLogs, TableOfEq7) {
  // pi_d = Q((t - S/2)/sqrt S), pi_f = Q((t + S/2)/sqrt S); mpmath values.
  struct V {
    double S, prior;
    double pd, one_m_pd, pf, one_m_pf;
  };
  const V table[] = {
      // t = 0, S = 4: arguments -1, +1: pi_d = Q(-1), pi_f = Q(1) = 1 - pi_d.
      {4.0, 0.5, 0.84134474606854295, 0.15865525393145705, 0.15865525393145705, 0.84134474606854295},
      // t = 0, S = 16: arguments -2, +2.
      {16.0, 0.5, 0.97724986805182079, 0.022750131948179207, 0.022750131948179207, 0.97724986805182079},
      // t = 0, S = 1: arguments -1/2, +1/2.
      {1.0, 0.5, 0.6914624612740131, 0.3085375387259869, 0.3085375387259869, 0.6914624612740131},
      // t = 0, S = 100: arguments -5, +5; 1 - pi_d = Q(5) = 2.87e-7 kept to full
      // relative accuracy (it is log Q(5), not log(1 - pi_d)).
      {100.0, 0.5, 0.99999971334842812, 2.8665157187919391e-7, 2.8665157187919391e-7, 0.99999971334842812},
      // pi0 = 0.1, t = log 9, S = 4: arguments (2.19722 - 2)/2 = 0.0986123,
      // (2.19722 + 2)/2 = 2.0986123.
      {4.0, 0.1, 0.46072305631770065, 0.53927694368229935, 0.017925546100343476, 0.98207445389965652},
      // pi0 = 0.9, t = -log 9: arguments -2.0986123, -0.0986123 (mirror image).
      {4.0, 0.9, 0.98207445389965653, 0.017925546100343469, 0.53927694368229941, 0.46072305631770059},
      // S = 1e-8, t = 0: arguments -+5e-5: pi_d = 1/2 + 5e-5 phi(0) = 0.500019947.
      {1e-8, 0.5, 0.50001994711401176, 0.49998005288598824, 0.49998005288598824, 0.50001994711401176},
  };
  for (const auto& v : table) {
    const auto d = detection_logs(v.S, decision_threshold(v.prior));
    SCOPED_TRACE(testing::Message() << "S = " << v.S << ", pi0 = " << v.prior);
    EXPECT_LE(rel_err(std::exp(d.log_pd), v.pd), 1e-14);
    EXPECT_LE(rel_err(std::exp(d.log_1m_pd), v.one_m_pd), 1e-14);
    EXPECT_LE(rel_err(std::exp(d.log_pf), v.pf), 1e-14);
    EXPECT_LE(rel_err(std::exp(d.log_1m_pf), v.one_m_pf), 1e-14);
  }
}

TEST(DetectionLogs, MatchesDirectQInPlainDoubles) {
  // Where pi_d, 1 - pi_d, pi_f, 1 - pi_f are all normal doubles (> 1e-300),
  // exp of the logs must equal Q evaluated directly with std::erfc, each of
  // the four computed as its own Q (never as 1 - something). Two roundings
  // bound the difference: exp() of a log of magnitude |L| turns one ulp of L
  // into a relative |L| * 1.1e-16, and erfc at the rounded argument x / sqrt 2
  // carries a relative x^2 * 1.1e-16. Tolerance 2.2e-16 (|L| + x^2) + 1e-15.
  // Measured: at most 0.88 of that; 2.7e-13 relative in the worst case
  // (pi0 = 0.9, S = 0.0038: |L| ~ 630).
  double max_rel = 0, max_ratio = 0;
  for (double prior : {0.5, 0.1, 0.9, 0.3}) {
    const double t = decision_threshold(prior);
    for (double S = 1e-6; S < 2e3; S *= 1.07) {
      const double r = std::sqrt(S), ad = (t - 0.5 * S) / r, af = (t + 0.5 * S) / r;
      const double arg[4] = {ad, -ad, af, -af};
      const auto d = detection_logs(S, t);
      const double got[4] = {d.log_pd, d.log_1m_pd, d.log_pf, d.log_1m_pf};
      for (int k = 0; k < 4; ++k) {
        const double want = 0.5 * std::erfc(arg[k] / std::sqrt(2.0));
        if (want < 1e-300) continue;
        const double e = rel_err(std::exp(got[k]), want);
        const double tol = 2.2e-16 * (std::fabs(got[k]) + arg[k] * arg[k]) + 1e-15;
        max_rel = std::max(max_rel, e);
        max_ratio = std::max(max_ratio, e / tol);
        EXPECT_LE(e, tol) << "S = " << S << " pi0 = " << prior << " k = " << k;
      }
    }
  }
  std::printf("detection_logs vs direct Q: max rel err %.3g, %.2f of tolerance\n", max_rel, max_ratio);
}

TEST(DetectionLogs, NoObservationIsThePriorsDecision) {
  // S = 0: L = 1, the decision is "present" iff pi0 > 1/2 (t < 0), so
  // pi_d = pi_f = 1 for pi0 > 1/2 and 0 for pi0 < 1/2 (and for pi0 = 1/2,
  // where the strict test llr > t with llr = t = 0 says "absent").
  const auto present = detection_logs(0.0, decision_threshold(0.9));
  EXPECT_EQ(present.log_pd, 0.0);
  EXPECT_EQ(present.log_pf, 0.0);
  EXPECT_EQ(present.log_1m_pd, -kInf);
  EXPECT_EQ(present.log_1m_pf, -kInf);
  for (double prior : {0.1, 0.5}) {
    const auto absent = detection_logs(0.0, decision_threshold(prior));
    EXPECT_EQ(absent.log_pd, -kInf) << prior;
    EXPECT_EQ(absent.log_pf, -kInf) << prior;
    EXPECT_EQ(absent.log_1m_pd, 0.0) << prior;
    EXPECT_EQ(absent.log_1m_pf, 0.0) << prior;
  }
  // Eq. 8 for an unsensed cell: min(pi0, 1 - pi0) (paper, after eq. 8).
  EXPECT_DOUBLE_EQ(local_error_probability(0.0, 0.9), 0.1 * 1.0 + 0.0);  // pi0 (1 - 1) + (1 - pi0) 1
  EXPECT_DOUBLE_EQ(local_error_probability(0.0, 0.1), 0.1);              // pi0 (1 - 0) + (1 - pi0) 0
  EXPECT_DOUBLE_EQ(local_error_probability(0.0, 0.5), 0.5);
  // The information of an unsensed cell is 0.
  for (double t : {0.0, kLog9, -kLog9}) EXPECT_EQ(information(0.0, t), 0.0);
}

TEST(DetectionLogs, TinyInformationWithAStrongPrior) {
  // S = 1e-8, pi0 = 0.1: arguments (log 9 -+ 5e-9)/1e-4 = 21972.2457 and
  // 21972.2458: both probabilities underflow (pi_d = 1.03e-104834259, mpmath)
  // but their logs are finite: log pi_d = -241389801.980378,
  // log pi_f = -241389804.17760258 (mpmath), and 1 - pi = 1 exactly.
  const auto d = detection_logs(1e-8, decision_threshold(0.1));
  EXPECT_NEAR(d.log_pd, -241389801.980378, 241389801.980378 * 1e-12);
  EXPECT_NEAR(d.log_pf, -241389804.17760258, 241389804.17760258 * 1e-12);
  EXPECT_EQ(d.log_1m_pd, 0.0);
  EXPECT_EQ(d.log_1m_pf, 0.0);
  // The mirror prior: pi_d = pi_f = 1 - tiny.
  const auto m = detection_logs(1e-8, decision_threshold(0.9));
  EXPECT_EQ(m.log_pd, 0.0);
  EXPECT_EQ(m.log_pf, 0.0);
  EXPECT_NEAR(m.log_1m_pd, -241389804.17760258, 241389804.17760258 * 1e-12);
  EXPECT_NEAR(m.log_1m_pf, -241389801.980378, 241389801.980378 * 1e-12);
}

TEST(DetectionLogs, HugeInformation) {
  // S = 1e6, t = 0: arguments -+1e6/2/1e3 = -+500. pi_d = 1 - Q(500),
  // log(1 - pi_d) = log Q(500) = -125000 - log(500 sqrt(2 pi)) - 1/500^2 + ...
  // = -125000 - 6.2146081 - 0.9189385 - 0.000004 = -125007.13355063159
  // (mpmath). Same for pi0 = 0.1 with arguments
  // (2.197 -+ 5e5)/1e3.
  for (double prior : {0.5, 0.1, 0.9}) {
    const double t = decision_threshold(prior);
    const double ad = (t - 5e5) / 1e3, af = (t + 5e5) / 1e3;
    const auto d = detection_logs(1e6, t);
    EXPECT_EQ(d.log_pd, 0.0) << prior;    // -Q(499.99...) rounds to -0
    EXPECT_EQ(d.log_1m_pf, 0.0) << prior;
    EXPECT_LE(rel_err(d.log_1m_pd, log_q_series(-ad)), 1e-15) << prior;
    EXPECT_LE(rel_err(d.log_pf, log_q_series(af)), 1e-15) << prior;
  }
  EXPECT_NEAR(detection_logs(1e6, 0.0).log_pf, -125007.13355063159, 125007.2 * 1e-15);
}

// ---------------------------------------------------------------------------
// local_error_probability (eq. 8) against a Monte Carlo of the detector

TEST(LocalErrorProbability, MatchesMonteCarloOfTheSequentialDetector) {
  // A cell sensed at 5 instants from distances d_k (m), A = 1, nu = 0.5,
  // eps = 1 (eq. 16: sigma^2 = 0.5 d^2 + 1 = 1.125, 2.125, 4.125, 3, 1.5):
  // S = sum A^2/sigma^2 = 0.889 + 0.471 + 0.242 + 0.333 + 0.667 = 2.602.
  // Each trial draws the target with prior pi0, y_k = A target + sigma_k n_k,
  // sums llr = sum (2 A y_k - A^2)/(2 sigma_k^2) (eq. 6) and decides llr > t.
  // With N = 400000 trials, the empirical pi_d (over the ~N pi0 trials with a
  // target), pi_f (the others) and pi_e must be within 4.5 binomial standard
  // errors sqrt(p (1 - p) / n) of eq. 7 / eq. 8 (two-sided 7e-6 per check).
  // Measured: all 12 within 1.6 standard errors (printed as "se").
  SensingConfig cfg;
  cfg.A = 1.0, cfg.nu = 0.5, cfg.epsilon = 1.0, cfg.range_m = 3.0;
  const SensingModel model(cfg, Grid(10, 10, 0.5));
  const double dist[] = {0.5, 1.5, 2.5, 2.0, 1.0};
  double S = 0;
  for (double d : dist) S += cfg.A * cfg.A / model.noise_variance(d);
  EXPECT_NEAR(S, 1 / 1.125 + 1 / 2.125 + 1 / 4.125 + 1 / 3.0 + 1 / 1.5, 1e-15);
  constexpr int N = 400000;
  for (double prior : {0.5, 0.1, 0.9, 0.3}) {
    const double t = decision_threshold(prior);
    Rng rng(2024, Purpose::sensing, static_cast<std::uint64_t>(prior * 1000));
    long n1 = 0, n0 = 0, det = 0, fa = 0, err = 0;
    for (int i = 0; i < N; ++i) {
      const bool target = rng.uniform() < prior;
      double llr = 0;
      for (double d : dist) {
        const double var = model.noise_variance(d);
        const double y = (target ? cfg.A : 0.0) + std::sqrt(var) * rng.normal();
        llr += (2 * cfg.A * y - cfg.A * cfg.A) / (2 * var);
      }
      const bool u = llr > t;
      (target ? n1 : n0) += 1;
      if (target && u) ++det;
      if (!target && u) ++fa;
      if (u != target) ++err;
    }
    const auto d = detection_logs(S, t);
    const double pd = std::exp(d.log_pd), pf = std::exp(d.log_pf);
    const double pe = local_error_probability(S, prior);
    EXPECT_NEAR(pe, prior * (1 - pd) + (1 - prior) * pf, 1e-15);  // eq. 8
    auto se = [](double p, long n) { return std::sqrt(p * (1 - p) / static_cast<double>(n)); };
    const double emp_pd = static_cast<double>(det) / n1, emp_pf = static_cast<double>(fa) / n0,
                 emp_pe = static_cast<double>(err) / N;
    SCOPED_TRACE(testing::Message() << "pi0 = " << prior << " pd " << pd << " pf " << pf << " pe " << pe);
    EXPECT_NEAR(emp_pd, pd, 4.5 * se(pd, n1));
    EXPECT_NEAR(emp_pf, pf, 4.5 * se(pf, n0));
    EXPECT_NEAR(emp_pe, pe, 4.5 * se(pe, N));
    std::printf("pi0 %.1f: pd %.5f (MC %.5f, %.2f se)  pf %.5f (MC %.5f, %.2f se)  pe %.5f (MC %.5f, %.2f se)\n",
                prior, pd, emp_pd, (emp_pd - pd) / se(pd, n1), pf, emp_pf, (emp_pf - pf) / se(pf, n0), pe, emp_pe,
                (emp_pe - pe) / se(pe, N));
  }
}

// ---------------------------------------------------------------------------
// information(S, t) and its derivative

// I(S, 0) in long double: pi_d = (1 + e)/2, 1 - pi_d = (1 - e)/2 with
// e = erf(x / sqrt 2), x = sqrt(S)/2, so 4 pi_d (1 - pi_d) = 1 - e^2 and
// I = -1/2 log(1 - e^2): log1p(-e^2) while e is small, else with
// c = erfc = 1 - e, 1 - e^2 = c (2 - c).
long double information_half_ref(long double S) {
  const long double z = std::sqrt(S) / 2 / std::sqrt(2.0L);
  if (z < 0.5L) {
    const long double e = std::erf(z);
    return -0.5L * std::log1p(-e * e);
  }
  const long double c = std::erfc(z);
  return -0.5L * std::log(c * (2 - c));
}

TEST(Information, EqualsThePapersKLAtPriorOneHalf) {
  // t = 0: pi_f = Q(S/2/sqrt S) = 1 - pi_d, so B = 2 sqrt(pi_d (1 - pi_d)) and
  // I = -log B = KL(pi_d) (Sec. IV-B).
  // (a) information(S, 0) against the long double form above, S in
  //     [1e-6, 1e4]: the library sums logs of magnitude ~log 2 and so has an
  //     absolute error of a few 1e-16 however small I is. Tolerance
  //     4e-16 + 1e-14 I. Measured: max abs err <= 1.8e-16 for S < 1 (relative
  //     ~2e-9 at S = 1e-6 where I = 8e-8), max rel err 1.2e-15 for S >= 1.
  // (b) kl_from_half(pi_d) with pi_d = exp(log_pd) in the range where pi_d is
  //     representable with enough digits in 1 - pi_d: kl_from_half forms
  //     1 - pi_d in double, which keeps ~16 - log10(1/(1 - pi_d)) digits; up
  //     to S = 100 (1 - pi_d = 2.9e-7) that is 4e-10 relative in 1 - pi_d,
  //     ~1e-11 relative in I = 6.84. Tolerance 4e-16 + 1e-10 I.
  double max_abs = 0, max_rel = 0, max_rel_kl = 0;
  for (double S = 1e-6; S <= 1e4; S *= 1.05) {
    const long double want = information_half_ref(S);
    const double got = information(S, 0.0);
    const double e = static_cast<double>(std::fabs(got - want));
    if (S < 1.0) max_abs = std::max(max_abs, e);
    if (S >= 1.0) max_rel = std::max(max_rel, e / static_cast<double>(want));
    EXPECT_LE(e, 4e-16 + 1e-14 * want) << S;
    if (S <= 100.0) {
      const double kl = kl_from_half(std::exp(detection_logs(S, 0.0).log_pd));
      EXPECT_LE(std::fabs(kl - got), 4e-16 + 1e-10 * got) << S;
      if (S >= 1.0) max_rel_kl = std::max(max_rel_kl, std::fabs(kl - got) / got);
    }
  }
  std::printf("information(S, 0) vs long double: max abs err %.3g (S < 1), max rel err %.3g (S >= 1); "
              "|KL(pd) - I| / I <= %.3g on [1, 100]\n",
              max_abs, max_rel, max_rel_kl);
  // mpmath (40 digits): I(1, 0) = 0.07928190788119219, I(100, 0) = 6.839352159760224.
  EXPECT_NEAR(information(1.0, 0.0), 0.07928190788119219, 1e-15);
  EXPECT_NEAR(information(100.0, 0.0), 6.839352159760224, 1e-13);
  // Small S: pi_d = 1/2 + sqrt(S) phi(0)/2, I = -1/2 log(1 - 4 (pi_d - 1/2)^2)
  // = S/(4 pi) + O(S^2): at S = 1e-8, 7.9577e-10.
  EXPECT_NEAR(information(1e-8, 0.0), 1e-8 / (4 * M_PI), 1e-8 / (4 * M_PI) * 1e-6);
}

// I(S, 0) for large S, from the large-x form of log Q: with x = sqrt(S)/2,
// pi_d = 1 - Q(x), pi_f = Q(x), so
//   I = -log 2 - 1/2 log Q(x) - 1/2 log(1 - Q(x))
// and log Q(x) = -x^2/2 - log(x sqrt(2 pi)) + log(1 - 1/x^2 + 3/x^4 - ...),
// log(1 - Q(x)) = -Q(x) + ... (below 1e-50 for S >= 1000), hence
//   I = S/16 + 1/2 log(sqrt(S)/2) + 1/4 log(2 pi) - log 2 - 1/2 log(series).
long double information_asymptotic(long double S) {
  const long double x = std::sqrt(S) / 2;
  return -std::log(2.0L) - 0.5L * log_q_series(x);
}

TEST(Information, FiniteMonotoneAndAsymptoticUpToOneMillion) {
  // mpmath: I(1e3, 0) = 63.64866769927861, I(1e4, 0) = 626.722533389150,
  // I(1e6, 0) = 62502.87362813523 (= 62500 + 1/2 log 500 + 1/4 log 2 pi - log 2
  // + O(1/S)).
  EXPECT_NEAR(information(1e3, 0.0), 63.64866769927861, 63.6 * 1e-14);
  EXPECT_NEAR(information(1e4, 0.0), 626.722533389150, 626.7 * 1e-14);
  EXPECT_NEAR(information(1e6, 0.0), 62502.87362813523, 62502.9 * 1e-14);
  for (long double S : {1e3L, 1e4L, 1e5L, 1e6L, 1e8L})
    EXPECT_LE(rel_err(information(static_cast<double>(S), 0.0), information_asymptotic(S)), 1e-14) << S;

  // With t != 0 the tails are tilted: 1 - pi_d ~ Q(x - t/sqrt S),
  // pi_f ~ Q(x + t/sqrt S), whose square roots are sqrt(Q(x)) e^{+-t/4}
  // (1 + O(1/S)); so B(S, t) = B(S, 0) cosh(t/4) (1 + O(1/S)) and
  //   I(S, t) - I(S, 0) -> -log cosh(t/4) = -0.143841 for t = +-log 9.
  // mpmath: the remainder is 1.1e-5 at S = 1e4 and 1.1e-7 at S = 1e6.
  for (double t : {kLog9, -kLog9}) {
    EXPECT_NEAR(information(1e4, t) - information(1e4, 0.0), -std::log(std::cosh(t / 4)), 2e-5);
    EXPECT_NEAR(information(1e6, t) - information(1e6, 0.0), -std::log(std::cosh(t / 4)), 3e-7);
  }

  // Monotone and finite on a geometric sweep 1e-8 .. 1e6 (600 points per
  // decade) for t = 0 and +-log 9: more information never reduces I.
  for (double t : {0.0, kLog9, -kLog9}) {
    double prev = information(0.0, t);
    for (int i = 0; i <= 8400; ++i) {
      const double S = 1e-8 * std::pow(10.0, i / 600.0);
      const double I = information(S, t);
      ASSERT_TRUE(std::isfinite(I)) << S;
      ASSERT_GE(I, prev) << "S = " << S << " t = " << t;
      prev = I;
    }
  }
}

TEST(Information, DerivativeMatchesCentralDifference) {
  // dI/du at u = sqrt S against the fourth-order central difference
  //   [8 (f(u+h) - f(u-h)) - (f(u+2h) - f(u-2h))] / 12h,  f(u) = I(u^2, t),
  // with h = 1e-3 max(u, 1). Truncation h^4 f^(5) / 30: for t = +-log 9 near
  // u = 0.7, where I rises like exp(-t^2 / 2u^2), each derivative gains a
  // factor ~ t^2/u^3 = 14, so f^(5) ~ 5e5 f' and the error is ~2e-8 relative
  // (a plain central difference with h = 1e-4 is already off by 1.3e-7 there).
  // Rounding: eps I / h < 1e-11 relative. Tolerance 1e-7 relative + 1e-12.
  // Measured: max relative difference 1.4e-10.
  double worst = 0;
  for (double t : {0.0, kLog9, -kLog9}) {
    for (double u : {0.02, 0.1, 0.3, 0.7, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0, 13.0, 21.0, 40.0, 63.9, 100.0, 300.0, 1000.0}) {
      const double h = 1e-3 * std::max(u, 1.0);
      auto f = [&](double v) { return information(v * v, t); };
      const double fd = (8 * (f(u + h) - f(u - h)) - (f(u + 2 * h) - f(u - 2 * h))) / (12 * h);
      const double an = information_du(u, t);
      ASSERT_TRUE(std::isfinite(an));
      const double e = std::fabs(an - fd);
      EXPECT_LE(e, 1e-7 * std::fabs(fd) + 1e-12) << "u = " << u << " t = " << t << " fd " << fd << " an " << an;
      if (std::fabs(fd) > 1e-6) worst = std::max(worst, e / std::fabs(fd));
    }
  }
  std::printf("information_du vs central difference: max rel err %.3g\n", worst);
  // Closed forms: t = 0, small u: I = u^2/(4 pi) + O(u^4), I' = u/(2 pi).
  EXPECT_NEAR(information_du(1e-3, 0.0), 1e-3 / (2 * M_PI), 1e-9);
  // Large u: I = u^2/16 + 1/2 log u + const - ..., I' = u/8 + 1/(2u) + O(1/u^3).
  EXPECT_NEAR(information_du(1000.0, 0.0), 125.0 + 0.0005, 1e-6);
  EXPECT_EQ(information_du(0.0, 0.0), 0.0);
}

// ---------------------------------------------------------------------------
// InformationTable

TEST(InformationTable, MatchesInformationOnADenseSweep) {
  // 2,000,001 points uniform in S on [0, 5000] plus 200,001 uniform in
  // u = sqrt S on [0, 2] (the table's own variable; dense near S = 0), for
  // t in {0, log 9, -log 9}. Required: max abs error < 1e-9.
  // Measured: 1.1e-12 (t = 0); 7.3e-10 at S = 0.308 (u = 0.555) for
  // t = +-log 9, where f(u) = I(u^2, t) turns on like exp(-t^2 / 2u^2) and
  // the cubic Hermite error h^4 max|f''''| / 384 (h = 1/64) is largest.
  // NOTE: detection.hpp states "absolute error below 1e-10 (tested)"; that
  // holds for t = 0 only. The brief's bound 1e-9 holds for all three.
  for (double t : {0.0, kLog9, -kLog9}) {
    const InformationTable table(t);
    EXPECT_EQ(table.threshold(), t);
    double max_err = 0, at = 0;
    auto check = [&](double S) {
      const double e = std::fabs(table(S) - information(S, t));
      if (e > max_err) max_err = e, at = S;
    };
    for (int i = 0; i <= 2000000; ++i) check(i * 0.0025);
    for (int i = 0; i <= 200000; ++i) {
      const double u = i * 1e-5;
      check(u * u);
    }
    EXPECT_LT(max_err, 1e-9) << "t = " << t;
    EXPECT_EQ(table(0.0), 0.0);
    // Beyond the table (u >= 64, S >= 4096) it is the exact formula.
    EXPECT_EQ(table(4500.0), information(4500.0, t));
    EXPECT_EQ(table(1e6), information(1e6, t));
    std::printf("InformationTable t = %+.4f: max abs err %.3g at S = %.6g\n", t, max_err, at);
  }
  // shared() returns one table per threshold.
  EXPECT_EQ(InformationTable::shared(0.0), InformationTable::shared(0.0));
  EXPECT_NE(InformationTable::shared(0.0), InformationTable::shared(kLog9));
  EXPECT_EQ(InformationTable::shared(kLog9)->threshold(), kLog9);
}

// increments(s, w, n, base) is the scalar lookup's I(s + w[i]) - base bit for
// bit, whatever its lanes do: arguments spread over every octave
// (log-uniform, and on the octaves' and intervals' edges), below 1 and beyond
// the table (done one at a time inside a group of four), 0 and infinity,
// shifted by s and not, and every length from 0 to 13 (the last group
// overlapping the one before it).
TEST(InformationTable, IncrementsEqualTheScalarLookupBitForBit) {
  auto same = [](double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; };
  for (const double t : {0.0, kLog9}) {
    const InformationTable table(t);
    std::vector<double> w;
    Rng rng(17, Purpose::targets);
    for (int i = 0; i < 20000; ++i) w.push_back(std::exp2(13.0 * rng.uniform()));  // [1, 8192)
    for (int e = 0; e <= 13; ++e)
      for (int k = 0; k < 128; ++k) {
        const double edge = std::ldexp(1.0 + k / 128.0, e);
        w.insert(w.end(), {edge, std::nextafter(edge, 0.0), std::nextafter(edge, kInf)});
      }
    for (int i = 0; i < 64; ++i) w.push_back(rng.uniform());  // below the octaves
    w.insert(w.end(), {0.0, 4095.999999, 4096.0, 1e6, kInf});
    for (const auto& [s, base] : {std::pair{0.0, 0.0}, std::pair{3.25, 0.7}, std::pair{1e-3, -2.5}}) {
      std::vector<double> out(w.size());
      table.increments(s, w.data(), w.size(), base, out.data());
      std::size_t differ = 0;
      for (std::size_t i = 0; i < w.size(); ++i) differ += !same(out[i], table(s + w[i]) - base);
      EXPECT_EQ(differ, 0u) << "t = " << t << ", s = " << s;
      for (std::size_t n = 0; n <= 13; ++n) {
        std::vector<double> z(n + 1, -1.0);
        table.increments(s, w.data() + 5, n, base, z.data());
        for (std::size_t i = 0; i < n; ++i)
          EXPECT_TRUE(same(z[i], table(s + w[5 + i]) - base)) << "n = " << n << ", i = " << i;
        EXPECT_EQ(z[n], -1.0) << "n = " << n << ": wrote past the end";
      }
    }
  }
}

// ---------------------------------------------------------------------------
// SensingModel (eq. 16)

TEST(SensingModel, DiskOfThreeMetresOnHalfMetreCells) {
  // Offsets with 0.5 sqrt(dx^2 + dy^2) < 3 m, i.e. dx^2 + dy^2 < 36 (strict:
  // the 4 cells at exactly 3 m, (+-6, 0) and (0, +-6), are out). Per column dx:
  // |dx| <= 3: |dy| <= 5 (11 cells); |dx| = 4: dy^2 < 20, |dy| <= 4 (9);
  // |dx| = 5: dy^2 < 11, |dy| <= 3 (7). Total 11 + 2 (11 + 11 + 11 + 9 + 7) = 109.
  SensingConfig cfg;  // A = 5, nu = 0.5, eps = 1, range 3 m (the paper's)
  const Grid grid(60, 60, 0.5);
  const SensingModel model(cfg, grid);
  ASSERT_EQ(model.disk().size(), 109u);
  EXPECT_EQ(model.A(), 5.0);
  // Every cell: weight A^2/(nu d^2 + eps), noise_std = sqrt(nu d^2 + eps);
  // row-major order (dy, then dx); all distinct.
  for (std::size_t k = 0; k < model.disk().size(); ++k) {
    const auto& c = model.disk()[k];
    const double d = 0.5 * std::sqrt(double(c.dx * c.dx + c.dy * c.dy));
    EXPECT_LT(d, 3.0);
    EXPECT_NEAR(c.weight, 25.0 / (0.5 * d * d + 1.0), 1e-14);
    EXPECT_NEAR(c.noise_std, std::sqrt(0.5 * d * d + 1.0), 1e-15);
    if (k > 0) {
      const auto& p = model.disk()[k - 1];
      EXPECT_TRUE(p.dy < c.dy || (p.dy == c.dy && p.dx < c.dx)) << k;
    }
  }
  // Test vectors: (dx, dy) -> weight.
  struct V {
    int dx, dy;
    double weight;
  };
  const V table[] = {
      {0, 0, 25.0},                  // d = 0: sigma^2 = eps = 1
      {1, 0, 25.0 / 1.125},          // d = 0.5: 0.5 * 0.25 + 1 = 1.125 -> 22.2222
      {0, -5, 25.0 / 4.125},         // d = 2.5: 0.5 * 6.25 + 1 = 4.125 -> 6.0606
      {3, 4, 25.0 / 4.125},          // d = 2.5 as well
      {4, 4, 25.0 / 5.0},            // d = 2 sqrt 2 = 2.828: 0.5 * 8 + 1 = 5
      {5, -3, 25.0 / 5.25},          // d = 0.5 sqrt 34 = 2.915: 0.5 * 8.5 + 1 = 5.25
  };
  for (const auto& v : table) {
    const auto it = std::find_if(model.disk().begin(), model.disk().end(),
                                 [&](const DiskCell& c) { return c.dx == v.dx && c.dy == v.dy; });
    ASSERT_NE(it, model.disk().end()) << v.dx << "," << v.dy;
    EXPECT_NEAR(it->weight, v.weight, 1e-14) << v.dx << "," << v.dy;
  }
  for (const auto& o : {std::pair{6, 0}, {0, -6}, {5, 4}, {4, 5}})  // d = 3, 3, 3.2, 3.2: outside
    EXPECT_TRUE(std::none_of(model.disk().begin(), model.disk().end(),
                             [&](const DiskCell& c) { return c.dx == o.first && c.dy == o.second; }))
        << o.first << "," << o.second;
  EXPECT_DOUBLE_EQ(model.noise_variance(2.0), 3.0);  // 0.5 * 4 + 1
}

TEST(SensingModel, ForEachClipsTheDiskToTheGrid) {
  // At the corner cell (0, 0) only the quadrant dx, dy >= 0 is inside:
  // dx = 0..3: dy = 0..5 (6 each), dx = 4: 0..4 (5), dx = 5: 0..3 (4) -> 33.
  SensingConfig cfg;
  const Grid grid(60, 60, 0.5);
  const SensingModel model(cfg, grid);
  int n = 0;
  double S = 0;
  model.for_each(grid, grid.index(0, 0), [&](Cell c, const DiskCell& d) {
    EXPECT_EQ(grid.ix(c), d.dx);
    EXPECT_EQ(grid.iy(c), d.dy);
    ++n;
    S += d.weight;
  });
  EXPECT_EQ(n, 33);
  EXPECT_GT(S, 0);
  n = 0;
  model.for_each(grid, grid.index(30, 30), [&](Cell c, const DiskCell& d) {
    EXPECT_EQ(grid.ix(c), 30 + d.dx);
    EXPECT_EQ(grid.iy(c), 30 + d.dy);
    ++n;
  });
  EXPECT_EQ(n, 109);
}

}  // namespace
}  // namespace cas
