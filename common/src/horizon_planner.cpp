#include "cas/horizon_planner.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "cas/channel.hpp"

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
      error_(s.planner.horizon.objective == "error_probability"
                 ? std::unique_ptr<MapErrorTerm>(std::make_unique<LocalErrorTerm>(s.prior))
                 : std::make_unique<BhattacharyyaTerm>(InformationTable::shared(decision_threshold(s.prior)))),
      disk_(SensingModel(s.sensing, g).disk()),
      measured_(g.size(), -1) {
  if (cfg_.steps < 1 || cfg_.steps > kMaxDepth) throw std::invalid_argument("planner.horizon.steps must be in 1..16");
  for (const auto& d : disk_) disk_r_ = std::max({disk_r_, std::abs(d.dx), std::abs(d.dy)});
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

  // Every memo slot starts as the entry of S = +0 (a true one).
  const double zero = 0.0;
  std::uint64_t zero_bits;
  std::memcpy(&zero_bits, &zero, sizeof zero_bits);
  memo_.slot.assign(std::size_t{1} << ErrorMemo::kBits, {zero_bits, (*error_)(zero)});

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
  auto& slot = memo_.slot[memo_index(bits)];
  return slot.first == bits ? slot.second : e_fill(slot, bits, S);
}

// The parent's s_P on the square of cells within reach + disk_r of `centre`
// (its last pose; the current cell at the root): S plus the stencil of every
// pose whose square covers the cell, in path order (zeros included, as
// path_gain adds them), so that s_P(x) is path_gain's s bit for bit.
void HorizonPlanner::build_patch(const Node& parent, Cell centre, int reach) {
  const int R = reach + disk_r_, side = 2 * R + 1, st = 2 * disk_r_ + 1;
  Patch& p = patch_;
  p.x0 = grid_.ix(centre) - R, p.y0 = grid_.iy(centre) - R;
  if (side != p.side) {
    p.side = side;
    p.offset.clear();
    for (const auto& d : disk_) p.offset.push_back(static_cast<std::ptrdiff_t>(d.dy) * side + d.dx);
  }
  const std::size_t n = static_cast<std::size_t>(side) * side;
  p.s.assign(n, 0.0);
  p.e.assign(n, std::numeric_limits<double>::quiet_NaN());
  p.F.resize(n);
  const auto& S = *S_;
  for (int y = std::max(0, -p.y0); y < std::min(side, grid_.ny() - p.y0); ++y)
    for (int x = std::max(0, -p.x0); x < std::min(side, grid_.nx() - p.x0); ++x)
      p.s[static_cast<std::size_t>(y) * side + x] = S[grid_.index(p.x0 + x, p.y0 + y)];
  for (int k = 0; k < parent.depth; ++k) {
    const int px = grid_.ix(parent.path[k]) - p.x0, py = grid_.iy(parent.path[k]) - p.y0;
    for (int y = std::max(0, py - disk_r_); y <= std::min(side - 1, py + disk_r_); ++y)
      for (int x = std::max(0, px - disk_r_); x <= std::min(side - 1, px + disk_r_); ++x)
        p.s[static_cast<std::size_t>(y) * side + x] += stencil_[(y - py + disk_r_) * st + (x - px + disk_r_)];
  }
}

// path_gain from the patch of the parent (build_patch): the same terms,
// F(x) (e(s) - e(s + w)), summed in the same order. The memo's slots of a
// disk's arguments are fetched first, together: the lookups are what costs.
double HorizonPlanner::path_gain_fast(Cell c) {
  const int cx = grid_.ix(c), cy = grid_.iy(c);
  const bool inside = cx >= disk_r_ && cy >= disk_r_ && cx + disk_r_ < grid_.nx() && cy + disk_r_ < grid_.ny();
  Patch& p = patch_;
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
    slots_[j] = &memo_.slot[memo_index(bits_of(a))];
    __builtin_prefetch(slots_[j]);
  }
  double gain = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    if (!slots_[j]) continue;
    const auto i = static_cast<std::size_t>(base + p.offset[j]);
    if (std::isnan(p.e[i])) {
      p.e[i] = e_of(p.s[i]);
      p.F[i] = others_factor(grid_.index(cx + disk_[j].dx, cy + disk_[j].dy));
    }
    const std::uint64_t bits = bits_of(args_[j]);
    const double e_next = slots_[j]->first == bits ? slots_[j]->second : e_fill(*slots_[j], bits, args_[j]);
    gain += p.F[i] * (p.e[i] - e_next);
  }
  return gain;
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

double HorizonPlanner::score(const Node& n) const {
  const long long r = return_steps(n.path[n.depth - 1]);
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
double HorizonPlanner::backlog(const PlanInput& in) const {
  if (!in.undelivered_poses || in.undelivered_poses->empty()) return 0.0;
  std::vector<std::pair<Cell, double>> added;
  for (Cell p : *in.undelivered_poses) {
    const int px = grid_.ix(p), py = grid_.iy(p);
    for (const auto& d : disk_)
      if (grid_.contains(px + d.dx, py + d.dy)) added.emplace_back(grid_.index(px + d.dx, py + d.dy), d.weight);
  }
  std::stable_sort(added.begin(), added.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  const auto& S = *S_;
  double total = 0.0;
  for (std::size_t i = 0; i < added.size();) {
    const Cell c = added[i].first;
    double w = 0.0;
    for (; i < added.size() && added[i].first == c; ++i) w += added[i].second;
    const double kept = std::max(0.0, S[c] - w), now = S[c];
    total += others_factor(c) * ((reference_ ? (*error_)(kept) : e_of(kept)) - (reference_ ? (*error_)(now) : e_of(now)));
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
  backlog_ = backlog(in);
  lambda_cache_.clear();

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

  auto lambda_of = [&](Cell c) {
    const auto known = known_connection(c);
    return known ? *known : lambda_cache_.at(c);
  };
  int root_reach = 0;  // of the candidates from the current cell (Chebyshev)
  for (Cell c : *in.candidates)
    root_reach = std::max({root_reach, std::abs(grid_.ix(c) - grid_.ix(in.current)),
                           std::abs(grid_.iy(c) - grid_.iy(in.current))});
  const std::size_t width = static_cast<std::size_t>(cfg_.beam_width);
  std::vector<Cell> cells;
  Node root;
  level_.assign(1, root);
  for (int d = 1; d <= depth; ++d) {
    next_.clear();
    cells.clear();
    for (const Node& parent : level_) {
      if (!reference_) build_patch(parent, d == 1 ? in.current : parent.path[d - 2], d == 1 ? root_reach : move_r_);
      const Cell from = d == 1 ? in.current : parent.path[d - 2];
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
        child.gain[d - 1] = reference_ ? path_gain(parent, c) : path_gain_fast(c);
        child.depth = d;
        if (d == 1) child.first = m;
        next_.push_back(child);
        cells.push_back(c);
      }
    }
    predict_lambdas(in, cells);
    for (Node& n : next_) {
      n.lambda[d - 1] = lambda_of(n.path[d - 1]);
      n.score = score(n);
    }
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
