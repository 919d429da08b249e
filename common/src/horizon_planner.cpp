#include "cas/horizon_planner.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

#include "cas/channel.hpp"
#include "cas/simd.hpp"

namespace cas {

LocalErrorTerm::LocalErrorTerm(double prior) : prior_(prior), p0_(local_error_probability(0.0, prior)) {
  // e(u^2) and its derivative in u: P_e = pi0 (1 - Q(x_d)) + (1 - pi0) Q(x_f)
  // with x_d = t / u - u / 2, x_f = t / u + u / 2 (eq. 7), so dP_e/du =
  // -pi0 phi(x_d) (t / u^2 + 1/2) + (1 - pi0) phi(x_f) (t / u^2 - 1/2); at u = 0
  // the limit is -phi(0) / 2 for t = 0 and 0 otherwise.
  constexpr double kInvSqrt2Pi = 0.39894228040143267794;
  const double t = decision_threshold(prior);
  auto phi = [](double x) { return kInvSqrt2Pi * std::exp(-0.5 * x * x); };
  auto slope = [&](double u) {
    if (u == 0) return t == 0 ? -0.5 * phi(0.0) / p0_ : 0.0;
    const double xd = t / u - u / 2, xf = t / u + u / 2, tu = t / (u * u);
    return (-prior * phi(xd) * (tu + 0.5) + (1 - prior) * phi(xf) * (tu - 0.5)) / p0_;
  };
  cubic_.resize(kIntervals);
  const double h = 1.0 / kPerUnit;
  for (int k = 0; k < kIntervals; ++k) {
    const double a = k * h, b = (k + 1) * h;
    const double va = exact(a * a), vb = exact(b * b), da = slope(a) * h, db = slope(b) * h;
    cubic_[static_cast<std::size_t>(k)] = HermiteCubic::of(va, vb, da, db);
  }
  // drop_bound: each interval's largest fall rate (the negated cubic's
  // largest slope), the largest from each interval on; 0 beyond.
  fall_.assign(kIntervals + 1, 0.0);
  for (std::size_t k = kIntervals; k-- > 0;) {
    const HermiteCubic& c = cubic_[k];
    fall_[k] = std::max(fall_[k + 1], HermiteCubic{-c.c0, -c.c1, -c.c2, -c.c3}.max_slope());
  }
}

void LocalErrorTerm::drop_bounds(const double* S, const double* e_S, std::size_t n, double w_max, double* p,
                                 double* q) const {
  for (std::size_t i = 0; i < n; ++i) {
    const double r = std::sqrt(S[i]), u = r * kPerUnit;
    const double D = u < kIntervals ? fall_[static_cast<std::size_t>(u)] : fall_.back();
    if (!(D > 0)) {
      p[i] = 0.0, q[i] = 1.0;
      continue;
    }
    const double k = (std::sqrt(S[i] + w_max) - r) / w_max;
    p[i] = kPerUnit * D / k, q[i] = 2 * r / k;  // D 64 w / (2 r + k w)
  }
  (void)e_S;
}

void BhattacharyyaTerm::drop_bounds(const double* S, const double* e_S, std::size_t n, double, double* p,
                                    double* q) const {
  const InformationTable& table = *table_;
  for (std::size_t i = 0; i < n; ++i) p[i] = 2 * e_S[i], q[i] = 2 * table.inverse_slope_bound(S[i]);
}

double expected_delivered_steps(const double* lambda, int d, int h, int T, long long return_steps) {
  double sum = 0.0, none = 1.0;  // none = N_{h,t}: no map kept in [h, t]
  for (int t = h; t <= d; ++t) {
    none *= 1.0 - lambda[t - 1];
    sum += 1.0 - none;
  }
  const long long beyond = T - d;
  return sum + static_cast<double>(beyond) - none * static_cast<double>(std::min(return_steps - 1, beyond));
}

double delivered_by_end(const double* lambda, int d, int h, int T, long long return_steps) {
  if (d + return_steps <= T) return 1.0;
  double none = 1.0;
  for (int t = h; t <= d; ++t) none *= 1.0 - lambda[t - 1];
  return 1.0 - none;
}

HorizonPlanner::HorizonPlanner(const Scenario& s, const Grid& g, std::uint32_t robot)
    : cfg_(s.planner.horizon),
      grid_(g),
      robot_(robot),
      robots_(static_cast<std::uint32_t>(s.robots.size())),
      share_(s.assessment.share_measurements),
      d_max_m_(s.motion.d_max_m),
      power_threshold_db_(LinkModel(s.channel).power_threshold_db()),
      base_m_(s.base_station.position_m),
      prior_(s.prior),
      error_(s.planner.horizon.objective == "error_probability"
                 ? std::unique_ptr<MapErrorTerm>(std::make_unique<LocalErrorTerm>(s.prior))
                 : std::make_unique<BhattacharyyaTerm>(InformationTable::shared(decision_threshold(s.prior)))),
      disk_(SensingModel(s.sensing, g).disk()),
      measured_(g.size(), -1) {
  if (cfg_.steps < 1 || cfg_.steps > kMaxDepth) throw std::invalid_argument("planner.horizon.steps must be in 1..16");
  for (const auto& d : disk_) disk_r_ = std::max({disk_r_, std::abs(d.dx), std::abs(d.dy)});
  for (const auto& d : disk_) w_max_ = std::max(w_max_, d.weight);
  // The disk's rows (disk_ is row-major), each padded to bound_width_
  // entries around its centre.
  for (std::size_t j = 0; j < disk_.size();) {
    std::size_t k = j;
    while (k < disk_.size() && disk_[k].dy == disk_[j].dy) ++k;
    bound_width_ = std::max(bound_width_, static_cast<int>((k - j + 3) / 4 * 4));
    j = k;
  }
  for (std::size_t j = 0; j < disk_.size();) {
    std::size_t k = j;
    while (k < disk_.size() && disk_[k].dy == disk_[j].dy) ++k;
    const int len = static_cast<int>(k - j), dx0 = disk_[j].dx - (bound_width_ - len) / 2;
    bound_rows_.push_back({dx0, disk_[j].dy, disk_[j].dx, disk_[k - 1].dx});
    pad_ = std::max({pad_, -disk_r_ - dx0, dx0 + bound_width_ - 1 - disk_r_});
    for (int x = 0; x < bound_width_; ++x) {
      const int dx = dx0 + x;
      const bool in = dx >= disk_[j].dx && dx <= disk_[k - 1].dx;
      bound_w_.push_back(in ? disk_[j + static_cast<std::size_t>(dx - disk_[j].dx)].weight : 0.0);
      std::uint64_t all = in ? ~std::uint64_t{0} : 0;
      double mask;
      std::memcpy(&mask, &all, sizeof mask);
      bound_mask_.push_back(mask);
    }
    j = k;
  }
  const int side = 2 * disk_r_ + 1;
  stencil_.assign(static_cast<std::size_t>(side) * side, 0.0);
  for (const auto& d : disk_) stencil_[(d.dy + disk_r_) * side + (d.dx + disk_r_)] = d.weight;

  // Staying, then `branching` moves spread evenly by angle over the outer
  // ring of the reachable disk (the moves that cover new ground fastest).
  moves_.push_back({0, 0, 0.0});
  std::vector<Offset> ring;
  for (const auto& o : g.disk(d_max_m_, /*inclusive=*/true))
    if (o.distance_m > d_max_m_ - g.cell_m() * (1 - 1e-9)) ring.push_back(o);
  std::stable_sort(ring.begin(), ring.end(), [](const Offset& a, const Offset& b) {
    return std::atan2(a.dy, a.dx) < std::atan2(b.dy, b.dx);
  });
  const std::size_t b = std::min<std::size_t>(static_cast<std::size_t>(cfg_.branching), ring.size());
  for (std::size_t k = 0; k < b; ++k) moves_.push_back(ring[k * ring.size() / b]);
  for (const auto& m : moves_) move_r_ = std::max({move_r_, std::abs(m.dx), std::abs(m.dy)});
  std::vector<std::pair<int, int>> steps;
  for (const auto& m : moves_) steps.emplace_back(m.dx, m.dy);
  move_shape_ = shape_of(steps, move_r_);
  return_memo_ = CellPages<long long>(g.size(), 0);
  return_stamp_ = CellPages<std::uint32_t>(g.size(), 0);
  nearest2_ = CellPages<double>(g.size(), std::numeric_limits<double>::infinity());
  nearest_seen_ = CellPages<std::uint32_t>(g.size(), 0);
  sensed_ = CellPages<double>(g.size(), 0.0);
  sensed_stamp_ = CellPages<std::uint32_t>(g.size(), 0);
  kept_term_ = CellPages<KeptTerm>(g.size(), {~std::uint64_t{0}, 0, 0, 0.0});


  // Territories: the cells whose nearest start (ties to the lower id) is ours.
  if (robots_ > 1 && cfg_.territory_weight < 1.0) {
    mine_.assign(g.size(), 0);
    for (Cell c = 0; c < g.size(); ++c) {
      const Point2 p = g.centre(c);
      std::uint32_t best = 0;
      double best_d = std::numeric_limits<double>::infinity();
      for (std::uint32_t r = 0; r < robots_; ++r) {
        const double dx = p[0] - s.robots[r].start_m[0], dy = p[1] - s.robots[r].start_m[1];
        const double d2 = dx * dx + dy * dy;
        if (d2 < best_d) best_d = d2, best = r;
      }
      mine_[c] = best == robot_;
    }
  }
}

void HorizonPlanner::observe(const ChannelObservation& o) {
  if (!grid_.valid(o.cell)) return;
  if (measured_[o.cell] < 0) {
    measured_[o.cell] = o.power_db > power_threshold_db_ ? 1 : 0;  // the rule of eq. 2
    if (measured_[o.cell]) connected_.push_back(o.cell);
  }
  if (!share_ || o.robot == robot_ || o.robot == ChannelObservation::kSurvey) return;
  // Another robot sensed from o.cell at o.step: pool its information.
  if (peer_S_.empty()) peer_S_.assign(grid_.size(), 0.0), peer_e_.assign(grid_.size(), 1.0);
  const int px = grid_.ix(o.cell), py = grid_.iy(o.cell);
  for (const auto& d : disk_) {
    if (!grid_.contains(px + d.dx, py + d.dy)) continue;
    const Cell c = grid_.index(px + d.dx, py + d.dy);
    peer_S_[c] += d.weight;
    peer_e_[c] = (*error_)(peer_S_[c]);
  }
}

std::optional<double> HorizonPlanner::known_connection(Cell c) const {
  if (measured_[c] < 0) return std::nullopt;
  return static_cast<double>(measured_[c]);
}

double HorizonPlanner::others_factor(Cell c) const {
  double f = mine_.empty() || mine_[c] ? 1.0 : cfg_.territory_weight;
  if (!peer_e_.empty()) f *= peer_e_[c];
  return f;
}

long long HorizonPlanner::steps_to(double distance_m) const {
  return std::max(1LL, static_cast<long long>(std::ceil(distance_m / d_max_m_ - 1e-9)));
}

long long HorizonPlanner::return_steps(Cell c) const {
  const Point2 p = grid_.centre(c);
  const auto& set = S_ ? rendezvous_ : connected_;
  if (set.empty()) return steps_to(std::hypot(p[0] - base_m_[0], p[1] - base_m_[1]));
  double best = std::numeric_limits<double>::infinity();
  for (Cell k : set) {
    const Point2 q = grid_.centre(k);
    best = std::min(best, (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]));
  }
  return steps_to(std::sqrt(best));
}

