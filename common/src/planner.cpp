#include "cas/planner.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <stdexcept>

#include "cas/horizon_planner.hpp"
#include "cas/rng.hpp"

namespace cas {

std::size_t first_argmax(const std::vector<double>& v) {
  std::size_t best = 0;
  for (std::size_t i = 1; i < v.size(); ++i)
    if (v[i] > v[best]) best = i;
  return best;
}

namespace {

// Eq. 14-15: argmax of log E[lambda] + log(backlog + gain). Candidates are
// visited in decreasing E[lambda]; one whose E[lambda] times the sensing bound
// is below the best J so far cannot win and is not evaluated. The result is
// the argmax over all candidates with the first-in-order tie-break.
class CommAware final : public Planner {
 public:
  std::size_t choose(const PlanInput& in) override {
    const auto& lc = in.log_connect();
    const std::size_t n = lc.size();
    if (!in.sensing_one) {
      const auto& s = in.sensing();
      score_.resize(n);
      for (std::size_t i = 0; i < n; ++i) score_[i] = lc[i] + log_or_minus_inf(s[i]);
      return first_argmax(score_);
    }
    order_.resize(n);
    for (std::size_t i = 0; i < n; ++i) order_[i] = i;
    std::stable_sort(order_.begin(), order_.end(), [&](std::size_t a, std::size_t b) { return lc[a] > lc[b]; });
    const double log_ub = log_or_minus_inf(in.sensing_upper_bound);
    double best = -std::numeric_limits<double>::infinity();
    std::size_t best_i = 0;
    bool have = false;
    for (std::size_t i : order_) {
      if (have && (lc[i] + log_ub < best || (lc[i] + log_ub == best && i > best_i))) continue;
      const double j = lc[i] + log_or_minus_inf(in.sensing_one(i));
      if (!have || j > best || (j == best && i < best_i)) best = j, best_i = i, have = true;
    }
    return best_i;
  }

 private:
  static double log_or_minus_inf(double x) { return x > 0 ? std::log(x) : -std::numeric_limits<double>::infinity(); }
  std::vector<double> score_;
  std::vector<std::size_t> order_;
};

// E[lambda] = 1: the sensing part of eq. 14 alone.
class SensingOnly final : public Planner {
 public:
  std::size_t choose(const PlanInput& in) override { return first_argmax(in.sensing()); }
};

// The communication part alone: maximise the probability of being connected.
class CommOnly final : public Planner {
 public:
  std::size_t choose(const PlanInput& in) override { return first_argmax(in.log_connect()); }
};

// Uniformly random candidate, from the (seed, planner, robot, step) stream.
class RandomWalk final : public Planner {
 public:
  std::size_t choose(const PlanInput& in) override {
    Rng rng(in.seed, Purpose::planner, in.robot, in.step);
    return static_cast<std::size_t>(rng.below(in.candidates->size()));
  }
};

// Boustrophedon sweep: robot i sweeps the i-th of n vertical strips of the
// workspace in lanes `spacing` apart, then sweeps back, moving each step to the
// candidate nearest its current waypoint.
class Lawnmower final : public Planner {
 public:
  Lawnmower(const Scenario& s, const Grid& g, std::uint32_t robot) {
    const double W = g.nx() * g.cell_m(), H = g.ny() * g.cell_m();
    const double spacing = s.planner.lane_spacing_m > 0 ? s.planner.lane_spacing_m : 1.5 * s.sensing.range_m;
    const double n = static_cast<double>(s.robots.size());
    const double x0 = W * robot / n, x1 = W * (robot + 1) / n;
    const double margin = std::min(s.sensing.range_m * 0.5, H / 2);
    bool up = true;
    for (double x = x0 + std::min(spacing / 2, (x1 - x0) / 2); x < x1; x += spacing) {
      const double xs = std::min(x, W - g.cell_m() / 2);
      waypoints_.push_back({xs, up ? margin : H - margin});
      waypoints_.push_back({xs, up ? H - margin : margin});
      up = !up;
    }
    if (waypoints_.empty()) waypoints_.push_back({(x0 + x1) / 2, H / 2});
  }
  std::size_t choose(const PlanInput& in) override {
    const Grid& g = *in.grid;
    auto dist = [&](Cell c) {
      const Point2 p = g.centre(c);
      return std::hypot(p[0] - waypoints_[next_][0], p[1] - waypoints_[next_][1]);
    };
    if (dist(in.current) <= g.cell_m()) advance();
    const auto& cand = *in.candidates;
    std::size_t best = 0;
    for (std::size_t i = 1; i < cand.size(); ++i)
      if (dist(cand[i]) < dist(cand[best])) best = i;
    return best;
  }

 private:
  void advance() {
    if (waypoints_.size() < 2) return;
    if (forward_ ? next_ + 1 >= waypoints_.size() : next_ == 0) forward_ = !forward_;
    next_ = forward_ ? next_ + 1 : next_ - 1;
  }
  std::vector<Point2> waypoints_;
  std::size_t next_ = 0;
  bool forward_ = true;
};

struct Registry {
  std::mutex mutex;
  std::map<std::string, PlannerFactory> factories;
  Registry() {
    factories["comm_aware"] = [](const Scenario&, const Grid&, std::uint32_t) { return std::make_unique<CommAware>(); };
    factories["sensing_only"] = [](const Scenario&, const Grid&, std::uint32_t) {
      return std::make_unique<SensingOnly>();
    };
    factories["comm_only"] = [](const Scenario&, const Grid&, std::uint32_t) { return std::make_unique<CommOnly>(); };
    factories["random"] = [](const Scenario&, const Grid&, std::uint32_t) { return std::make_unique<RandomWalk>(); };
    factories["lawnmower"] = [](const Scenario& s, const Grid& g, std::uint32_t r) {
      return std::make_unique<Lawnmower>(s, g, r);
    };
    factories["horizon"] = [](const Scenario& s, const Grid& g, std::uint32_t r) {
      return std::make_unique<HorizonPlanner>(s, g, r);
    };
  }
};

Registry& registry() {
  static Registry r;
  return r;
}

}  // namespace

std::vector<std::string> known_strategies() {
  auto& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  std::vector<std::string> names;
  for (const auto& kv : r.factories) names.push_back(kv.first);
  return names;
}

void register_planner(const std::string& name, PlannerFactory factory) {
  auto& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  r.factories[name] = std::move(factory);
}

std::unique_ptr<Planner> make_planner(const std::string& name, const Scenario& s, const Grid& g,
                                      std::uint32_t robot) {
  auto& r = registry();
  PlannerFactory f;
  {
    std::lock_guard<std::mutex> lock(r.mutex);
    auto it = r.factories.find(name);
    if (it != r.factories.end()) f = it->second;
  }
  if (!f) {
    std::string list;
    for (const auto& k : known_strategies()) list += (list.empty() ? "" : ", ") + k;
    throw std::invalid_argument("unknown planner strategy '" + name + "' (known: " + list + ")");
  }
  return f(s, g, robot);
}

}  // namespace cas
