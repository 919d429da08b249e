// The exact error probability of the fused decision (error_probability.hpp):
// against a Monte Carlo of the whole chain (robot decisions of eqs. 3-7, the
// link of eq. 2, the fusion of eq. 9) at a fixed seed; the single-robot,
// high-SNR closed form (eq. 8); never above the s = 1/2 bound of eqs. 10-11
// at the SNRs the base station keeps; and, over seeds of the paper scenario
// with targets drawn at density pi0, against the empirical error.
#include <gtest/gtest.h>

#include <functional>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "cas/channel.hpp"
#include "cas/detection.hpp"
#include "cas/error_probability.hpp"
#include "cas/fusion.hpp"
#include "cas/rng.hpp"
#include "cas/simd.hpp"
#include "simulation.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

struct Case {
  std::vector<double> S, snr;
  double prior;
};

// The whole chain, `draws` times: target ~ Bernoulli(pi0); each robot's LLR
// sum ~ N(+-S/2, S) (eq. 3-5), bit u = [llr > t]; z = sqrt(snr) u~ + w with
// sigma = 1 (eq. 2), a = 2 sqrt(snr) z; fused "present" iff sum of eq. 9 > t.
double monte_carlo(const Case& c, long draws, std::uint64_t seed) {
  const double t = decision_threshold(c.prior);
  std::vector<DetectionLogs> logs;
  for (double S : c.S) logs.push_back(detection_logs(S, t));
  Rng rng(seed, Purpose::sensing);
  long errors = 0;
  for (long k = 0; k < draws; ++k) {
    const bool target = rng.uniform() < c.prior;
    double sum = 0;
    for (std::size_t i = 0; i < c.S.size(); ++i) {
      const double llr = (target ? 0.5 : -0.5) * c.S[i] + std::sqrt(c.S[i]) * rng.normal();
      const double u = llr > t ? 1.0 : -1.0, h = std::sqrt(c.snr[i]);
      const double z = h * u + rng.normal();
      sum += log_lr_received(logs[i], 2 * h * z);
    }
    errors += (sum > t) != target;
  }
  return static_cast<double>(errors) / draws;
}

double exact(const Case& c, double snr_min, bool* snr_free = nullptr) {
  const double t = decision_threshold(c.prior);
  std::vector<FusedTerm> terms;
  for (std::size_t i = 0; i < c.S.size(); ++i) terms.push_back({detection_logs(c.S[i], t), c.snr[i]});
  const auto e = fused_error_probability(terms, c.prior, t, snr_min);
  if (snr_free) *snr_free = e.snr_free;
  return e.p;
}

TEST(FusedErrorProbability, MatchesAMonteCarloOfTheWholeChain) {
  // Low SNRs (0, 3, 6 dB) make the link's errors and the soft terms matter,
  // so the exact integral paths are exercised; 22 dB is the paper's threshold.
  // 4e5 draws each: tolerance 4 binomial SDs (seed 5).
  const std::vector<Case> cases{
      {{4.0}, {1.0}, 0.5},
      {{25.0}, {2.0}, 0.5},
      {{4.0, 9.0}, {1.0, 4.0}, 0.5},
      {{2.0, 6.0, 12.0}, {2.0, 1.0, 4.0}, 0.5},
      {{9.0, 9.0}, {158.5, 158.5}, 0.5},
      {{3.0, 16.0}, {4.0, 158.5}, 0.3},
      {{30.0, 1.0, 5.0}, {1.0, 1.0, 1.0}, 0.7},
  };
  const long draws = 400000;
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const double p = exact(cases[k], 0.0), mc = monte_carlo(cases[k], draws, 5 + k);
    const double sd = std::sqrt(p * (1 - p) / draws);
    EXPECT_NEAR(mc, p, 4 * sd + 1e-6) << "case " << k;
    std::printf("case %zu: exact %.6f, Monte Carlo %.6f (%.2f SD)\n", k, p, mc, (mc - p) / sd);
  }
}

TEST(FusedErrorProbability, OneRobotAtHighSnrIsTheLocalErrorOfEq8) {
  // At 22 dB the link flips a bit with probability Q(sqrt(158)) ~ 1e-36, so
  // the fused error is the robot's own, pi0 (1 - pi_d) + (1 - pi0) pi_f.
  for (double prior : {0.5, 0.1, 0.9})
    for (double S : {0.01, 1.0, 25.0, 400.0, 1e4}) {
      bool free = false;
      const double p = exact({{S}, {158.5}, prior}, 158.5, &free);
      EXPECT_NEAR(p, local_error_probability(S, prior), 1e-12 * std::max(1.0, 1 / p)) << S << " " << prior;
      EXPECT_TRUE(free);
    }
  // The example: S = 25 at pi0 = 1/2, exact 0.0062 where the bound is 0.079.
  const double p = exact({{25.0}, {158.5}, 0.5}, 158.5);
  EXPECT_NEAR(p, 0.00621, 5e-5);
}

TEST(FusedErrorProbability, NeverAboveTheBoundAtTheKeptSnrs) {
  // Eq. 10-11 (s = 1/2) bounds the error of the high-SNR fused test; at every
  // SNR the base station keeps (>= 22 dB) the exact value stays below it.
  Rng rng(9, Purpose::sensing);
  for (int k = 0; k < 2000; ++k) {
    const int n = 1 + static_cast<int>(rng.below(4));
    Case c{{}, {}, rng.uniform() < 0.5 ? 0.5 : 0.05 + 0.9 * rng.uniform()};
    double sum_log_b = 0;
    const double t = decision_threshold(c.prior);
    for (int i = 0; i < n; ++i) {
      c.S.push_back(std::exp(6 * rng.uniform() - 3) * 10);
      c.snr.push_back(158.5 * std::exp(4 * rng.uniform()));
      sum_log_b += log_bhattacharyya(detection_logs(c.S.back(), t));
    }
    const double bound = std::exp(log_error_bound(c.prior, sum_log_b));
    EXPECT_LE(exact(c, 158.5), bound * (1 + 1e-12)) << k;
  }
}