// return_steps of a cell during a plan, once per cell and plan. The fast
// path keeps, per cell, the nearest squared distance to the connected cells
// seen so far and adds the newer ones: the minimum over all of them is the
// one over the plan's rendezvous cells (those left out are farther than the
// nearest, the same squared distances bit for bit).
long long HorizonPlanner::plan_return_steps(Cell c) {
  if (return_stamp_[c] == plan_) return return_memo_[c];
  return_stamp_[c] = plan_;
  if (reference_ || connected_.empty()) return return_memo_[c] = return_steps(c);
  const Point2 p = grid_.centre(c);
  double& best = nearest2_[c];
  for (std::uint32_t& k = nearest_seen_[c]; k < connected_.size(); ++k) {
    const Point2 q = grid_.centre(connected_[k]);
    best = std::min(best, (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]));
  }
  return return_memo_[c] = steps_to(std::sqrt(best));
}

// The memo of e for the planners of this thread with the same error term
// (objective and prior: e is a function of S alone), one table for all of a
// run's robots: they plan one after another and meet the same sums, and one
// table stays in the cache where eight would not. Every slot starts as the
// entry of S = +0 (a true one).
HorizonPlanner::ErrorMemo& HorizonPlanner::thread_memo() const {
  thread_local std::map<std::pair<std::string, double>, ErrorMemo> memos;
  ErrorMemo& m = memos[{cfg_.objective, prior_}];
  if (m.slot.empty()) {
    const double zero = 0.0;
    std::uint64_t zero_bits;
    std::memcpy(&zero_bits, &zero, sizeof zero_bits);
    m.slot.assign(std::size_t{1} << ErrorMemo::kBits, {zero_bits, (*error_)(zero)});
  }
  return m;
}

