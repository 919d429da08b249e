// A look-ahead, communication-aware planner (strategy "horizon").
//
// The user's error is the base station's: the spatial average of the bound of
// eq. 11, sqrt(pi0 pi1) prod_i B_i(c), where B_i(c) = exp(-I(S_i(c))) is the
// factor of robot i's *last delivered* map (I = the Bhattacharyya exponent of
// eq. 14). Information a robot senses lowers that error only from the step its
// map is next kept, and for every step after it (maps are cumulative). So the
// planner scores a path c_1..c_d of the next d steps by the expected reduction
// of the bound summed over the rest of the run:
//
//   V = sum_h G_h (E_h / T + phi P_h) + mu sum_h lambda_h
//   G_h = sum_cells F(c) [e(S_{h-1}(c)) - e(S_h(c))]   (G_1 also carries the backlog
//         e(S_kept) - e(S_now) of the poses not yet delivered)
//   E_h = sum_{t=h..T} P(a map is kept at some step in [h, t])
//       = sum_{t=h..d} (1 - N_{h,t}) + (T - d) - N_{h,d} min(r_d - 1, T - d),
//   N_{h,t} = prod_{k=h..t} (1 - lambda_k),
//
// with lambda_k = E[lambda](c_k) (eq. 13, the robot's channel predictor with
// its uncertainty; 1 or 0 at a cell whose power has been measured, since the
// channel is static), T the steps left, and r_d the steps from c_d to the
// nearest cell known to be connected (after the horizon the robot is assumed
// to head there; the base station's position while none is known). e(S) is
// the robot's per-cell error factor (MapErrorTerm, planner.horizon.objective:
// the bound's B, or eq. 8's exact error of a lone map normalised, LocalErrorTerm),
// F(c) what the robot knows
// of the others: territory_weight for cells nearer another robot's start, and
// e(S_others(c)) from the others' poses when measurements are shared (their
// information pooled into one sum: I is concave, so this overestimates the
// others' factor slightly). mu (connect_weight) prices connectivity itself:
// an expected connected step is worth mu cells of error factor removed and
// delivered at once (G E / T is in those units: E / T is 1 for a map kept now).
// phi (final_weight) adds the final bound: P_h = P(the information of step h
// is at the base station at the end) = 1 if the robot can be back by then.
//
// Search: a beam over d = min(horizon.steps, T) steps; the first step tries
// every candidate, later steps `branching` moves on the d_max ring plus
// staying; a level with more than beam_width paths keeps the best path per end
// cell, then the beam_width best (ties to the first generated). With a beam
// wider than the tree the search is exhaustive (tested against brute force).
//
// Cost: a plan scores some 570 paths of a 109-cell disk each (the paper's
// settings), two e() a cell by the definition. The planner computes the same
// numbers in the same order for the paths it keeps, and skips the others:
// each parent's poses are added into one patch of s_P around its last pose
// (with e(s_P) and a bound of each cell's term, MapErrorTerm::drop_bounds);
// every child is scored first with a bound of its gain (and lambda <= 1
// while unpredicted), and exact gains, predictions and scores are computed
// best bound first until no child left can be kept (settle_gains: 13-20 % of
// the children on the paper run). e is memoised by the bits of its argument
// (one table a thread and error term). The definition stays as
// use_reference_gains(); a test compares the two bit for bit on whole runs.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include "cas/cell_pages.hpp"
#include "cas/config.hpp"
#include "cas/detection.hpp"
#include "cas/grid.hpp"
#include "cas/planner.hpp"

namespace cas {

// The factor e(S) a robot's delivered map contributes to the base station's
// per-cell error when it holds information S at the cell: e(0) = 1,
// decreasing in S. The seam where an exact error probability would go.
class MapErrorTerm {
 public:
  // How far e can fall from S: for 0 <= w <= w_max, e(S) - e(S + w) <=
  // min(e(S), p w / (q + w)) + kDropSlack (p >= 0, q >= 0), with both values
  // as operator() computes them (rounding, the joins of a table and its
  // formula included). The planner's search drops a child whose bound
  // cannot be kept.
  static constexpr double kDropSlack = 2e-8;