std::vector<PreparedTerm> prepared(const Case& c, double snr_min) {
  const double t = decision_threshold(c.prior);
  std::vector<PreparedTerm> out;
  for (std::size_t i = 0; i < c.S.size(); ++i) {
    const DetectionLogs d = detection_logs(c.S[i], t);
    out.push_back({{d, c.snr[i]}, term_bounds(d, snr_min)});
  }
  return out;
}

TEST(FusedErrorProbability, TheGridMethodBracketsTheSumOverBitPatterns) {
  // Up to kMaxExactTerms maps both methods apply: the grid's bracket must
  // hold the exact sum (to its 1e-9), at the kept SNRs (22 dB and up, where
  // the terms are nearly two atoms) and at low ones (0-6 dB: soft terms, the
  // links' SNR-dependent distributions on the grid), at pi0 = 1/2 and others.
  Rng rng(21, Purpose::sensing);
  double widest = 0;
  int free_cases = 0;
  for (int k = 0; k < 600; ++k) {
    const bool high = k % 2 == 0;
    // (At low SNR the exact method's nested quadrature costs exponentially in
    // n: 2 maps there.)
    const int n = high ? 2 + static_cast<int>(rng.below(kMaxExactTerms - 1)) : 2;
    Case c{{}, {}, k % 3 == 0 ? 0.5 : 0.1 + 0.8 * rng.uniform()};
    const double snr_min = high ? 158.5 : 1.0;
    for (int i = 0; i < n; ++i) {
      c.S.push_back(std::exp(7 * rng.uniform() - 3));  // 0.05 .. 55
      c.snr.push_back(snr_min * std::exp(rng.uniform() * (high ? 3 : 1.4)));
    }
    const double t = decision_threshold(c.prior);
    const auto terms = prepared(c, snr_min);
    const CellErrorProbability ex = prepared_error_probability(terms, c.prior, t);
    const CellErrorProbability g = grid_error_probability(terms, c.prior, t);
    ASSERT_TRUE(ex.exact);
    EXPECT_FALSE(g.exact);
    EXPECT_NEAR(g.p, ex.p, g.halfwidth + 2e-9) << "case " << k << " n " << n;
    if (high) {
      EXPECT_LE(g.halfwidth, 1e-8) << "case " << k;  // the grid reaches its tolerance
    }
    widest = std::max(widest, g.halfwidth);
    free_cases += g.snr_free;
    // The SNR-free result holds at any SNR >= snr_min: at 4x the links' SNR the same.
    if (g.snr_free) {
      Case c4 = c;
      for (double& s : c4.snr) s *= 4;
      EXPECT_NEAR(grid_error_probability(prepared(c4, snr_min), c.prior, t).p, g.p, 2 * g.halfwidth + 2e-9) << k;
    }
  }
  std::printf("widest half-width %.3g, SNR-free in %d of 600\n", widest, free_cases);
  EXPECT_GT(free_cases, 250);  // all the high-SNR cases, about
}

TEST(FusedErrorProbability, CrowdedCellsMatchAMonteCarloOfTheWholeChain) {
  // Beyond kMaxExactTerms maps (a large team's crowded cells): the grid
  // method against the whole chain, strong maps (S 4-40) and weak ones (S
  // 0.5-1.1, whose sums crowd the threshold: the hardest case for a grid),
  // at 22 dB and at low SNRs. Tolerance: 4 binomial SDs plus the half-width.
  // The half-width each reaches is checked too (`widest`, about twice what
  // the method reaches, as the README states it): at the kept SNRs the terms
  // are nearly two atoms and the bracket closes to the 1e-8 sought, or
  // nearly, within the work budget; at 0-3 dB every term spreads over the
  // grid, the work grows with the square of the bins and stops the
  // refinement early.
  struct Crowd {
    int n;
    double s0, ds, snr, prior, widest;
  };
  const std::vector<Crowd> crowds{{9, 0.5, 0.01, 200, 0.5, 1e-8},    {12, 4.0, 3.0, 158.5, 0.5, 1e-8},
                                  {16, 0.5, 0.04, 2.0, 0.5, 3e-4},   {24, 1.0, 0.05, 158.5, 0.3, 2e-8},
                                  {32, 0.5, 0.01, 200, 0.5, 1.2e-7}, {64, 0.5, 0.01, 200, 0.5, 1.2e-7},
                                  {64, 0.05, 0.002, 1.0, 0.5, 2e-2}};
  const long draws = 200000;
  for (std::size_t k = 0; k < crowds.size(); ++k) {
    const Crowd& w = crowds[k];
    Case c{{}, {}, w.prior};
    for (int i = 0; i < w.n; ++i) c.S.push_back(w.s0 + w.ds * i), c.snr.push_back(w.snr * (1 + 0.01 * i));
    const double snr_min = w.snr;
    const double t = decision_threshold(c.prior);
    const CellErrorProbability g = grid_error_probability(prepared(c, snr_min), c.prior, t);
    const double mc = monte_carlo(c, draws, 40 + k), sd = std::sqrt(g.p * (1 - g.p) / draws);
    EXPECT_NEAR(mc, g.p, 4 * sd + g.halfwidth + 1e-6) << "crowd " << k;
    EXPECT_LE(g.halfwidth, w.widest) << "crowd " << k;
    std::printf("crowd %zu (n %d): grid %.6f +- %.2g, Monte Carlo %.6f (%.2f SD)\n", k, w.n, g.p, g.halfwidth, mc,
                (mc - g.p) / sd);
  }
}

