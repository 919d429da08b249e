#include "base_station.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <utility>

#include "cas/channel.hpp"
#include "cas/checkpoint.hpp"
#include "cas/error_probability.hpp"
#include "cas/fusion.hpp"
#include "cas/world.hpp"
#include "cas/validate.hpp"

namespace cas {
namespace {
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
}

BaseStation::BaseStation(const Scenario& s)
    : scenario_(s),
      grid_(s.workspace),
      sensing_(s.sensing, grid_),
      t_(decision_threshold(s.prior)),
      prior_(s.prior),
      log_bound_prior_(log_error_bound(s.prior, 0.0)),
      noise_var_(LinkModel(s.channel).noise_variance()),
      truth_(make_targets(s, grid_)),
      decision_(grid_.size(), 0.0 > t_ ? 1 : 0),
      robots_(s.robots.size()),
      records_(s.robots.size()),
      outcome_(s.robots.size()),
      delivered_(s.robots.size()),
      bound_q_(grid_.size()),
      perr_q_(grid_.size()),
      perr_hw_q_(grid_.size(), 0),
      snr_dependent_(grid_.size(), 0),
      robot_snr_(s.robots.size(), 0.0),
      snr_min_(std::pow(10.0, s.channel.snr_threshold_db / 10.0)),
      changed_stamp_(grid_.size(), 0),
      touched_stamp_(grid_.size(), 0),
      snr_stamp_(grid_.size(), 0),
      scratch_stamp_(grid_.size(), 0),
      bounds_(MessageBounds::of(s)) {
  for (auto& r : robots_) r.slot.assign(grid_.size(), -1);
  // No map yet: L_b = 1 everywhere, the bound is pi0^1/2 (1 - pi0)^1/2.
  const auto q0 = static_cast<std::int64_t>(std::llround(std::exp(log_error_bound(prior_, 0.0)) * kFixedScale));
  std::fill(bound_q_.begin(), bound_q_.end(), q0);
  bound_sum_q_ = q0 * static_cast<std::int64_t>(grid_.size());
  const double p0 = fused_error_probability({}, prior_, t_, snr_min_).p;
  const auto e0 = static_cast<std::int64_t>(std::llround(p0 * kFixedScale));
  std::fill(perr_q_.begin(), perr_q_.end(), e0);
  perr_sum_q_ = e0 * static_cast<std::int64_t>(grid_.size());
  for (Cell c = 0; c < grid_.size(); ++c) mismatches_ += decision_[c] != truth_[c];
}

void BaseStation::on_outcome(const LinkReport& r) {
  validate(r, bounds_);
  accept_outcome(r);
}

void BaseStation::on_delivered(const DeliveredMap& m) {
  validate(m, bounds_);
  accept_delivered(m);
}

void BaseStation::on_transmission(Transmission t) {
  validate(t, bounds_);
  accept_outcome(t.report);
  if (t.delivered) accept_delivered(std::move(*t.delivered));
}

void BaseStation::accept_outcome(const LinkReport& r) {
  if (r.step < open_step_) {  // for a step closed without it: late, not malformed
    ++(seen_at(r.robot, r.step) ? duplicates_ : late_);
    return;
  }
  if (r.step != open_step_)
    throw InvalidMessage("outcome of robot " + std::to_string(r.robot) + " for step " + std::to_string(r.step) +
                         " while step " + std::to_string(open_step_) + " is open");
  outcome_[r.robot] = r;
}

void BaseStation::accept_delivered(DeliveredMap m) {
  if (m.step < open_step_) {
    ++(seen_at(m.robot, m.step) ? duplicates_ : late_);
    return;
  }
  if (m.step != open_step_)
    throw InvalidMessage("map of robot " + std::to_string(m.robot) + " for step " + std::to_string(m.step) +
                         " while step " + std::to_string(open_step_) + " is open");
  delivered_[m.robot] = std::move(m);
}

bool BaseStation::ready_to_close(const std::vector<std::uint32_t>& live) const {
  for (auto i : live) {
    if (i >= robots_.size() || !outcome_[i]) return false;
    if (outcome_[i]->kept && !delivered_[i]) return false;
  }
  return true;
}

std::vector<std::uint32_t> BaseStation::reported() const {
  std::vector<std::uint32_t> out;
  for (std::uint32_t i = 0; i < outcome_.size(); ++i)
    if (outcome_[i]) out.push_back(i);
  return out;
}

// The map must cover exactly the cells its poses sensed, and its poses must be
// every step since the robot's last kept map.
bool BaseStation::consistent(std::uint32_t i, const DeliveredMap& m, std::vector<Cell>& expected) {
  const Robot& r = robots_[i];
  const auto& out = outcome_[i];
  if (!out || !out->kept || out->cell != m.poses.back()) return false;
  // The emulator derives both from one power: h = 10^(P/20), bit for bit.
  if (m.amplitude != LinkModel::amplitude(out->power_db)) return false;
  if (m.poses.size() != m.step - records_[i].kept_step) return false;
  std::vector<Cell> fresh;
  for (Cell p : m.poses)
    sensing_.for_each(grid_, p, [&](Cell c, const DiskCell&) {
      if (r.slot[c] < 0 && scratch_stamp_[c] != stamp_) {
        scratch_stamp_[c] = stamp_;
        fresh.push_back(c);
      }
    });
  for (Cell c : fresh) scratch_stamp_[c] = 0;
  std::sort(fresh.begin(), fresh.end());
  expected.clear();
  expected.reserve(r.visited.size() + fresh.size());
  std::merge(r.visited.begin(), r.visited.end(), fresh.begin(), fresh.end(), std::back_inserter(expected));
  std::size_t j = 0;
  for (const auto& run : m.cells)
    for (Cell c = run.start; c < run.start + run.length; ++c, ++j)
      if (j >= expected.size() || expected[j] != c) return false;
  return j == expected.size();
}

void BaseStation::fuse(std::uint32_t i, const DeliveredMap& m, std::vector<Cell>& expected) {
  Robot& r = robots_[i];
  std::vector<Cell> changed;
  for (Cell p : m.poses)
    sensing_.for_each(grid_, p, [&](Cell c, const DiskCell& d) {
      if (r.slot[c] < 0) {
        r.slot[c] = static_cast<std::int32_t>(r.cell.size());
        r.cell.push_back(c);
        r.S.push_back(0.0);
        r.log_b.push_back(0.0);
        r.log_l.push_back(0.0);
        r.logs.push_back({});
        r.sat.push_back({});
        r.bounds.push_back({});
        r.bounds_valid.push_back(0);
      }
      r.S[r.slot[c]] += d.weight;
      if (scratch_stamp_[c] != stamp_) {
        scratch_stamp_[c] = stamp_;
        changed.push_back(c);
      }
    });
  for (Cell c : changed) {
    scratch_stamp_[c] = 0;
    const auto s = static_cast<std::size_t>(r.slot[c]);
    r.logs[s] = detection_logs(r.S[s], t_);
    r.sat[s] = saturation(r.logs[s]);
    r.bounds_valid[s] = 0;
    r.log_b[s] = log_bhattacharyya(r.logs[s]);
  }
  for (Cell c : changed) mark(changed_stamp_, changed_list_, c);
  r.visited.swap(expected);
  // Eq. 9 for every cell of the map, a = 2 h z / sigma_th^2.
  const double scale = 2.0 * m.amplitude / noise_var_;
  const double snr = m.amplitude * m.amplitude / noise_var_;
  // A noiseless link's SNR enters no cell's error probability (only that it
  // is noiseless, error_probability.hpp): from one noiseless link to the
  // next the robot's SNR-dependent cells keep their values.
  const bool soft_link = robot_snr_[i] < kNoiselessSnr || snr < kNoiselessSnr;
  robot_snr_[i] = snr;
  // A cell is touched (its fused decision recomputed) where its term changed,
  // and where its error probability depends on this link's SNR (marked in
  // snr_stamp_). Elsewhere the fused sum is the same sum of the same doubles
  // as before: where both log-sum-exps of eq. 9 saturate, its value does not
  // depend on a.
  std::size_t j = 0;
  for (const auto& run : m.cells)
    for (Cell c = run.start; c < run.start + run.length; ++c, ++j) {
      const auto s = static_cast<std::size_t>(r.slot[c]);
      const double v = log_lr_received(r.logs[s], r.sat[s], scale * static_cast<double>(m.soft[j]));
      const bool snr_changes = soft_link && snr_dependent_[c];
      if (snr_changes) snr_stamp_[c] = stamp_;
      if (!same_bits(v, r.log_l[s]) || snr_changes) mark(touched_stamp_, touched_list_, c);
      r.log_l[s] = v;
    }
  records_[i].kept_step = m.step;
}

StepStatus BaseStation::close_step() {
  const std::uint32_t k = open_step_;
  ++stamp_;
  changed_list_.clear();
  touched_list_.clear();
  rows_.clear();
  StepStatus st;
  st.step = k;
  std::vector<Cell> expected;
  for (std::uint32_t i = 0; i < robots_.size(); ++i) {
    RobotRecord& rec = records_[i];
    if (delivered_[i]) {
      if (consistent(i, *delivered_[i], expected))
        fuse(i, *delivered_[i], expected);
      else
        ++rejected_;
    }
    if (outcome_[i]) {
      const LinkReport& o = *outcome_[i];
      const Point2 p = grid_.centre(o.cell);
      rows_.push_back({k, i, p[0], p[1], o.kept, o.power_db});
      ++rec.outcomes;
      if (rec.first_connected_step) {
        ++rec.steps_after_first;
        rec.connected_after_first += o.kept;
      } else if (o.kept) {
        rec.first_connected_step = k;
      }
      rec.connected += o.kept;
      st.robots_connected += o.kept;
    } else if (!rec.lost_at_step) {
      rec.lost_at_step = k;
    }
    outcome_[i].reset();
    delivered_[i].reset();
  }
  // Fused decision where any map changed (robot-id order: reproducible sums).
  for (Cell c : touched_list_) {
    const std::uint8_t d = fused_log_lr(c) > t_ ? 1 : 0;
    mismatches_ += (d != truth_[c]) - (decision_[c] != truth_[c]);
    decision_[c] = d;
  }
  // Bound where any robot's S changed.
  for (Cell c : changed_list_) {
    double sum_log_b = 0.0;
    for (const auto& r : robots_)
      if (r.slot[c] >= 0) sum_log_b += r.log_b[static_cast<std::size_t>(r.slot[c])];
    // log_error_bound(prior_, sum_log_b), its prior's part computed once.
    const auto q = static_cast<std::int64_t>(std::llround(std::exp(log_bound_prior_ + sum_log_b) * kFixedScale));
    bound_sum_q_ += q - bound_q_[c];
    bound_q_[c] = q;
  }
  // Exact error probability where any robot's S changed, and where a map was
  // delivered to a cell whose value depends on the links' SNR.
  for (Cell c : changed_list_) update_error_probability(c);
  for (Cell c : touched_list_)
    if (snr_stamp_[c] == stamp_ && changed_stamp_[c] != stamp_) update_error_probability(c);
  const double n = static_cast<double>(grid_.size());
  st.error_probability = static_cast<double>(perr_sum_q_) / kFixedScale / n;
  st.error_probability_halfwidth = static_cast<double>(perr_hw_sum_q_) / kFixedScale / n;
  st.error_bound = static_cast<double>(bound_sum_q_) / kFixedScale / n;
  st.empirical_error = static_cast<double>(mismatches_) / n;
  st.lost_robots = lost_robots();
  sum_bound_ += st.error_bound;
  sum_empirical_ += st.empirical_error;
  ++steps_closed_;
  ++open_step_;
  return st;
}

void BaseStation::update_error_probability(Cell c) {
  auto bounds = [&](Robot& r, std::size_t s) -> const TermBounds& {
    if (!r.bounds_valid[s]) r.bounds[s] = term_bounds(r.logs[s], snr_min_), r.bounds_valid[s] = 1;
    return r.bounds[s];
  };
  std::size_t maps = 0, only = 0;
  for (std::size_t i = 0; i < robots_.size(); ++i)
    if (robots_[i].slot[c] >= 0) ++maps, only = i;
  CellErrorProbability e;
  // Most cells: one robot's map, whose decision no SNR can change (what
  // prepared_error_probability returns for it, without gathering terms).
  bool done = false;
  if (maps == 1) {
    Robot& r = robots_[only];
    done = single_map_error_probability(bounds(r, static_cast<std::size_t>(r.slot[c])), prior_, t_, e.p);
  }
  if (!done) {
    std::vector<PreparedTerm>& terms = ep_terms_;
    terms.clear();
    for (std::size_t i = 0; i < robots_.size(); ++i) {
      Robot& r = robots_[i];
      if (r.slot[c] < 0) continue;
      const auto s = static_cast<std::size_t>(r.slot[c]);
      terms.push_back({{r.logs[s], robot_snr_[i]}, bounds(r, s)});
    }
    // The memo for the cells whose last value depended on the links' SNR
    // (the soft ones, which recur); elsewhere its look-up would cost more
    // than the pattern sum it saves. The same doubles either way.
    e = snr_dependent_[c] ? ep_memo_(terms, prior_, t_) : prepared_error_probability(terms, prior_, t_);
  }
  snr_dependent_[c] = !e.snr_free;
  const auto q = static_cast<std::int64_t>(std::llround(e.p * kFixedScale));
  perr_sum_q_ += q - perr_q_[c];
  perr_q_[c] = q;
  // Rounded up: the average half-width must not understate the accuracy.
  const auto hw = static_cast<std::int64_t>(std::ceil(e.halfwidth * kFixedScale));
  perr_hw_sum_q_ += hw - perr_hw_q_[c];
  perr_hw_q_[c] = hw;
}

std::vector<double> BaseStation::error_probability_map() const {
  std::vector<double> out(grid_.size());
  for (Cell c = 0; c < grid_.size(); ++c) out[c] = static_cast<double>(perr_q_[c]) / kFixedScale;
  return out;
}

bool BaseStation::seen_at(std::uint32_t robot, std::uint32_t step) const {
  // Until a robot is lost every closed step had its outcome.
  const auto& lost = records_[robot].lost_at_step;
  return !lost || step < *lost;
}

namespace {
void put_optional(ByteWriter& w, const std::optional<std::uint32_t>& v) {
  w.put<std::uint8_t>(v ? 1 : 0);
  w.put<std::uint32_t>(v.value_or(0));
}
std::optional<std::uint32_t> get_optional(ByteReader& r) {
  const auto has = r.get<std::uint8_t>();
  const auto v = r.get<std::uint32_t>();
  if (has > 1) r.fail("a malformed optional value");
  return has ? std::optional<std::uint32_t>(v) : std::nullopt;
}
}  // namespace

std::string BaseStation::save_state() const {
  ByteWriter w;
  w.put<std::uint64_t>(grid_.size());
  w.put<std::uint64_t>(robots_.size());
  for (const Robot& r : robots_) {
    w.put_vector(r.cell);  // the slot table is its inverse
    w.put_vector(r.S);
    w.put_vector(r.log_l);
    w.put_vector(r.visited);
  }
  for (const RobotRecord& rec : records_) {
    w.put(rec.outcomes);
    w.put(rec.connected);
    put_optional(w, rec.first_connected_step);
    w.put(rec.connected_after_first);
    w.put(rec.steps_after_first);
    put_optional(w, rec.lost_at_step);
    w.put(rec.kept_step);
  }
  w.put_vector(decision_);
  w.put(open_step_);
  w.put_vector(bound_q_);
  w.put(bound_sum_q_);
  w.put_vector(perr_q_);
  w.put(perr_sum_q_);
  w.put_vector(perr_hw_q_);
  w.put(perr_hw_sum_q_);
  w.put_vector(snr_dependent_);
  w.put_vector(robot_snr_);
  w.put(mismatches_);
  w.put(rejected_);
  w.put(late_);
  w.put(duplicates_);
  w.put(sum_bound_);
  w.put(sum_empirical_);
  w.put(steps_closed_);
  return w.take();
}

void BaseStation::restore_state(std::string_view payload, const std::string& where) {
  ByteReader rd(payload, where);
  if (rd.get<std::uint64_t>() != grid_.size() || rd.get<std::uint64_t>() != robots_.size())
    rd.fail("its grid or team differs from this scenario's");
  auto sized = [&](std::size_t got, std::size_t want, const char* what) {
    if (got != want) rd.fail(std::string("the ") + what + " has the wrong size");
  };
  for (Robot& r : robots_) {
    r.cell = rd.get_vector<Cell>();
    r.S = rd.get_vector<double>();
    r.log_l = rd.get_vector<double>();
    r.visited = rd.get_vector<Cell>();
    sized(r.S.size(), r.cell.size(), "information sums");
    sized(r.log_l.size(), r.cell.size(), "likelihood ratios");
    r.slot.assign(grid_.size(), -1);
    for (std::size_t s = 0; s < r.cell.size(); ++s) {
      if (r.cell[s] >= grid_.size() || r.slot[r.cell[s]] >= 0) rd.fail("a robot's cells are out of the grid or repeated");
      r.slot[r.cell[s]] = static_cast<std::int32_t>(s);
    }
    // Recomputed exactly as fuse() computes them.
    r.logs.resize(r.S.size());
    r.sat.resize(r.S.size());
    r.log_b.resize(r.S.size());
    for (std::size_t s = 0; s < r.S.size(); ++s) {
      r.logs[s] = detection_logs(r.S[s], t_);
      r.sat[s] = saturation(r.logs[s]);
      r.log_b[s] = log_bhattacharyya(r.logs[s]);
    }
    // The error probability's per-cell term bounds: recomputed when needed.
    r.bounds.assign(r.S.size(), TermBounds{});
    r.bounds_valid.assign(r.S.size(), 0);
  }
  for (RobotRecord& rec : records_) {
    rec.outcomes = rd.get<std::uint32_t>();
    rec.connected = rd.get<std::uint32_t>();
    rec.first_connected_step = get_optional(rd);
    rec.connected_after_first = rd.get<std::uint32_t>();
    rec.steps_after_first = rd.get<std::uint32_t>();
    rec.lost_at_step = get_optional(rd);
    rec.kept_step = rd.get<std::uint32_t>();
  }
  decision_ = rd.get_vector<std::uint8_t>();
  open_step_ = rd.get<std::uint32_t>();
  bound_q_ = rd.get_vector<std::int64_t>();
  bound_sum_q_ = rd.get<std::int64_t>();
  perr_q_ = rd.get_vector<std::int64_t>();
  perr_sum_q_ = rd.get<std::int64_t>();
  perr_hw_q_ = rd.get_vector<std::int64_t>();
  perr_hw_sum_q_ = rd.get<std::int64_t>();
  snr_dependent_ = rd.get_vector<std::uint8_t>();
  robot_snr_ = rd.get_vector<double>();
  mismatches_ = rd.get<std::int64_t>();
  rejected_ = rd.get<std::uint64_t>();
  late_ = rd.get<std::uint64_t>();
  duplicates_ = rd.get<std::uint64_t>();
  sum_bound_ = rd.get<double>();
  sum_empirical_ = rd.get<double>();
  steps_closed_ = rd.get<std::uint32_t>();
  sized(decision_.size(), grid_.size(), "fused map");
  sized(bound_q_.size(), grid_.size(), "bound map");
  sized(perr_q_.size(), grid_.size(), "error probability map");
  sized(perr_hw_q_.size(), grid_.size(), "error probability half-widths");
  sized(snr_dependent_.size(), grid_.size(), "SNR marks");
  sized(robot_snr_.size(), robots_.size(), "link SNRs");
  if (!rd.done()) rd.fail("bytes after the base station's state");
  for (auto& o : outcome_) o.reset();
  for (auto& d : delivered_) d.reset();
  rows_.clear();
  // Stamps only need to differ from the next step's.
  std::fill(changed_stamp_.begin(), changed_stamp_.end(), 0);
  std::fill(touched_stamp_.begin(), touched_stamp_.end(), 0);
  std::fill(snr_stamp_.begin(), snr_stamp_.end(), 0);
  std::fill(scratch_stamp_.begin(), scratch_stamp_.end(), 0);
  stamp_ = 0;
}

void BaseStation::mark_lost(std::uint32_t robot) {
  if (robot < records_.size() && !records_[robot].lost_at_step) records_[robot].lost_at_step = open_step_;
}

std::vector<std::uint32_t> BaseStation::lost_robots() const {
  std::vector<std::uint32_t> out;
  for (std::uint32_t i = 0; i < records_.size(); ++i)
    if (records_[i].lost_at_step) out.push_back(i);
  return out;
}

double BaseStation::fused_log_lr(Cell c) const {
  double sum = 0.0;
  for (const auto& r : robots_)
    if (r.slot[c] >= 0) sum += r.log_l[static_cast<std::size_t>(r.slot[c])];
  return sum;
}

double BaseStation::information_sum(std::uint32_t robot, Cell c) const {
  const auto& r = robots_.at(robot);
  return r.slot[c] >= 0 ? r.S[static_cast<std::size_t>(r.slot[c])] : 0.0;
}

std::vector<double> BaseStation::error_bound_map() const {
  std::vector<double> out(grid_.size());
  for (Cell c = 0; c < grid_.size(); ++c) out[c] = static_cast<double>(bound_q_[c]) / kFixedScale;
  return out;
}

}  // namespace cas