  virtual ~MapErrorTerm() = default;
  virtual double operator()(double S) const = 0;
  // p[i], q[i] of S[i] (S[i] >= 0, e_S[i] = (*this)(S[i])) for i < n; w_max > 0.
  virtual void drop_bounds(const double* S, const double* e_S, std::size_t n, double w_max, double* p,
                           double* q) const = 0;
};

// Eq. 10-11 with s = 1/2: B(S) = exp(-I(S)). Its drop bound: I rises by at
// most y = w M over [S, S + w] (M = the table's slope_bound(S)), so B falls
// by at most B(S) (1 - e^-y) <= B(S) 2y / (2 + y) = 2 B(S) w / (2 / M + w).
class BhattacharyyaTerm final : public MapErrorTerm {
 public:
  explicit BhattacharyyaTerm(std::shared_ptr<const InformationTable> table) : table_(std::move(table)) {}
  double operator()(double S) const override { return std::exp(-(*table_)(S)); }
  void drop_bounds(const double* S, const double* e_S, std::size_t n, double w_max, double* p,
                   double* q) const override;

 private:
  std::shared_ptr<const InformationTable> table_;
};

// The exact error probability's analogue: a map alone at a cell, on a link
// the base station keeps (>= 22 dB in the paper, where the link flips no bit),
// errs with eq. 8's P_e(S) = pi0 (1 - pi_d) + (1 - pi0) pi_f; e(S) = P_e(S) /
// P_e(0). (Where several maps overlap the fused error is not a product of
// per-map factors; the planner weighs the others' by the same e, as it does
// for the bound.) It falls much faster than B: e(25) = 0.012 at pi0 = 1/2,
// B(25) = 0.16. By cubic Hermite interpolation in u = sqrt(S) (P_e has a
// sqrt(S) cusp at 0), 64 intervals per unit of u up to S = 4096, the formula
// beyond: absolute error below 5e-9 (tested), a lookup a few times cheaper
// than the two erfc of the formula.
//
// Its drop bound: in v = 64 sqrt(S) the interpolant falls by at most D per
// unit (D = the largest fall rate of the cubics from S's interval on; the
// formula beyond u = 64 is below 1e-200), and v rises over [S, S + w] by
// 64 w / (sqrt(S + w) + sqrt(S)) <= 64 w / (2 sqrt(S) + k w), k = (sqrt(S +
// w_max) - sqrt(S)) / w_max (sqrt is concave: above its chord).
class LocalErrorTerm final : public MapErrorTerm {
 public:
  explicit LocalErrorTerm(double prior);
  double operator()(double S) const override {
    const double u = std::sqrt(S) * kPerUnit;
    if (!(u < kIntervals)) return exact(S);
    const int k = static_cast<int>(u);
    return cubic_[static_cast<std::size_t>(k)](u - k);
  }
  double exact(double S) const { return local_error_probability(S, prior_) / p0_; }
  void drop_bounds(const double* S, const double* e_S, std::size_t n, double w_max, double* p,
                   double* q) const override;

 private:
  static constexpr int kPerUnit = 64, kIntervals = 64 * 64;  // u up to 64: S up to 4096
  double prior_, p0_;
  std::vector<HermiteCubic> cubic_;
  std::vector<double> fall_;  // per interval: the largest fall rate from it on; last: beyond
};

// E_h above: the expected number of the steps h..T (1-based, relative to the
// step being planned) during which information sensed at path step h is at the
// base station. lambda[k - 1] is the connection probability of path step k
// (k = 1..d); after the path the robot is connected for sure from step
// d + return_steps on (return_steps >= 1; a huge value: never).
double expected_delivered_steps(const double* lambda, int d, int h, int T, long long return_steps);
// The probability that information sensed at path step h is at the base
// station at the last step T (same model): the weight of the final bound.
double delivered_by_end(const double* lambda, int d, int h, int T, long long return_steps);

class HorizonPlanner final : public Planner {
 public:
  static constexpr int kMaxDepth = 16;