TEST(FusedErrorProbability, SoftLinksOfThreeOrMoreMapsGoToTheGrid) {
  // With a low SNR threshold (0 dB) some bit patterns are left undecided by
  // the box; for 3+ maps their nested quadrature would cost exponentially
  // (8 maps: hours), so such a cell goes to the grid method: it returns at
  // once, flagged, and agrees with the whole chain's Monte Carlo.
  for (int n : {3, 5, 8}) {
    Case c{{}, {}, 0.5};
    for (int i = 0; i < n; ++i) c.S.push_back(2.0 + 1.5 * i), c.snr.push_back(1.0 + 0.3 * i);
    const double t = decision_threshold(c.prior);
    std::vector<FusedTerm> terms;
    for (std::size_t i = 0; i < c.S.size(); ++i) terms.push_back({detection_logs(c.S[i], t), c.snr[i]});
    const CellErrorProbability r = fused_error_probability(terms, c.prior, t, 1.0);
    EXPECT_FALSE(r.exact) << n;
    EXPECT_FALSE(r.snr_free) << n;
    const long draws = 200000;
    const double mc = monte_carlo(c, draws, 70 + n), sd = std::sqrt(r.p * (1 - r.p) / draws);
    EXPECT_NEAR(mc, r.p, 4 * sd + r.halfwidth) << n;
    EXPECT_LE(r.halfwidth, 1e-5) << n;  // 1e-6 to 4e-6 reached
    std::printf("%d soft maps: grid %.6f +- %.2g, Monte Carlo %.6f (%.2f SD)\n", n, r.p, r.halfwidth, mc, (mc - r.p) / sd);
  }
}

// The error probability of two maps on soft links by an independent
// integration in long double (composite Simpson, 40 000 intervals a piece over +-14
// SD of robot 0's a, robot 1's probability in closed form), pattern by
// pattern. The four probabilities are taken from their own logs, so pi_d
// near 1 keeps its 1 - pi_d. Robot 1's probability jumps where t - g_0(a_0)
// leaves g_1's range (at a high SNR it is near 1 just inside: it falls to 0
// within e^-m of the limit): the rule runs piecewise between those points
// (across them it missed by up to 5e-8).
long double long_double_two_maps(double prior, const DetectionLogs (&d)[2], const double (&snr)[2]) {
  using LD = long double;
  auto Q = [](LD x) { return 0.5L * std::erfc(x / std::sqrt(2.0L)); };
  const double t = decision_threshold(prior);
  LD pd[2], qd[2], pf[2], qf[2];  // pi_d, 1 - pi_d, pi_f, 1 - pi_f
  for (int i = 0; i < 2; ++i) {
    pd[i] = std::exp(static_cast<LD>(d[i].log_pd)), qd[i] = std::exp(static_cast<LD>(d[i].log_1m_pd));
    pf[i] = std::exp(static_cast<LD>(d[i].log_pf)), qf[i] = std::exp(static_cast<LD>(d[i].log_1m_pf));
  }
  LD m[2], sd[2];
  for (int i = 0; i < 2; ++i) m[i] = 2 * static_cast<LD>(snr[i]), sd[i] = 2 * std::sqrt(static_cast<LD>(snr[i]));
  // P(g_1(a_1) > x | bit b): a_1 ~ N(+-m, sd), g_1 increasing, inverted in closed form.
  auto above1 = [&](LD x, int b) -> LD {
    const LD top = std::log(pd[1] / pf[1]), bottom = std::log(qd[1] / qf[1]);
    if (x >= top) return 0;
    if (x <= bottom) return 1;
    const LD ex = std::exp(x);
    const LD a = std::log(ex * qf[1] - qd[1]) - std::log(pd[1] - ex * pf[1]);
    return Q((a - (b ? m[1] : -m[1])) / sd[1]);
  };
  LD err = 0;
  for (int b0 = 0; b0 < 2; ++b0)
    for (int b1 = 0; b1 < 2; ++b1) {
      const LD w1 = (b0 ? pd[0] : qd[0]) * (b1 ? pd[1] : qd[1]);
      const LD w0 = (b0 ? pf[0] : qf[0]) * (b1 ? pf[1] : qf[1]);
      const LD mu = b0 ? m[0] : -m[0];
      const LD lo = mu - 14 * sd[0], hi = mu + 14 * sd[0];
      // The pieces: where g_0(a_0) = t - (g_1's limits), inside [lo, hi].
      std::vector<LD> cuts{lo};
      const LD top0 = std::log(pd[0] / pf[0]), bottom0 = std::log(qd[0] / qf[0]);
      for (LD y : {static_cast<LD>(t) - std::log(pd[1] / pf[1]), static_cast<LD>(t) - std::log(qd[1] / qf[1])}) {
        if (!(y > bottom0 && y < top0)) continue;
        const LD a = std::log(std::exp(y) * qf[0] - qd[0]) - std::log(pd[0] - std::exp(y) * pf[0]);
        if (a > lo && a < hi) cuts.push_back(a);
      }
      cuts.push_back(hi);
      std::sort(cuts.begin(), cuts.end());
      LD I = 0;  // P(fused says present | pattern)
      for (std::size_t p = 0; p + 1 < cuts.size(); ++p) {
        const int N = 40000;
        const LD h = (cuts[p + 1] - cuts[p]) / N;
        LD piece = 0;
        for (int k = 0; k <= N; ++k) {
          // The ends of a piece a hair inside it: its own side of the jump.
          const LD a = cuts[p] + (k == 0 ? 1e-9L * h : k == N ? (N - 1e-9L) * h : k * h), z = (a - mu) / sd[0];
          const LD phi = std::exp(-0.5L * z * z) / std::sqrt(2 * static_cast<LD>(M_PI)) / sd[0];
          // log((pd e^a + 1 - pd) / (pf e^a + 1 - pf)), without overflow of e^a
          const LD g0 = a > 0 ? std::log(pd[0] + qd[0] * std::exp(-a)) - std::log(pf[0] + qf[0] * std::exp(-a))
                              : std::log(pd[0] * std::exp(a) + qd[0]) - std::log(pf[0] * std::exp(a) + qf[0]);
          piece += (k == 0 || k == N ? 1 : k % 2 ? 4 : 2) * phi * above1(static_cast<LD>(t) - g0, b1);
        }
        I += piece * h / 3;
      }
      err += prior * w1 * (1 - I) + (1 - prior) * w0 * I;
    }
  return err;
}