namespace {
std::uint64_t bits_of(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}
}  // namespace

// The miss path of e_of, kept out of line so that the hit inlines.
__attribute__((noinline)) double HorizonPlanner::e_fill(std::pair<std::uint64_t, double>& slot, std::uint64_t bits,
                                                        double S) const {
  slot = {bits, (*error_)(S)};
  return slot.second;
}

inline double HorizonPlanner::e_of(double S) const {
  const std::uint64_t bits = bits_of(S);
  auto& slot = memo_->slot[memo_index(bits)];
  return slot.first == bits ? slot.second : e_fill(slot, bits, S);
}

// The rows of the square of side 2 (reach + disk_r + pad) + 1 that the disks
// around the given offsets (children of the square's centre) cover.
HorizonPlanner::Shape HorizonPlanner::shape_of(const std::vector<std::pair<int, int>>& children, int reach) const {
  const int R = reach + disk_r_ + pad_;
  Shape shape{reach, std::vector<std::pair<int, int>>(static_cast<std::size_t>(2 * R + 1), {1, 0})};
  for (const auto& [ox, oy] : children)
    for (const BoundRow& r : bound_rows_) {
      auto& row = shape.rows[static_cast<std::size_t>(R + oy + r.dy)];
      const int lo = R + ox + r.lo, hi = R + ox + r.hi;
      if (row.first > row.second) row = {lo, hi};
      row.first = std::min(row.first, lo), row.second = std::max(row.second, hi);
    }
  return shape;
}

