// The local gain of the sensing part of eq. 14: what a robot's map would gain
// by sensing once more from cell c,
//   gain(c) = sum over the sensing disk of c of I(S_q + w_q) - I(S_q),
// with I the information of a cell (InformationTable), S_q its information
// sum and w_q = A^2 / sigma^2(|q - c|) the weight of the disk cell (eq. 16).
//
// The planner evaluates it for every candidate (49 in the paper), each a
// disk of 109 cells: millions of table lookups per run. The disk's weights
// take few distinct values (18 in the paper's disk: one per distance), and a
// cell's S changes only when the robot senses it, so each term
// I(S_q + w) - I(S_q) is kept per cell and distinct weight and reused until
// S_q changes: a candidate then costs one load and one addition per disk cell
// instead of a lookup. The kept terms are the very doubles the direct sum
// would compute, and they are summed in the same order, so cached() equals
// direct() bit for bit (tested).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "cas/detection.hpp"
#include "cas/grid.hpp"

namespace cas {

class SensingGain {
 public:
  // The terms are kept only while the grid's cells times the distinct weights
  // stay at most this (32 MB of doubles per robot); beyond it (very large
  // grids) cached() computes the direct sum.
  static constexpr std::size_t kMaxKeptTerms = std::size_t{1} << 22;

  SensingGain(const SensingModel& model, const Grid& grid, std::shared_ptr<const InformationTable> info);

  // The gain at c for information sums S and I[q] = info(S[q]) per cell (the
  // robot's own arrays, one entry per grid cell). The interior of the grid
  // (the whole disk inside) sums in four interleaved partial sums, the border
  // in the disk's order over its in-grid cells.
  double direct(Cell c, const std::vector<double>& S, const std::vector<double>& I) const;
  // The same value from the kept terms; a term is recomputed when S[q] differs
  // from the S it was computed at (so no call is needed when S changes).
  double cached(Cell c, const std::vector<double>& S, const std::vector<double>& I);

  // The planner's pattern: brings up to date, once each, the terms that the
  // candidates centre + m (m in `moves`, those inside the grid) need, so that
  // prepared() can sum them with no check. prepared(c) is valid for those
  // candidates until S changes (and equals cached(c) and direct(c) bit for
  // bit); for anything else use cached().
  void prepare(Cell centre, const std::vector<Offset>& moves, const std::vector<double>& S,
               const std::vector<double>& I);
  double prepared(Cell c, const std::vector<double>& S, const std::vector<double>& I);

  bool caching() const { return !terms_.empty(); }
  std::size_t distinct_weights() const { return weights_.size(); }
  double weight_sum() const { return weight_sum_; }
  // Terms computed by cached() so far (for the tests and the README's counts).
  std::uint64_t terms_computed() const { return terms_computed_; }

 private:
  struct Key {
    double S;            // the S the cell's kept terms were computed at
    std::uint64_t have;  // bit j: the term of weight j is kept
  };
  Grid grid_;
  std::shared_ptr<const InformationTable> info_;
  int radius_cells_ = 0;
  double weight_sum_ = 0.0;
  // Per disk cell, in the disk's order.
  std::vector<int> dx_, dy_;
  std::vector<std::ptrdiff_t> linear_;  // dy * nx + dx
  std::vector<double> weight_;
  std::vector<std::uint32_t> weight_id_;  // index into weights_
  std::vector<std::ptrdiff_t> term_offset_;  // linear_ * distinct_weights() + weight_id_
  std::vector<double> weights_;           // the distinct weights, in order of first use
  // Per grid cell: its key, and its terms (distinct_weights() each).
  std::vector<Key> key_;
  std::vector<double> terms_;
  // For prepare(): the moves it was last given, and the terms their disks
  // need, per cell of the window relative to the centre (the weights as bits).
  struct WindowCell {
    int dx, dy;
    std::uint64_t need;
  };
  std::vector<std::pair<int, int>> pattern_moves_;
  std::vector<WindowCell> pattern_;
  bool prepared_ = false;  // prepare() succeeded with caching on
  std::uint64_t terms_computed_ = 0;
};

}  // namespace cas