// Two maps on soft links, where patterns are left to the quadrature: against
// the long double integration. The stated accuracy is 1e-9 per cell; the
// Gauss-Kronrod quadrature reaches about 1e-16 here (the adaptive Simpson it
// replaced missed the first case by 2.2e-9).
TEST(FusedErrorProbability, TwoSoftMapsAgreeWithALongDoubleIntegration) {
  struct Two {
    double prior, snr, S0, S1;
  };
  double worst = 0;
  for (const Two& w : {Two{0.1, 30.0, 4.07865, 6.16515}, Two{0.5, 4.0, 10.0, 11.0}, Two{0.3, 1.0, 2.0, 40.0},
                       Two{0.7, 8.0, 0.6, 3.0}}) {
    const double t = decision_threshold(w.prior);
    const DetectionLogs d[2] = {detection_logs(w.S0, t), detection_logs(w.S1, t)};
    std::vector<FusedTerm> terms{{d[0], w.snr}, {d[1], w.snr}};
    const CellErrorProbability e = fused_error_probability(terms, w.prior, t, w.snr);
    ASSERT_TRUE(e.exact);
    const long double err = long_double_two_maps(w.prior, d, {w.snr, w.snr});
    const double diff = std::abs(e.p - static_cast<double>(err));
    worst = std::max(worst, diff);
    EXPECT_LT(diff, 1e-9) << w.prior << " " << w.snr << " " << w.S0 << " " << w.S1;
    std::printf("prior %g snr %g S %g %g: %.13f, long double %.13Lf\n", w.prior, w.snr, w.S0, w.S1, e.p, err);
  }
  std::printf("worst difference %.2g\n", worst);
}

// Two maps on links of unequal SNR at the low thresholds of 6 dB (snr 4) and
// 12 dB (15.85): the quadrature runs over the lower-SNR link whichever robot
// it is; both orders of the robots are checked against the long double
// integration. Extremes: a strong map
// on a good link (P_e near 0: 1e-12 and below, where the log-domain terms
// matter) and uninformative maps (P_e near its largest value, min(pi0, 1 -
// pi0): the error of an optimal decision cannot come nearer to 1), priors
// from 0.01 to 0.99.
TEST(FusedErrorProbability, TwoSoftMapsOnUnequalLinksAgreeWithALongDoubleIntegration) {
  struct Two {
    double prior, snr_min, snr0, snr1, S0, S1;
  };
  const std::vector<Two> cases{
      {0.5, 4.0, 4.0, 90.0, 4.76, 15.14},      {0.5, 4.0, 21.5, 89.4, 4.76, 15.14},  // the paper run's kind of cell
      {0.5, 15.85, 15.85, 300.0, 10.0, 20.0},  {0.3, 15.85, 44.2, 365.1, 18.56, 11.94},
      {0.1, 4.0, 5.0, 9.0, 2.0, 30.0},         {0.9, 15.85, 16.0, 60.0, 8.0, 3.0},
      {0.5, 4.0, 4.0, 1000.0, 200.0, 200.0},   {0.5, 15.85, 20.0, 2000.0, 150.0, 90.0},  // P_e near 0
      {0.01, 4.0, 4.0, 50.0, 1e-3, 2e-3},      {0.99, 15.85, 16.0, 40.0, 1e-3, 0.5},     // near min(pi0, 1 - pi0)
  };
  double worst = 0;
  for (const Two& w : cases) {
    const double t = decision_threshold(w.prior);
    const DetectionLogs d[2] = {detection_logs(w.S0, t), detection_logs(w.S1, t)};
    const long double ref = long_double_two_maps(w.prior, d, {w.snr0, w.snr1});
    for (bool swapped : {false, true}) {
      std::vector<FusedTerm> terms{{d[0], w.snr0}, {d[1], w.snr1}};
      if (swapped) std::swap(terms[0], terms[1]);
      const CellErrorProbability e = fused_error_probability(terms, w.prior, t, w.snr_min);
      ASSERT_TRUE(e.exact);
      EXPECT_GE(e.p, 0.0);
      EXPECT_LE(e.p, std::min(w.prior, 1 - w.prior) + 1e-12);
      const double diff = std::abs(e.p - static_cast<double>(ref));
      worst = std::max(worst, diff);
      EXPECT_LT(diff, 1e-9) << w.prior << " snr " << w.snr0 << " " << w.snr1 << " S " << w.S0 << " " << w.S1
                            << (swapped ? " swapped" : "");
    }
    std::printf("prior %g snr %g %g S %g %g: long double %.6Le\n", w.prior, w.snr0, w.snr1, w.S0, w.S1, ref);
  }
  std::printf("worst difference %.2g\n", worst);
}