// The parent's s_P on the square of cells within reach + disk_r (+ pad) of
// `centre` (its last pose; the current cell at the root): S plus the stencil
// of every pose whose square covers the cell, in path order (zeros included,
// as path_gain adds them), so that s_P(x) is path_gain's s bit for bit; then
// e(s_P), F and the drop bounds, on the cells of the shape.
void HorizonPlanner::build_patch(Patch& p, const Node& parent, Cell centre, const Shape& shape) {
  const int R = shape.reach + disk_r_ + pad_, side = 2 * R + 1, st = 2 * disk_r_ + 1;
  p.x0 = grid_.ix(centre) - R, p.y0 = grid_.iy(centre) - R;
  if (side != p.side) {
    p.side = side;
    p.offset.clear();
    for (const auto& d : disk_) p.offset.push_back(static_cast<std::ptrdiff_t>(d.dy) * side + d.dx);
  }
  const std::size_t n = static_cast<std::size_t>(side) * side;
  for (auto* v : {&p.s, &p.e, &p.F, &p.cap, &p.p, &p.q}) v->resize(n);
  double* __restrict s = p.s.data();
  double* __restrict e = p.e.data();
  double* __restrict F = p.F.data();
  double* __restrict cap = p.cap.data();
  double* __restrict bp = p.p.data();
  double* __restrict bq = p.q.data();
  const double* S = S_->data();
  const int nx = grid_.nx(), ny = grid_.ny();
  // The shape's columns of row y on the grid: [a, b].
  auto on_grid = [&](int y, int& a, int& b) {
    const auto [lo, hi] = shape.rows[static_cast<std::size_t>(y)];
    const bool row_in = p.y0 + y >= 0 && p.y0 + y < ny;
    a = row_in ? std::max(lo, -p.x0) : hi + 1, b = row_in ? std::min(hi, nx - 1 - p.x0) : hi;
    return lo <= hi;
  };
  for (int y = 0; y < side; ++y) {
    int a, b;
    if (!on_grid(y, a, b)) continue;
    const auto [lo, hi] = shape.rows[static_cast<std::size_t>(y)];
    const std::size_t row = static_cast<std::size_t>(y) * side;
    for (int x = lo; x <= hi; ++x)
      if (x < a || x > b) s[row + x] = 0.0, cap[row + x] = 0.0, bp[row + x] = 0.0, bq[row + x] = 1.0;
    if (a > b) continue;
    const std::ptrdiff_t g = static_cast<std::ptrdiff_t>(p.y0 + y) * nx + p.x0;
    for (int x = a; x <= b; ++x) s[row + x] = S[g + x];
  }
  for (int k = 0; k < parent.depth; ++k) {
    const int px = grid_.ix(parent.path[k]) - p.x0, py = grid_.iy(parent.path[k]) - p.y0;
    const int x_lo = std::max(0, px - disk_r_), x_hi = std::min(side - 1, px + disk_r_);
    for (int y = std::max(0, py - disk_r_); y <= std::min(side - 1, py + disk_r_); ++y) {
      double* __restrict row = s + static_cast<std::size_t>(y) * side;
      const double* w = stencil_.data() + (static_cast<std::ptrdiff_t>(y - py + disk_r_) * st + disk_r_ - px);
      for (int x = x_lo; x <= x_hi; ++x) row[x] += w[x];
    }
  }
  const bool territory = !mine_.empty(), peers = !peer_e_.empty();
  for (int y = 0; y < side; ++y) {
    int a, b;
    if (!on_grid(y, a, b) || a > b) continue;
    const std::size_t i0 = static_cast<std::size_t>(y) * side + a, m = static_cast<std::size_t>(b - a + 1);
    const Cell c0 = grid_.index(p.x0 + a, p.y0 + y);
    // The row's memo slots first, together (the lookups are what costs), then e and F.
    slots_.resize(m);
    for (std::size_t i = 0; i < m; ++i) {
      slots_[i] = &memo_->slot[memo_index(bits_of(s[i0 + i]))];
      __builtin_prefetch(slots_[i]);
    }
    for (std::size_t i = 0; i < m; ++i) {
      const std::uint64_t bits = bits_of(s[i0 + i]);
      e[i0 + i] = slots_[i]->first == bits ? slots_[i]->second : e_fill(*slots_[i], bits, s[i0 + i]);
    }
    for (std::size_t i = 0; i < m; ++i) F[i0 + i] = territory && !mine_[c0 + i] ? cfg_.territory_weight : 1.0;
    if (peers)
      for (std::size_t i = 0; i < m; ++i) F[i0 + i] *= peer_e_[c0 + i];
    error_->drop_bounds(s + i0, e + i0, m, w_max_, bp + i0, bq + i0);
    for (std::size_t i = i0; i < i0 + m; ++i) cap[i] = F[i] * e[i], bp[i] *= F[i];
  }
}