  HorizonPlanner(const Scenario& s, const Grid& g, std::uint32_t robot);
  std::size_t choose(const PlanInput& in) override;
  void observe(const ChannelObservation& o) override;

  // Recompute every G_h from its definition (the loop over the path's poses
  // at each cell of each disk) instead of from the memoised patches below:
  // the same arithmetic in the same order, so the same plans bit for bit;
  // for the tests that guard the fast path.
  void use_reference_gains(bool on) { reference_ = on; }

  // The last plan: its cells c_1..c_d and its value V (for tests and tools).
  const std::vector<Cell>& last_path() const { return last_path_; }
  double last_value() const { return last_value_; }
  // The moves tried after the first step (cell offsets; staying first).
  const std::vector<Offset>& expansion_moves() const { return moves_; }
  // What the planner assumes of a cell: its connection probability (nullopt
  // if it has to be predicted) and F(c).
  std::optional<double> known_connection(Cell c) const;
  double others_factor(Cell c) const;
  // Steps from c to the nearest known-connected cell (the base station's cell
  // while none is known), at least 1.
  long long return_steps(Cell c) const;
  const MapErrorTerm& error_term() const { return *error_; }

 private:
  struct Node {
    std::array<Cell, kMaxDepth> path{};
    std::array<double, kMaxDepth> gain{}, lambda{};
    int depth = 0;
    std::size_t first = 0;  // candidate index of the first step
    double score = 0.0;
  };
  // What a parent's poses c_1..c_{h-1} (none at the root) put on the square
  // its children's disks can reach: s_P(x) = S(x) plus their stencils added
  // in path order, as path_gain adds them; e(s_P(x)) and F(x) once needed.
  // Only the cells its children's disks can reach are filled (a Shape); on
  // them also the bound of a term, F(x) (e(s) - e(s + w)) <= min(cap, p w /
  // (q + w)) + slack (MapErrorTerm::drop_bounds times F; 0 off the grid).
  struct Patch {
    int x0 = 0, y0 = 0, side = 0;
    std::vector<double> s, e, F, cap, p, q;
    std::vector<std::ptrdiff_t> offset;  // disk entry -> offset in the square (for `side`)
  };
  // The cells of a patch that the disks of children within `reach` (the
  // moves, or a plan's candidates) cover: per row of the square, the
  // columns [lo, hi] (lo > hi: none).
  struct Shape {
    int reach = 0;
    std::vector<std::pair<int, int>> rows;
  };
  // e(S), memoised by the bits of S (e is pure: the value is the one e
  // computes). Direct-mapped: a collision only recomputes.
  struct ErrorMemo {
    static constexpr int kBits = 16;
    std::vector<std::pair<std::uint64_t, double>> slot;
  };
  static std::size_t memo_index(std::uint64_t bits) {
    return static_cast<std::size_t>((bits * 0x9E3779B97F4A7C15ull) >> (64 - ErrorMemo::kBits));
  }
  ErrorMemo& thread_memo() const;
  double e_of(double S) const;
  double e_fill(std::pair<std::uint64_t, double>& slot, std::uint64_t bits, double S) const;
  Shape shape_of(const std::vector<std::pair<int, int>>& children, int reach) const;
  void build_patch(Patch& p, const Node& parent, Cell centre, const Shape& shape);
  double path_gain_fast(const Patch& p, Cell c);
  double gain_bound(const Patch& p, Cell c) const;
  double gain_bound_avx2(const Patch& p, std::ptrdiff_t base) const;  // defined where CAS_AVX2_PATH is
  long long plan_return_steps(Cell c);
  void settle_gains(const PlanInput& in, int d, bool last, std::size_t width);
  double lambda_of(Cell c) const;
  double lambda_bound(Cell c) const;
  static constexpr std::size_t kLambdaBatch = 8;  // cells a prediction call of settle_gains asks at most
  double path_gain(const Node& parent, Cell c) const;
  double score(const Node& n);
  void predict_lambdas(const PlanInput& in, const std::vector<Cell>& cells);
  double backlog(const PlanInput& in);
  long long steps_to(double distance_m) const;