// Links at snr >= kNoiselessSnr = 81 enter as noiseless (their bits' values):
// the Bayes risk with the link noiseless is at most Q(sqrt snr) <= Q(9) =
// 1.1e-19 below the exact one. One map: against eq. 9's closed form at the
// link's own SNR, in long double (P(g(a) > t | bit) = Q at the inverse of eq.
// 9). Two maps: against the long double integration at both links' own SNRs,
// one or both of them noiseless, at the edge (81) and far beyond (1e6), with
// maps from uninformative to S = 400 (logs near -200: the log domain).
TEST(FusedErrorProbability, NoiselessLinksAreTheExactValueWithinQ9) {
  using LD = long double;
  auto Q = [](LD x) { return 0.5L * std::erfc(x / std::sqrt(2.0L)); };
  for (double prior : {0.5, 0.2, 0.9})
    for (double S : {0.05, 3.0, 25.0, 400.0})
      for (double snr : {81.0, 100.0, 1e6}) {
        const double t = decision_threshold(prior);
        const DetectionLogs d = detection_logs(S, t);
        LD ref = 0;
        for (int b = 0; b < 2; ++b) {
          const LD w1 = std::exp(static_cast<LD>(b ? d.log_pd : d.log_1m_pd));
          const LD w0 = std::exp(static_cast<LD>(b ? d.log_pf : d.log_1m_pf));
          const LD top = static_cast<LD>(d.log_pd) - d.log_pf, bottom = static_cast<LD>(d.log_1m_pd) - d.log_1m_pf;
          LD above;  // P(g(a) > t | bit b), a ~ N(+-2 snr, 4 snr)
          if (t >= top) {
            above = 0;
          } else if (t <= bottom) {
            above = 1;
          } else {
            const LD e = std::exp(static_cast<LD>(t));
            const LD a = std::log(e * std::exp(static_cast<LD>(d.log_1m_pf)) - std::exp(static_cast<LD>(d.log_1m_pd))) -
                         std::log(std::exp(static_cast<LD>(d.log_pd)) - e * std::exp(static_cast<LD>(d.log_pf)));
            above = Q((a - (b ? 2 : -2) * static_cast<LD>(snr)) / (2 * std::sqrt(static_cast<LD>(snr))));
          }
          ref += prior * w1 * (1 - above) + (1 - prior) * w0 * above;
        }
        const CellErrorProbability e = fused_error_probability({{d, snr}}, prior, t, 4.0);
        EXPECT_TRUE(e.exact);
        EXPECT_NEAR(e.p, static_cast<double>(ref), 1e-15 + 1e-12 * e.p) << prior << " S " << S << " snr " << snr;
      }
  const struct {
    double prior, snr0, snr1, S0, S1;
  } twos[] = {{0.5, 81.0, 4.0, 4.76, 15.14},  {0.5, 4.0, 81.0, 4.76, 15.14},  {0.3, 100.0, 20.0, 18.56, 11.94},
              {0.5, 81.0, 81.0, 2.0, 3.0},    {0.5, 1e6, 5.0, 400.0, 0.5},    {0.9, 90.0, 16.0, 8.0, 3.0},
              {0.01, 85.0, 50.0, 1e-3, 2e-3}, {0.5, 200.0, 1e6, 200.0, 200.0}};
  for (const auto& w : twos) {
    const double t = decision_threshold(w.prior);
    const DetectionLogs d[2] = {detection_logs(w.S0, t), detection_logs(w.S1, t)};
    const long double ref = long_double_two_maps(w.prior, d, {w.snr0, w.snr1});
    const CellErrorProbability e = fused_error_probability({{d[0], w.snr0}, {d[1], w.snr1}}, w.prior, t, 4.0);
    EXPECT_TRUE(e.exact);
    EXPECT_NEAR(e.p, static_cast<double>(ref), 1e-12) << w.prior << " snr " << w.snr0 << " " << w.snr1;
  }
}

// Three maps, the grid's case before noiseless links: with one or two links
// noiseless the sum over patterns is exact (one soft link: its closed form),
// and lies inside the bracket the grid method computes at every link's own
// SNR (grid_error_probability, no link taken for noiseless) widened by Q(9)
// per noiseless link; with two or three soft links the grid serves, its
// noiseless links at their bits' values, and both brackets overlap.
TEST(FusedErrorProbability, ThreeMapsWithNoiselessLinksLieInTheGridsBracket) {
  const double snr_min = 4.0;  // a 6 dB threshold
  const double snrs[][3] = {{100, 400, 5},   {81, 81, 81},     {1e6, 90, 10},   {30, 200, 8},
                            {5, 12, 300},    {4, 6, 50},        {150, 4.5, 1e4}, {81, 80.9, 500}};
  const double Ss[][3] = {{4.76, 15.14, 2.0}, {18.56, 11.94, 40.05}, {0.5, 3.0, 9.0}, {200, 1.0, 30.0}};
  for (double prior : {0.5, 0.3})
    for (const auto& snr : snrs)
      for (const auto& S : Ss) {
        const double t = decision_threshold(prior);
        std::vector<PreparedTerm> terms;
        int noiseless = 0;
        for (int i = 0; i < 3; ++i) {
          const DetectionLogs d = detection_logs(S[i], t);
          terms.push_back({{d, snr[i]}, term_bounds(d, snr_min)});
          noiseless += snr[i] >= kNoiselessSnr;
        }
        const CellErrorProbability e = prepared_error_probability(terms, prior, t);
        const CellErrorProbability g = grid_error_probability(terms, prior, t);
        const double slack = 3e-19 + 1e-12;  // Q(9) per link, and the roundings
        EXPECT_LE(std::abs(e.p - g.p), e.halfwidth + g.halfwidth + slack)
            << prior << " snr " << snr[0] << " " << snr[1] << " " << snr[2] << " S " << S[0] << " " << S[1] << " " << S[2];
        EXPECT_GE(e.p, 0.0);
        EXPECT_LE(e.p, std::min(prior, 1 - prior) + 1e-12);
        if (3 - noiseless <= 1) {
          EXPECT_TRUE(e.exact) << snr[0] << " " << snr[1] << " " << snr[2];
        }
      }
}

// The value is continuous across kNoiselessSnr (a link at 80.99 is
// integrated, at 81 it is noiseless), for one, two and three soft-edge maps.
TEST(FusedErrorProbability, TheNoiselessEdgeIsContinuous) {
  const double t = decision_threshold(0.5);
  for (int n = 1; n <= 3; ++n)
    for (double S : {1.0, 6.0, 30.0}) {
      std::vector<FusedTerm> below, at;
      for (int i = 0; i < n; ++i) {
        const DetectionLogs d = detection_logs(S + i, t);
        below.push_back({d, 80.99}), at.push_back({d, kNoiselessSnr});
      }
      const CellErrorProbability a = fused_error_probability(below, 0.5, t, 4.0), b = fused_error_probability(at, 0.5, t, 4.0);
      EXPECT_NEAR(a.p, b.p, a.halfwidth + b.halfwidth + 1e-12) << n << " maps, S " << S;
      EXPECT_TRUE(b.exact) << n;
    }
}