// path_gain from the patch of the parent (build_patch): the same terms,
// F(x) (e(s) - e(s + w)), summed in the same order. The memo's slots of a
// disk's arguments are fetched first, together: the lookups are what costs.
double HorizonPlanner::path_gain_fast(const Patch& p, Cell c) {
  const int cx = grid_.ix(c), cy = grid_.iy(c);
  const bool inside = cx >= disk_r_ && cy >= disk_r_ && cx + disk_r_ < grid_.nx() && cy + disk_r_ < grid_.ny();
  const std::ptrdiff_t base = static_cast<std::ptrdiff_t>(cy - p.y0) * p.side + (cx - p.x0);
  const std::size_t n = disk_.size();
  args_.resize(n);
  slots_.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    const DiskCell& d = disk_[j];
    if (!inside && !grid_.contains(cx + d.dx, cy + d.dy)) {
      slots_[j] = nullptr;
      continue;
    }
    const double a = args_[j] = p.s[static_cast<std::size_t>(base + p.offset[j])] + d.weight;
    slots_[j] = &memo_->slot[memo_index(bits_of(a))];
    __builtin_prefetch(slots_[j]);
  }
  double gain = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    if (!slots_[j]) continue;
    const auto i = static_cast<std::size_t>(base + p.offset[j]);
    const std::uint64_t bits = bits_of(args_[j]);
    const double e_next = slots_[j]->first == bits ? slots_[j]->second : e_fill(*slots_[j], bits, args_[j]);
    gain += p.F[i] * (p.e[i] - e_next);
  }
  return gain;
}

// An upper bound on path_gain_fast(p, c): the terms' drop bounds, a margin
// for the rounding of both sums.
double HorizonPlanner::gain_bound(const Patch& p, Cell c) const {
  const std::ptrdiff_t base = static_cast<std::ptrdiff_t>(grid_.iy(c) - p.y0) * p.side + (grid_.ix(c) - p.x0);
  double bound = 0.0;
#if defined(CAS_AVX2_PATH)
  if (avx2_paths()) {
    bound = gain_bound_avx2(p, base);
  } else
#endif
  {
    for (std::size_t j = 0; j < disk_.size(); ++j) {
      const auto i = static_cast<std::size_t>(base + p.offset[j]);
      const double w = disk_[j].weight;
      bound += std::min(p.cap[i], p.p[i] * w / (p.q[i] + w));
    }
  }
  return bound * (1 + 1e-9) + static_cast<double>(disk_.size()) * MapErrorTerm::kDropSlack;
}

#if defined(CAS_AVX2_PATH)
// The same terms, four a vector over the padded rows (a padding lane masked
// to 0 whatever the patch holds there), summed in another order: within the
// margin.
__attribute__((target("avx2"))) double HorizonPlanner::gain_bound_avx2(const Patch& p, std::ptrdiff_t base) const {
  __m256d sum = _mm256_setzero_pd();
  const double* w = bound_w_.data();
  const double* mask = bound_mask_.data();
  const double *cap = p.cap.data() + base, *pp = p.p.data() + base, *q = p.q.data() + base;
  for (const BoundRow& r : bound_rows_) {
    const std::ptrdiff_t row = static_cast<std::ptrdiff_t>(r.dy) * p.side + r.dx0;
    for (int x = 0; x < bound_width_; x += 4, w += 4, mask += 4) {
      const __m256d wv = _mm256_loadu_pd(w);
      const __m256d t = _mm256_min_pd(_mm256_loadu_pd(cap + row + x),
                                      _mm256_div_pd(_mm256_mul_pd(_mm256_loadu_pd(pp + row + x), wv),
                                                    _mm256_add_pd(_mm256_loadu_pd(q + row + x), wv)));
      sum = _mm256_add_pd(sum, _mm256_and_pd(t, _mm256_loadu_pd(mask)));
    }
  }
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, sum);
  return (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
}
#endif