  HorizonConfig cfg_;
  const Grid& grid_;
  std::uint32_t robot_;
  std::uint32_t robots_;
  bool share_;
  double d_max_m_, power_threshold_db_;
  Point2 base_m_;
  double prior_;
  std::unique_ptr<MapErrorTerm> error_;
  std::vector<DiskCell> disk_;
  int disk_r_ = 0;                   // disk radius in cells (Chebyshev)
  std::vector<double> stencil_;      // (2 disk_r_ + 1)^2 weights, 0 outside the disk
  std::vector<Offset> moves_;
  std::vector<std::uint8_t> mine_;   // 1 where the own start is the nearest (empty: all mine)
  std::vector<double> peer_S_, peer_e_;  // the others' pooled S and e(S) (shared measurements)
  std::vector<std::int8_t> measured_;    // -1 unknown, 0 disconnected, 1 connected
  std::vector<Cell> connected_;          // cells measured connected, in order of discovery
  bool reference_ = false;
  int move_r_ = 0;                       // the expansion moves' reach in cells (Chebyshev)
  double w_max_ = 0.0;                   // the disk's largest weight
  // The disk by rows padded to a multiple of four entries (gain_bound's
  // vectors): row r starts at (dx0, dy) and holds the disk's [lo, hi]; its
  // weights, and lane masks (all bits set on a disk cell, none on padding);
  // patches have pad_ more cells a side for the padding.
  struct BoundRow {
    int dx0, dy, lo, hi;
  };
  std::vector<BoundRow> bound_rows_;
  int bound_width_ = 0, pad_ = 0;
  std::vector<double> bound_w_, bound_mask_;
  Shape move_shape_, root_shape_;
  ErrorMemo* memo_ = nullptr;  // thread_memo(), set by choose()
  std::vector<Patch> patches_;           // one per parent of the level being expanded
  std::vector<double> args_;  // path_gain_fast's s + w per disk entry, and their memo slots
  std::vector<std::pair<std::uint64_t, double>*> slots_;

  // Per choose().
  const std::vector<double>* S_ = nullptr;
  int T_ = 0;
  double backlog_ = 0.0;
  std::vector<Cell> rendezvous_;
  std::unordered_map<Cell, double> lambda_cache_;
  std::vector<Cell> query_;
  std::vector<double> query_out_;
  std::vector<Node> level_, next_;
  std::vector<std::uint32_t> owner_;  // next_[i]'s parent in level_ (its patch)
  std::vector<std::size_t> order_;
  std::vector<std::pair<Cell, double>> kept_;  // settle_gains: the best exact score per end cell
  std::vector<double> top_;
  std::vector<Cell> batch_;
  // Per cell (on the pages the robot touches): the backlog's weight of the
  // undelivered poses, valid where sensed_stamp_ is plan_, and its kept terms;
  // return_steps of the plan, valid where return_stamp_ is plan_; the nearest
  // squared distance to connected_[0, nearest_seen_).
  CellPages<double> sensed_;
  CellPages<std::uint32_t> sensed_stamp_;
  std::vector<Cell> touched_;
  struct KeptTerm {
    std::uint64_t S, w, F;  // bits
    double term;
  };
  CellPages<KeptTerm> kept_term_;
  CellPages<long long> return_memo_;
  CellPages<std::uint32_t> return_stamp_;
  std::uint32_t plan_ = 0;
  CellPages<double> nearest2_;
  CellPages<std::uint32_t> nearest_seen_;
  std::vector<Cell> last_path_;
  double last_value_ = 0.0;
};

}  // namespace cas