// The base station recomputes a cell whose value depends on the links' SNR
// only when a soft link (snr < kNoiselessSnr, before or after) delivers a
// map there: every cell's value after every step is the value computed
// afresh from the robots' information sums and their last kept links' SNRs,
// bit for bit, at 6 and 12 dB (paper scenario, 40 steps).
TEST(FusedErrorProbability, TheBaseStationsCellsAreTheirFreshValues) {
  for (double db : {6.0, 12.0}) {
    Scenario s = test::paper_scenario();
    s.channel.snr_threshold_db = db;
    s.steps = 40;
    Simulation sim(s);
    const double t = decision_threshold(s.prior), snr_min = std::pow(10.0, db / 10.0);
    const double noise_var = LinkModel(s.channel).noise_variance();
    std::vector<double> snr(s.robots.size(), 0.0);
    long soft_cells = 0;
    for (int k = 0; k < s.steps; ++k) {
      sim.step();
      BaseStation& bs = sim.base_station();
      for (const TrajectoryRow& row : bs.last_rows())
        if (row.connected) {
          const double h = LinkModel::amplitude(row.power_db);
          snr[row.robot] = h * h / noise_var;
        }
      const auto& stored = bs.error_probability_fixed();
      for (Cell c = 0; c < stored.size(); ++c) {
        std::vector<FusedTerm> terms;
        for (std::uint32_t i = 0; i < s.robots.size(); ++i) {
          const double S = bs.information_sum(i, c);
          if (S > 0) terms.push_back({detection_logs(S, t), snr[i]});
        }
        const CellErrorProbability e = fused_error_probability(terms, s.prior, t, snr_min);
        soft_cells += !e.snr_free;
        ASSERT_EQ(stored[c], std::llround(e.p * BaseStation::kFixedScale)) << db << " dB, step " << k + 1 << ", cell " << c;
      }
    }
    EXPECT_GT(soft_cells, 1000) << db;
  }
}

// ErrorProbabilityMemo returns what prepared_error_probability computes, bit
// for bit, for soft cells of 2, 3 and 10 maps at 0, 6 and 12 dB asked
// repeatedly in a shuffled order, through a memo small enough to start
// afresh many times, and after the prior changes.
TEST(FusedErrorProbability, TheMemoReturnsTheComputedResultsBitForBit) {
  Rng rng(8, Purpose::sensing);
  const double snr_mins[] = {1.0, 4.0, 15.85};
  std::vector<std::vector<PreparedTerm>> sets;
  std::vector<double> priors;
  for (int k = 0; k < 60; ++k) {
    const int n = k % 3 == 0 ? 2 : k % 3 == 1 ? 3 : 10;
    Case c{{}, {}, k % 2 ? 0.5 : 0.3};
    const double snr_min = snr_mins[k % 3];
    for (int i = 0; i < n; ++i) c.S.push_back(std::exp(5 * rng.uniform() - 1)), c.snr.push_back(snr_min * (1 + 4 * rng.uniform()));
    sets.push_back(prepared(c, snr_min));
    priors.push_back(c.prior);
  }
  auto same = [](const CellErrorProbability& a, const CellErrorProbability& b) {
    return std::memcmp(&a.p, &b.p, sizeof a.p) == 0 && std::memcmp(&a.halfwidth, &b.halfwidth, sizeof a.p) == 0 &&
           a.exact == b.exact && a.snr_free == b.snr_free;
  };
  std::vector<CellErrorProbability> direct;
  for (std::size_t k = 0; k < sets.size(); ++k)
    direct.push_back(prepared_error_probability(sets[k], priors[k], decision_threshold(priors[k])));
  for (std::size_t capacity : {std::size_t{4}, std::size_t{1} << 15}) {
    ErrorProbabilityMemo memo(capacity);
    for (int round = 0; round < 3; ++round)
      for (std::size_t j = 0; j < sets.size(); ++j) {
        const std::size_t k = (j * 7 + static_cast<std::size_t>(round)) % sets.size();
        EXPECT_TRUE(same(memo(sets[k], priors[k], decision_threshold(priors[k])), direct[k])) << k << " " << capacity;
      }
    if (capacity > 4) {
      EXPECT_GT(memo.hits(), 0u);
    }
  }
  // The same terms at another prior: not the value kept for the first.
  ErrorProbabilityMemo memo;
  const auto& terms = sets[1];
  const CellErrorProbability a = memo(terms, 0.5, 0.0), b = memo(terms, 0.2, decision_threshold(0.2));
  EXPECT_TRUE(same(a, prepared_error_probability(terms, 0.5, 0.0)));
  EXPECT_TRUE(same(b, prepared_error_probability(terms, 0.2, decision_threshold(0.2))));
}

// The grid method's AVX2 convolution (one entry, and four of consecutive k
// at once) computes the scalar loop's doubles: the same bits with the
// vector paths off, for soft cells of 3, 5 and 12 maps at 0, 6 and 12 dB.
TEST(FusedErrorProbability, TheGridsVectorPathsGiveTheScalarDoubles) {
  struct Restore {
    ~Restore() { set_vector_paths(true); }
  } restore;
  Rng rng(9, Purpose::sensing);
  const double snr_mins[] = {1.0, 4.0, 15.85};
  int checked = 0;
  for (int k = 0; k < 45; ++k) {
    const int n = k % 3 == 0 ? 3 : k % 3 == 1 ? 5 : 12;
    Case c{{}, {}, k % 2 ? 0.5 : 0.2};
    const double snr_min = snr_mins[(k / 3) % 3];
    for (int i = 0; i < n; ++i) c.S.push_back(std::exp(4 * rng.uniform())), c.snr.push_back(snr_min * (1 + 10 * rng.uniform()));
    const auto terms = prepared(c, snr_min);
    const double t = decision_threshold(c.prior);
    set_vector_paths(true);
    const CellErrorProbability on = grid_error_probability(terms, c.prior, t);
    set_vector_paths(false);
    const CellErrorProbability off = grid_error_probability(terms, c.prior, t);
    EXPECT_EQ(std::memcmp(&on.p, &off.p, sizeof on.p), 0) << k << ": " << on.p << " " << off.p;
    EXPECT_EQ(std::memcmp(&on.halfwidth, &off.halfwidth, sizeof on.p), 0) << k;
    EXPECT_EQ(on.snr_free, off.snr_free) << k;
    checked += !on.snr_free;
  }
  EXPECT_GT(checked, 20);  // most of them on the SNR-dependent grid
}