// The children of a level carry bounds of their gains and scores (score() is
// monotone in the last gain, and in the last lambda while every gain is >= 0,
// so an unpredicted lambda is bounded by 1). In order of bound, the best
// first, a child's lambda is predicted (with the next few children's that
// can still be kept: one call), its bound rescored, then its exact gain and
// score computed, until every child left is bounded below the width-th best
// exact score among the end cells seen (below the best one at the last
// level, where only the best path counts), which it then cannot reach; those
// are dropped, the others keep their generation order. The level's selection
// then keeps what it would have kept of all the children: a dropped child
// ends below the width-th best end cell, beats no kept path to its cell, and
// ties none. Predictions are per cell (the predictor's lanes are
// independent), so which cells are asked together changes no value.
void HorizonPlanner::settle_gains(const PlanInput& in, int d, bool last, std::size_t width) {
  const std::size_t n = next_.size();
  const bool all = !last && n <= width;  // every child is kept
  order_.resize(n);
  for (std::size_t i = 0; i < n; ++i) order_[i] = i;
  std::stable_sort(order_.begin(), order_.end(),
                   [&](std::size_t a, std::size_t b) { return next_[a].score > next_[b].score; });
  std::vector<char> exact(n, 0);
  kept_.clear();
  double theta = -std::numeric_limits<double>::infinity();
  auto predicted = [&](Cell c) { return measured_[c] >= 0 || lambda_cache_.count(c) > 0; };
  if (all) {
    batch_.clear();
    for (const Node& c : next_) batch_.push_back(c.path[d - 1]);
    predict_lambdas(in, batch_);
  }
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = order_[k];
    Node& c = next_[i];
    if (!all && c.score < theta) break;
    const Cell cell = c.path[d - 1];
    if (!predicted(cell)) {
      batch_.assign(1, cell);
      for (std::size_t j = k + 1; j < n && batch_.size() < kLambdaBatch; ++j) {
        const Node& o = next_[order_[j]];
        if (o.score < theta) break;
        const Cell oc = o.path[d - 1];
        if (!predicted(oc) && std::find(batch_.begin(), batch_.end(), oc) == batch_.end()) batch_.push_back(oc);
      }
      predict_lambdas(in, batch_);
    }
    if (c.lambda[d - 1] != lambda_of(cell)) {
      c.lambda[d - 1] = lambda_of(cell);
      c.score = score(c);
      if (!all && c.score < theta) continue;
    }
    c.gain[d - 1] = path_gain_fast(patches_[owner_[i]], cell);
    c.score = score(c);
    exact[i] = 1;
    if (all) continue;
    if (last) {
      theta = std::max(theta, c.score);
      continue;
    }
    auto it = std::find_if(kept_.begin(), kept_.end(), [&](const auto& e) { return e.first == cell; });
    if (it == kept_.end()) kept_.emplace_back(cell, c.score);
    else it->second = std::max(it->second, c.score);
    if (kept_.size() >= width) {
      top_.clear();
      for (const auto& e : kept_) top_.push_back(e.second);
      std::nth_element(top_.begin(), top_.begin() + (width - 1), top_.end(), std::greater<>());
      theta = top_[width - 1];
    }
  }
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (exact[i]) next_[m++] = next_[i];
  next_.resize(m);
}

// The connection probability a plan uses for c: measured, predicted, or
// (lambda_bound) 1 where it is not predicted yet.
double HorizonPlanner::lambda_of(Cell c) const {
  if (measured_[c] >= 0) return measured_[c];
  const auto it = lambda_cache_.find(c);
  if (it == lambda_cache_.end()) throw std::logic_error("horizon planner: no prediction for a cell");
  return it->second;
}
double HorizonPlanner::lambda_bound(Cell c) const {
  if (measured_[c] >= 0) return measured_[c];
  const auto it = lambda_cache_.find(c);
  return it == lambda_cache_.end() ? 1.0 : it->second;
}

// G_h of the path that extends `parent` by c: the error the disk around c
// removes, given what the parent's poses c_1..c_{h-1} sensed before it.
double HorizonPlanner::path_gain(const Node& parent, Cell c) const {
  const int cx = grid_.ix(c), cy = grid_.iy(c), side = 2 * disk_r_ + 1;
  std::array<int, kMaxDepth> near_x{}, near_y{};
  int n_near = 0;
  for (int k = 0; k < parent.depth; ++k) {
    const int x = grid_.ix(parent.path[k]), y = grid_.iy(parent.path[k]);
    if (std::abs(x - cx) <= 2 * disk_r_ && std::abs(y - cy) <= 2 * disk_r_) near_x[n_near] = x, near_y[n_near++] = y;
  }
  const auto& S = *S_;
  const MapErrorTerm& e = *error_;
  double gain = 0.0;
  for (const auto& d : disk_) {
    const int x = cx + d.dx, y = cy + d.dy;
    if (!grid_.contains(x, y)) continue;
    const Cell cell = grid_.index(x, y);
    double s = S[cell];
    for (int k = 0; k < n_near; ++k) {
      const int ox = x - near_x[k], oy = y - near_y[k];
      if (std::abs(ox) <= disk_r_ && std::abs(oy) <= disk_r_) s += stencil_[(oy + disk_r_) * side + (ox + disk_r_)];
    }
    gain += others_factor(cell) * (e(s) - e(s + d.weight));
  }
  return gain;
}

