// The exact probability of error of the base station's fused decision at one
// cell (the quantity Fig. 5 of the paper averages; eqs. 10-11 only bound it):
//   P_e = pi0 P(sum_i log L_b,i <= t | target) + (1 - pi0) P(sum_i log L_b,i > t | none),
// where robot i's map reports u_i = 1 with probability pi_d,i (target) or
// pi_f,i (none), the channel delivers z_i = h_i u~_i + w_i (u~ = 2u - 1, w ~
// N(0, sigma^2), eq. 2), and log L_b,i = g_i(a_i) is eq. 9 at a_i = 2 h_i z_i /
// sigma^2 ~ N(+-2 snr_i, 4 snr_i), snr_i = h_i^2 / sigma^2.
//
// Method: a sum over the robots' bit patterns u (depth-first, patterns whose
// probability under both hypotheses is below 1e-18 are dropped), and for each
// pattern the probability that the fused sum exceeds t: each g_i is increasing
// in a_i, so if the sum at the lower corner of the box a_i in m_i +- kappa s_i
// (kappa = 9) exceeds t the decision is "present" there, if the sum at the
// upper corner does not it is "absent"; otherwise it is computed exactly (one
// robot: Q at the inverse of eq. 9 in closed form; more: a globally adaptive
// Gauss-Kronrod (7/15) integral over the lower-SNR robot's a of the other's
// probability, only between the two points where that probability leaves 0
// and reaches 1, the part above in closed form; noiseless links, below,
// enter at their bits' values; a cell with a pattern left to 3+ soft links,
// or to 2 beside a third map, whose nested quadrature would cost
// exponentially, goes to the grid method below).
// Absolute error per cell below 1e-9 (the box's tails: n Q(9) < 1e-18 per
// robot; a noiseless link's Q(9); the dropped patterns; the quadrature's
// tolerance 1e-10, the sum of its intervals' |K15 - G7|, per integral: for
// two soft links one per bit of the outer link, its two patterns integrated
// together, each times its share of the error; 1e-15 measured against a
// long-double integration).
//
// Beyond kMaxExactTerms maps (a large team's crowded cells) the 2^n patterns
// are too many: the distribution of the fused sum is convolved on a grid
// instead, and the result is the middle of a rigorous bracket whose
// half-width is returned (error_probability.cpp, "The grid method"). The grid
// is refined (32 bins over the terms' extent, 4 times finer each time, at
// most 2^19) until the half-width is
// at most 1e-8, or until the next grid would cost more than 5e6 bin-entry
// products; then it is what the grid achieved (up to ~6e-8 at the kept SNRs
// of 22 dB and up, up to ~1e-2 for 64 weak maps on 0 dB links), and the base
// station reports the spatial average of the half-widths.
//
// Noiseless links: a link at snr >= kNoiselessSnr = 81 enters a pattern with
// its bit's own value (eq. 9's limit, log(pi_d / pi_f) or log((1 - pi_d) /
// (1 - pi_f))), as if the channel had no noise. The fused decision is the
// MAP decision on what was received, so its error is the Bayes risk, which a
// noisier link cannot lower (it is a garbling of the quieter one) and which
// decoding that link's sign alone raises by at most its flip probability
// Q(sqrt snr): the value with the link noiseless is within Q(9) = 1.1e-19
// below the exact one, the box's own tail (kappa = 9). So only the soft links
// (snr_min <= snr < 81) are integrated, a cell's value depends on their SNRs
// and on which links are noiseless, not on a noiseless link's SNR, and the
// base station recomputes such a cell when a soft link's map is delivered.
//
// Every link the base station keeps has snr >= snr_min (the threshold of eq.
// 2). When every pattern is decided by the intervals g_i can take over all
// snr_i >= snr_min, the result does not depend on the links' SNR: `snr_free`
// says so, and the base station then recomputes the cell only when a map's
// information S changes there, not at every delivery. (On the grid an
// SNR-free bin holds bit patterns, whose outcomes the noise decides: a bin
// across t is bounded by its greater mass, so such a bracket is narrow only
// where those bins weigh nothing, and otherwise the SNR-dependent grid
// serves.)
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "cas/detection.hpp"