TEST(FusedErrorProbability, StrongMapsOnSoftLinksAreNotTakenForDecided) {
  // Maps that are sure of themselves (S 100-400: each bit's own log ratio
  // +-S/2) sent over soft links (0-12 dB). The error is the links' flips, so
  // it depends on the SNR. The SNR-free grid holds bit patterns, not
  // outcomes; a pattern whose own ratio sits at t (two maps of equal S and
  // opposite bits at pi0 = 1/2) is decided by the noise, so its bin must be
  // bounded by its greater mass, not its lesser one. (Bounded by the lesser,
  // such cells came out 7e-19 +- 7e-19 where the error is 0.04, and were
  // flagged SNR-free, so never recomputed.)
  for (int n : {2, 3, 4}) {
    for (double S : {100.0, 400.0}) {
      Case c{std::vector<double>(n, S), std::vector<double>(n, 1.0), 0.5};
      const double t = decision_threshold(c.prior);
      std::vector<FusedTerm> terms;
      for (std::size_t i = 0; i < c.S.size(); ++i) terms.push_back({detection_logs(c.S[i], t), c.snr[i]});
      const CellErrorProbability r = fused_error_probability(terms, c.prior, t, 1.0);
      EXPECT_FALSE(r.snr_free) << n << " " << S;
      const long draws = 200000;
      const double mc = monte_carlo(c, draws, 90 + n), sd = std::sqrt(r.p * (1 - r.p) / draws);
      EXPECT_NEAR(mc, r.p, 4 * sd + r.halfwidth) << n << " " << S;
      EXPECT_LE(r.halfwidth, 1e-4) << n << " " << S;  // 0 (2 maps: the pattern sum) and 1.9e-5 to 4.4e-5 reached
      std::printf("%d maps of S %g at 0 dB: %.6f +- %.2g, Monte Carlo %.6f (%.2f SD)\n", n, S, r.p, r.halfwidth, mc,
                  (mc - r.p) / sd);
    }
  }
  // Two maps, against the exact pattern sum at 6 and 12 dB.
  for (double snr : {4.0, 16.0}) {
    const Case c{{300.0, 300.0}, {snr, snr}, 0.5};
    const double t = decision_threshold(c.prior);
    const auto terms = prepared(c, snr);
    const CellErrorProbability ex = prepared_error_probability(terms, c.prior, t);
    const CellErrorProbability g = grid_error_probability(terms, c.prior, t);
    EXPECT_GT(ex.p, 1e-9) << snr;
    EXPECT_NEAR(g.p, ex.p, g.halfwidth + 2e-9) << snr;
    EXPECT_LE(g.halfwidth, 5e-6) << snr;  // 2e-6 reached
    std::printf("2 maps of S 300 at snr %g: grid %.10g +- %.2g, pattern sum %.10g\n", snr, g.p, g.halfwidth, ex.p);
  }
}

TEST(FusedErrorProbability, ExtremeInformationAndPriorsStayInRange) {
  // S from 0 (pi_d = pi_f: NaN term bounds away from pi0 = 1/2) to 1e12
  // (log(1 - pi_d) ~ -1e11), priors from 1e-6 to 1 - 1e-6, 1 to 16 maps,
  // links at 0 and 22 dB: a probability in [0, 1] with a finite half-width,
  // at once (the sanitizer build runs this too: no undefined conversion).
  Rng rng(3, Purpose::sensing);
  const double info[] = {0.0, 1e-300, 1e-12, 1e-3, 1.0, 1e3, 1e6, 1e12};
  const double priors[] = {0.5, 1e-6, 1 - 1e-6, 0.3};
  for (int k = 0; k < 400; ++k) {
    const int n = 1 + static_cast<int>(rng.below(16));
    const double prior = priors[k % 4], t = decision_threshold(prior), snr_min = k % 2 ? 158.5 : 1.0;
    std::vector<FusedTerm> terms;
    for (int i = 0; i < n; ++i) terms.push_back({detection_logs(info[rng.below(8)], t), snr_min * (1 + rng.uniform())});
    const CellErrorProbability r = fused_error_probability(terms, prior, t, snr_min);
    EXPECT_GE(r.p, 0.0) << k;
    EXPECT_LE(r.p, 1.0) << k;
    EXPECT_GE(r.halfwidth, 0.0) << k;
    EXPECT_LE(r.halfwidth, 0.5) << k;
  }
}

TEST(FusedErrorProbability, CrowdedCellsStayBelowTheBoundOfEq11) {
  // Eq. 10-11's bound holds for the exact value at the kept SNRs; the grid's
  // lower end must not exceed it, at 9 to 64 maps. And its reports flag the
  // method: exact = false, a half-width.
  for (int n : {kMaxExactTerms + 1, 16, 32, 64}) {
    for (double s0 : {0.5, 3.0, 20.0}) {
      const double prior = 0.5, t = decision_threshold(prior);
      std::vector<FusedTerm> terms;
      double sum_log_b = 0;
      for (int i = 0; i < n; ++i) {
        terms.push_back({detection_logs(s0 + 0.01 * i, t), 200.0});
        sum_log_b += log_bhattacharyya(terms.back().logs);
      }
      const auto r = fused_error_probability(terms, prior, t, 158.5);
      EXPECT_FALSE(r.exact) << n;
      EXPECT_LE(r.p - r.halfwidth, std::exp(log_error_bound(prior, sum_log_b)) * (1 + 1e-12)) << n << " " << s0;
      EXPECT_GT(r.p, 0) << n << " " << s0;
      if (s0 >= 3) {
        EXPECT_LE(r.halfwidth, 1e-8) << n << " " << s0;  // strong maps: the bracket closes
      }
    }
  }
}