double HorizonPlanner::score(const Node& n) {
  const long long r = plan_return_steps(n.path[n.depth - 1]);
  double v = 0.0;
  for (int h = 1; h <= n.depth; ++h) {
    const double g = n.gain[h - 1] + (h == 1 ? backlog_ : 0.0);
    double w = expected_delivered_steps(n.lambda.data(), n.depth, h, T_, r) / T_;
    if (cfg_.final_weight > 0) w += cfg_.final_weight * delivered_by_end(n.lambda.data(), n.depth, h, T_, r);
    v += g * w + cfg_.connect_weight * n.lambda[h - 1];
  }
  return v;
}

// The backlog: e(S_kept) - e(S_now) over the cells the undelivered poses sensed.
// The reference sorts the poses' (cell, weight) pairs by cell; the fast path
// adds each cell's weights in the same order (pose order) into a dense array
// and sorts only the cells: the same sums, cell by cell in the same order.
double HorizonPlanner::backlog(const PlanInput& in) {
  if (!in.undelivered_poses || in.undelivered_poses->empty()) return 0.0;
  const auto& S = *S_;
  double total = 0.0;
  auto add = [&](Cell c, double w) {
    const double kept = std::max(0.0, S[c] - w), now = S[c];
    total += others_factor(c) * ((reference_ ? (*error_)(kept) : e_of(kept)) - (reference_ ? (*error_)(now) : e_of(now)));
  };
  if (reference_) {
    std::vector<std::pair<Cell, double>> added;
    for (Cell p : *in.undelivered_poses) {
      const int px = grid_.ix(p), py = grid_.iy(p);
      for (const auto& d : disk_)
        if (grid_.contains(px + d.dx, py + d.dy)) added.emplace_back(grid_.index(px + d.dx, py + d.dy), d.weight);
    }
    std::stable_sort(added.begin(), added.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (std::size_t i = 0; i < added.size();) {
      const Cell c = added[i].first;
      double w = 0.0;
      for (; i < added.size() && added[i].first == c; ++i) w += added[i].second;
      add(c, w);
    }
    return total;
  }
  touched_.clear();
  for (Cell p : *in.undelivered_poses) {
    const int px = grid_.ix(p), py = grid_.iy(p);
    for (const auto& d : disk_) {
      if (!grid_.contains(px + d.dx, py + d.dy)) continue;
      const Cell c = grid_.index(px + d.dx, py + d.dy);
      if (sensed_stamp_[c] != plan_) sensed_stamp_[c] = plan_, sensed_[c] = 0.0, touched_.push_back(c);
      sensed_[c] += d.weight;
    }
  }
  std::sort(touched_.begin(), touched_.end());
  // A cell's term, F (e(S - w) - e(S)), is kept while its S, w and F are
  // (by their bits): most of the backlog's cells are the same from plan to plan.
  for (Cell c : touched_) {
    KeptTerm& k = kept_term_[c];
    const double F = others_factor(c);
    const std::uint64_t sb = bits_of(S[c]), wb = bits_of(sensed_[c]), fb = bits_of(F);
    if (k.S != sb || k.w != wb || k.F != fb) {
      const double kept = std::max(0.0, S[c] - sensed_[c]);
      k = {sb, wb, fb, F * (e_of(kept) - e_of(S[c]))};
    }
    total += k.term;
  }
  return total;
}

void HorizonPlanner::predict_lambdas(const PlanInput& in, const std::vector<Cell>& cells) {
  query_.clear();
  for (Cell c : cells)
    if (measured_[c] < 0 && !lambda_cache_.count(c)) {
      lambda_cache_[c] = 0.0;  // placeholder, so a cell is queried once
      query_.push_back(c);
    }
  if (query_.empty()) return;
  if (!in.log_connect_at) throw std::logic_error("horizon planner: no channel prediction (log_connect_at)");
  in.log_connect_at(query_, query_out_);
  for (std::size_t i = 0; i < query_.size(); ++i) lambda_cache_[query_[i]] = std::exp(query_out_[i]);
}

std::size_t HorizonPlanner::choose(const PlanInput& in) {
  if (!in.information || !in.candidates || in.candidates->empty())
    throw std::logic_error("horizon planner: the plan input lacks the robot's map or candidates");
  if (in.steps_total == 0 || in.step == 0 || in.step > in.steps_total)
    throw std::logic_error("horizon planner: step " + std::to_string(in.step) + " of a run of " +
                           std::to_string(in.steps_total) + " steps");
  S_ = in.information;
  // S_ marks a plan in progress (return_steps() then uses its rendezvous
  // cells): cleared however choose() ends.
  struct Clear {
    const std::vector<double>*& s;
    ~Clear() { s = nullptr; }
  } clear{S_};
  T_ = static_cast<int>(in.steps_total - in.step) + 1;  // >= 1: the step is in the run (checked above)
  const int depth = std::min(cfg_.steps, T_);
  lambda_cache_.clear();
  if (++plan_ == 0) {
    return_stamp_.reset(), sensed_stamp_.reset();
    plan_ = 1;
  }
  memo_ = &thread_memo();
  backlog_ = backlog(in);

  // Rendezvous cells that can be the nearest to any cell the search reaches
  // (triangle inequality: within d_near + 2 * reach of the current cell).
  rendezvous_.clear();
  if (!connected_.empty()) {
    std::vector<double> dist(connected_.size());
    double near = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < connected_.size(); ++k)
      near = std::min(near, dist[k] = grid_.distance_m(connected_[k], in.current));
    const double limit = near + 2.0 * depth * d_max_m_ + grid_.cell_m();
    for (std::size_t k = 0; k < connected_.size(); ++k)
      if (dist[k] <= limit) rendezvous_.push_back(connected_[k]);
  }

  int root_reach = 0;  // of the candidates from the current cell (Chebyshev)
  for (Cell c : *in.candidates)
    root_reach = std::max({root_reach, std::abs(grid_.ix(c) - grid_.ix(in.current)),
                           std::abs(grid_.iy(c) - grid_.iy(in.current))});
  const std::size_t width = static_cast<std::size_t>(cfg_.beam_width);
  if (!reference_) {
    std::vector<std::pair<int, int>> offsets;
    for (Cell c : *in.candidates)
      offsets.emplace_back(grid_.ix(c) - grid_.ix(in.current), grid_.iy(c) - grid_.iy(in.current));
    root_shape_ = shape_of(offsets, root_reach);
  }
  std::vector<Cell> cells;
  Node root;
  level_.assign(1, root);
  for (int d = 1; d <= depth; ++d) {
    next_.clear();
    cells.clear();
    owner_.clear();
    if (!reference_ && patches_.size() < level_.size()) patches_.resize(level_.size());
    for (std::size_t pi = 0; pi < level_.size(); ++pi) {
      const Node& parent = level_[pi];
      const Cell from = d == 1 ? in.current : parent.path[d - 2];
      if (!reference_) build_patch(patches_[pi], parent, from, d == 1 ? root_shape_ : move_shape_);
      const int fx = grid_.ix(from), fy = grid_.iy(from);
      const std::size_t n_moves = d == 1 ? in.candidates->size() : moves_.size();
      for (std::size_t m = 0; m < n_moves; ++m) {
        Cell c;
        if (d == 1) {
          c = (*in.candidates)[m];
        } else {
          if (!grid_.contains(fx + moves_[m].dx, fy + moves_[m].dy)) continue;
          c = grid_.index(fx + moves_[m].dx, fy + moves_[m].dy);
        }
        Node child = parent;
        child.path[d - 1] = c;
        child.gain[d - 1] = reference_ ? path_gain(parent, c) : gain_bound(patches_[pi], c);
        child.depth = d;
        if (d == 1) child.first = m;
        next_.push_back(child);
        owner_.push_back(static_cast<std::uint32_t>(pi));
        cells.push_back(c);
      }
    }
    // The fast path predicts lambda only where settle_gains needs it, if
    // score() is monotone in it: every gain of the parents >= 0 (the
    // children's bounds are).
    bool lazy = !reference_;
    for (const Node& parent : level_)
      for (int h = 1; h < d; ++h) lazy = lazy && parent.gain[h - 1] + (h == 1 ? backlog_ : 0.0) >= 0;
    lazy = lazy && (d > 1 || backlog_ >= 0);
    if (!lazy) predict_lambdas(in, cells);
    for (Node& n : next_) {
      n.lambda[d - 1] = lazy ? lambda_bound(n.path[d - 1]) : lambda_of(n.path[d - 1]);
      n.score = score(n);
    }
    if (!reference_) settle_gains(in, d, d == depth, width);
    if (next_.size() > width) {
      // The best path per end cell (the first generated on ties), then the best `width`.
      std::unordered_map<Cell, std::size_t> best;
      for (std::size_t i = 0; i < next_.size(); ++i) {
        auto [it, fresh] = best.emplace(next_[i].path[d - 1], i);
        if (!fresh && next_[i].score > next_[it->second].score) it->second = i;
      }
      std::vector<std::size_t> keep;
      for (std::size_t i = 0; i < next_.size(); ++i)
        if (best.at(next_[i].path[d - 1]) == i) keep.push_back(i);
      std::stable_sort(keep.begin(), keep.end(),
                       [&](std::size_t a, std::size_t b) { return next_[a].score > next_[b].score; });
      keep.resize(std::min(keep.size(), width));
      std::sort(keep.begin(), keep.end());  // generation order, for the tie-break
      level_.clear();
      for (std::size_t i : keep) level_.push_back(next_[i]);
    } else {
      level_.swap(next_);
    }
  }
  std::size_t best = 0;
  for (std::size_t i = 1; i < level_.size(); ++i)
    if (level_[i].score > level_[best].score) best = i;
  const Node& b = level_[best];
  last_path_.assign(b.path.begin(), b.path.begin() + b.depth);
  last_value_ = b.score;
  return b.first;
}

}  // namespace cas