namespace cas {

struct FusedTerm {
  DetectionLogs logs;  // pi_d, pi_f of the robot's last kept map at the cell
  double snr = 0;      // h^2 / sigma^2 of that map's link
};

struct CellErrorProbability {
  double p = 0;
  bool snr_free = true;
  // false: more than kMaxExactTerms maps, p from the grid method, within
  // +-halfwidth of the exact value (a rigorous bracket).
  bool exact = true;
  double halfwidth = 0;
};

// From this SNR on a link counts as noiseless (kappa^2 of the box: its sign
// flips with probability Q(9)).
inline constexpr double kNoiselessSnr = 81.0;

// Up to this many maps fused at a cell the error probability is the sum
// over their bit patterns (2^n of them); beyond, the grid method.
inline constexpr int kMaxExactTerms = 8;

// `terms` in robot-id order (the fusion's summation order); t = log((1 - pi0) / pi0).
CellErrorProbability fused_error_probability(const std::vector<FusedTerm>& terms, double prior, double t,
                                             double snr_min);

// What the sum over bit patterns needs of one robot's map at a cell apart
// from its link: P(u = b | target), P(u = b | none), and the range of eq. 9
// over a with bit b at any snr >= snr_min. A function of the map's pi_d, pi_f
// alone, so a caller that keeps it (the base station, per robot and cell)
// computes it once per change of the map's information there.
struct TermBounds {
  double w1[2], w0[2];
  double lo[2], hi[2];
};
TermBounds term_bounds(const DetectionLogs& logs, double snr_min);
// One map at a cell, the usual case: its link's SNR cannot change the fused
// decision (g(a_min) > t >= g(-a_min)), which is then the map's bit, and the
// error is eq. 8's. Sets p and returns true there; false elsewhere.
inline bool single_map_error_probability(const TermBounds& b, double prior, double t, double& p) {
  if (!(b.lo[1] > t && b.hi[0] <= t)) return false;
  p = std::clamp(prior * b.w1[0] + (1 - prior) * b.w0[1], 0.0, 1.0);
  return true;
}
struct PreparedTerm {
  FusedTerm term;
  TermBounds bounds;  // term_bounds(term.logs, snr_min)
};
// fused_error_probability with every term's bounds given (the same result,
// bit for bit).
CellErrorProbability prepared_error_probability(const std::vector<PreparedTerm>& terms, double prior, double t);

// The grid method that prepared_error_probability uses beyond kMaxExactTerms
// maps (any number of them), exposed for the tests: p is the middle of a
// rigorous bracket of the exact value, halfwidth its half-width.
CellErrorProbability grid_error_probability(const std::vector<PreparedTerm>& terms, double prior, double t);

// prepared_error_probability is a pure function of its terms (each map's
// pi_d, pi_f and its link's SNR, or only that the link is noiseless, in the
// fusion's order; the bounds follow from pi_d, pi_f and snr_min) for a given
// prior and t, and cells whose terms
// are equal bit for bit recur: cells sensed from the same offsets of the same
// robots' paths carry the same S, and a step's links share one SNR per robot.
// The memo keeps the results of the costly cells (the soft ones: quadrature
// or grid) by their term set and returns them bit for bit; it holds at most
// `capacity` term sets and starts afresh when full (a cache: the results do
// not depend on what it holds).
class ErrorProbabilityMemo {
 public:
  explicit ErrorProbabilityMemo(std::size_t capacity = std::size_t{1} << 14);
  // prepared_error_probability(terms, prior, t), from the memo when the same
  // terms were computed before with the same prior and t.
  CellErrorProbability operator()(const std::vector<PreparedTerm>& terms, double prior, double t);
  void clear();
  std::uint64_t hits() const { return hits_; }

 private:
  struct Slot {
    std::uint64_t hash = 0;
    std::uint32_t key = 0, size = 0;  // the key's doubles in keys_[key, key + size); size 0: empty
    CellErrorProbability value;
  };
  std::size_t capacity_;
  std::vector<Slot> slots_;    // open addressing, a power of two >= 2 capacity (empty until first used)
  std::vector<double> keys_;   // the term sets' doubles, back to back
  std::vector<double> scratch_;
  std::size_t used_ = 0;
  std::uint64_t hits_ = 0;
};

}  // namespace cas