TEST(FusedErrorProbability, TermBoundsAreTheBitProbabilitiesAndTheRangeOfEq9) {
  // term_bounds against their definitions: P(u = 1 | target) = pi_d, P(u = 1
  // | none) = pi_f; with bit 1, eq. 9 over a >= a_min runs from g(a_min) to
  // its limit log(pi_d / pi_f); with bit 0, over a <= -a_min, from log((1 -
  // pi_d) / (1 - pi_f)) to g(-a_min); a_min = 2 snr - 9 * 2 sqrt(snr) at
  // snr_min = 158.5 (22 dB). The prepared form gives the same error, bit for bit.
  const double t = 0.0, snr_min = 158.5, a_min = 2 * snr_min - 18 * std::sqrt(snr_min);
  for (double S : {0.3, 2.0, 9.0, 40.0}) {
    const DetectionLogs d = detection_logs(S, t);
    const TermBounds b = term_bounds(d, snr_min);
    const double pd = q_function((t - 0.5 * S) / std::sqrt(S)), pf = q_function((t + 0.5 * S) / std::sqrt(S));
    EXPECT_NEAR(b.w1[1], pd, 1e-13) << S;
    EXPECT_NEAR(b.w1[0], 1 - pd, 1e-13) << S;
    EXPECT_NEAR(b.w0[1], pf, 1e-13) << S;
    EXPECT_NEAR(b.w0[0], 1 - pf, 1e-13) << S;
    EXPECT_NEAR(b.hi[1], std::log(pd / pf), 1e-9) << S;
    EXPECT_NEAR(b.lo[0], std::log((1 - pd) / (1 - pf)), 1e-9) << S;
    EXPECT_NEAR(b.lo[1], log_lr_received(d, a_min), 1e-12) << S;
    EXPECT_NEAR(b.hi[0], log_lr_received(d, -a_min), 1e-12) << S;
    EXPECT_LE(b.lo[1], b.hi[1]);
    EXPECT_LE(b.lo[0], b.hi[0]);
  }
  Rng rng(11, Purpose::sensing);
  for (int k = 0; k < 200; ++k) {
    const int n = 1 + static_cast<int>(rng.below(4));
    std::vector<FusedTerm> terms;
    std::vector<PreparedTerm> prepared;
    for (int i = 0; i < n; ++i) {
      terms.push_back({detection_logs(0.2 + 30 * rng.uniform(), t), snr_min * (1 + 3 * rng.uniform())});
      prepared.push_back({terms.back(), term_bounds(terms.back().logs, snr_min)});
    }
    EXPECT_EQ(fused_error_probability(terms, 0.5, t, snr_min).p, prepared_error_probability(prepared, 0.5, t).p);
  }
}

// Two and three maps on decided links: the sum over bit patterns is the
// depth-first search's, bit for bit, written out here as nested loops in its
// order (map 0's bit outermost), with its running products and sums and its
// rule for dropping patterns (both weights below 1e-18, checked at every
// level). Information sums from 0.5 to 400 at three priors, SNR 22 dB.
TEST(FusedErrorProbability, FewMapsSumTheirPatternsInTheSearchsOrder) {
  constexpr double kDrop = 1e-18;
  const double snr_min = std::pow(10.0, 2.2);
  Rng rng(23, Purpose::sensing);
  int checked = 0;
  for (const double prior : {0.5, 0.2, 0.7}) {
    const double t = decision_threshold(prior);
    for (int k = 0; k < 400; ++k) {
      const int n = 2 + static_cast<int>(rng.below(2));
      std::vector<PreparedTerm> prepared;
      for (int i = 0; i < n; ++i) {
        const FusedTerm f{detection_logs(0.5 + 400 * rng.uniform() * rng.uniform(), t), snr_min * (1 + rng.uniform())};
        prepared.push_back({f, term_bounds(f.logs, snr_min)});
      }
      double err = 0;
      bool decided = true;
      std::function<void(int, double, double, double, double)> visit = [&](int i, double w1, double w0, double lo, double hi) {
        if (w1 < kDrop && w0 < kDrop) return;
        if (i == n) {
          if (!(lo > t) && !(hi <= t)) decided = false;
          const double present = lo > t ? 1.0 : 0.0;
          err += prior * w1 * (1 - present) + (1 - prior) * w0 * present;
          return;
        }
        const TermBounds& b = prepared[static_cast<std::size_t>(i)].bounds;
        for (int bit = 0; bit < 2; ++bit) visit(i + 1, w1 * b.w1[bit], w0 * b.w0[bit], lo + b.lo[bit], hi + b.hi[bit]);
      };
      visit(0, 1.0, 1.0, 0.0, 0.0);
      if (!decided) continue;
      ++checked;
      const CellErrorProbability got = prepared_error_probability(prepared, prior, t);
      EXPECT_EQ(got.p, std::clamp(err, 0.0, 1.0)) << "prior " << prior << ", " << n << " maps, case " << k;
      EXPECT_TRUE(got.snr_free);
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(FusedErrorProbability, NoRobotIsThePriorsDecision) {
  EXPECT_DOUBLE_EQ(fused_error_probability({}, 0.5, 0.0, 158.5).p, 0.5);   // ties go to "absent": error pi0
  EXPECT_DOUBLE_EQ(fused_error_probability({}, 0.3, decision_threshold(0.3), 158.5).p, 0.3);
  EXPECT_DOUBLE_EQ(fused_error_probability({}, 0.8, decision_threshold(0.8), 158.5).p, 0.2);
}

TEST(FusedErrorProbability, MeanOverSeedsAgreesWithTheEmpiricalError) {
  // The paper scenario with targets drawn at density pi0 = 1/2: the final
  // empirical error of each run is an unbiased draw of the mean exact error
  // probability (given the robots' information). Over seeds 1-20 the mean
  // difference lies within its 95 % interval (1.96 sample SE of the
  // per-seed differences).
  const int runs = 20;
  std::vector<double> diff;
  double me = 0, mp = 0;
  for (int seed = 1; seed <= runs; ++seed) {
    Scenario s = test::paper_scenario();
    s.seed = static_cast<std::uint64_t>(seed);
    s.targets.density = s.prior;
    Simulation sim(s);
    StepStatus st;
    for (int k = 0; k < s.steps; ++k) st = sim.step();
    diff.push_back(st.empirical_error - st.error_probability);
    me += st.empirical_error / runs, mp += st.error_probability / runs;
    EXPECT_LE(st.error_probability, st.error_bound);
  }
  double mean = 0, var = 0;
  for (double d : diff) mean += d / runs;
  for (double d : diff) var += (d - mean) * (d - mean) / (runs - 1);
  const double se = std::sqrt(var / runs);
  EXPECT_LE(std::abs(mean), 1.96 * se);
  std::printf("mean empirical %.5f, mean error probability %.5f, difference %.5f +- %.5f (95 %%)\n", me, mp, mean,
              1.96 * se);
}

}  // namespace
}  // namespace cas
