#include "robot_agent.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "cas/checkpoint.hpp"
#include "cas/rng.hpp"
#include "cas/world.hpp"

namespace cas {
namespace {
std::optional<ChannelParams> known_params(const Scenario& s) {
  if (s.assessment.estimate_parameters) return std::nullopt;
  return ChannelParams::from(s.channel);
}
}  // namespace

RobotAgent::RobotAgent(const Scenario& s, std::uint32_t id) : RobotAgent(s, id, nullptr) {}

RobotAgent::RobotAgent(const Scenario& s, std::uint32_t id, std::unique_ptr<Planner> planner)
    : scenario_(s),
      id_(id),
      grid_(s.workspace),
      sensing_(s.sensing, grid_),
      table_(InformationTable::shared(decision_threshold(s.prior))),
      info_(*table_),
      t_(decision_threshold(s.prior)),
      power_threshold_db_(LinkModel(s.channel).power_threshold_db()),
      targets_(make_targets(s, grid_)),
      moves_(grid_.disk(s.motion.d_max_m, /*inclusive=*/true)),
      predictor_(grid_, PathLoss{s.base_station.position_m, s.channel.min_distance_m}, s.assessment, known_params(s)),
      planner_(planner ? std::move(planner) : make_planner(s.planner.strategy, s, grid_, id)),
      gain_(sensing_, grid_, table_),
      llr_(grid_.size(), 0.0),
      S_(grid_.size(), 0.0),
      I_(grid_.size(), 0.0),
      bounds_(MessageBounds::of(s)) {
  if (id >= s.robots.size())
    throw std::invalid_argument("robot id " + std::to_string(id) + " out of range: the scenario has " +
                                std::to_string(s.robots.size()) + " robots (ids 0.." +
                                std::to_string(s.robots.size() - 1) + ")");
  position_ = start_cells(s, grid_)[id];
}

bool RobotAgent::reject(const InvalidMessage& e) {
  ++rejected_;
  last_rejection_ = e.what();
  return false;
}

bool RobotAgent::on_survey(const ChannelSurvey& survey) {
  if (has_survey_) return true;  // the survey is latched: a repeat
  try {
    validate(survey, bounds_);
  } catch (const InvalidMessage& e) {
    return reject(e);
  }
  for (std::size_t i = 0; i < survey.cells.size(); ++i) {
    predictor_.add_sample(survey.cells[i], survey.power_db[i]);
    planner_->observe({ChannelObservation::kSurvey, 0, survey.cells[i], survey.power_db[i]});
  }
  has_survey_ = true;
  return true;
}

bool RobotAgent::on_link_report(const LinkReport& r) {
  try {
    validate(r, bounds_);
  } catch (const InvalidMessage& e) {
    return reject(e);
  }
  if (r.robot != id_ && !scenario_.assessment.share_measurements) return true;
  if (r.step <= applied_through_) return true;  // a repeat of an applied step
  reports_[{r.step, r.robot}] = r;
  return true;
}

bool RobotAgent::has_reports(std::uint32_t step, const std::vector<std::uint32_t>& robots) const {
  if (step <= applied_through_) return true;
  if (!reports_.count({step, id_})) return false;
  if (!scenario_.assessment.share_measurements) return true;
  for (auto r : robots)
    if (!reports_.count({step, r})) return false;
  return true;
}

void RobotAgent::apply_reports(std::uint32_t step) {
  if (step <= applied_through_) return;
  if (!reports_.count({step, id_}))
    throw std::logic_error("robot " + std::to_string(id_) + ": no link report for step " + std::to_string(step));
  // std::map order: by step, then robot id, so samples enter in a fixed order.
  for (auto it = reports_.begin(); it != reports_.end() && it->first.first <= step;) {
    const LinkReport& r = it->second;
    if (r.step == step) {
      if (r.robot == id_ && r.kept) {
        kept_step_ = step;
        info_at_kept_ = info_total_;
        pending_poses_.clear();
      }
      predictor_.add_sample(r.cell, r.power_db);
      planner_->observe({r.robot, r.step, r.cell, r.power_db});
      applied_.push_back(r);
    }
    it = reports_.erase(it);
  }
  applied_through_ = step;
}

DecisionMap RobotAgent::act(std::uint32_t step) {
  if (step != last_step_ + 1)
    throw std::logic_error("robot " + std::to_string(id_) + ": step " + std::to_string(step) + " after step " +
                           std::to_string(last_step_));
  if (step > 1) {
    apply_reports(step - 1);
    plan(step);
  }
  sense(step);
  last_step_ = step;
  pending_poses_.push_back(position_);

  DecisionMap m;
  m.robot = id_;
  m.step = step;
  m.poses = pending_poses_;
  m.bits.assign((visited_.size() + 7) / 8, 0);
  for (std::size_t j = 0; j < visited_.size(); ++j) {
    const Cell c = visited_[j];
    if (m.cells.empty() || m.cells.back().start + m.cells.back().length != c)
      m.cells.push_back({c, 1});
    else
      ++m.cells.back().length;
    if (llr_[c] > t_) m.bits[j >> 3] |= static_cast<std::uint8_t>(1u << (j & 7));
  }
  return m;
}

void RobotAgent::sense(std::uint32_t step) {
  // Eq. 1 and 3: y = A target + v, log L = (2 A y - A^2) / (2 sigma^2); the
  // information S grows by A^2 / sigma^2 (eq. 6-7).
  Rng rng(scenario_.seed, Purpose::sensing, id_, step);
  const double A = sensing_.A(), area = grid_.cell_area_m2();
  std::vector<Cell>& fresh = fresh_;
  fresh.clear();
  sensing_.for_each(grid_, position_, [&](Cell c, const DiskCell& d) {
    const double y = A * targets_[c] + d.noise_std * rng.normal();
    llr_[c] += (A * y - 0.5 * A * A) / (d.noise_std * d.noise_std);
    if (S_[c] == 0.0) fresh.push_back(c);
    S_[c] += d.weight;
    const double i_new = info_(S_[c]);
    info_total_ += area * (i_new - I_[c]);
    I_[c] = i_new;
  });
  if (!fresh.empty()) {
    // Merged in place from the back (no cell is in both): only the cells
    // after the first fresh one move.
    std::sort(fresh.begin(), fresh.end());
    std::size_t i = visited_.size(), k = fresh.size(), out = i + k;
    visited_.resize(out);
    while (k > 0) visited_[--out] = i > 0 && visited_[i - 1] > fresh[k - 1] ? visited_[--i] : fresh[--k];
  }
}

double RobotAgent::sensing_bracket(Cell c, bool candidate) {
  // backlog + gain(c): the bracket of eq. 14, with the integral over W as a
  // sum over cells times the cell area. Only the disk around c changes.
  const double gain = candidate ? gain_.prepared(c, S_, I_) : gain_.cached(c, S_, I_);
  return (info_total_ - info_at_kept_) + grid_.cell_area_m2() * gain;
}

const std::vector<double>& RobotAgent::sensing_objective(const std::vector<Cell>& cells, bool candidates) {
  sensing_buf_.resize(cells.size());
  for (std::size_t i = 0; i < cells.size(); ++i) sensing_buf_[i] = sensing_bracket(cells[i], candidates);
  return sensing_buf_;
}

const std::vector<double>& RobotAgent::log_connect(const std::vector<Cell>& cells) {
  if (predictor_.size() == 0)
    throw std::logic_error("robot " + std::to_string(id_) + ": no channel samples (survey missing?)");
  // A robot that stays put with no new sample asks the same question again:
  // predictions are a pure function of (samples, anchor, queries).
  if (connect_generation_ == predictor_.generation() && connect_anchor_ == position_ && connect_cells_ == cells)
    return connect_buf_;
  query_buf_.resize(cells.size());
  for (std::size_t i = 0; i < cells.size(); ++i) query_buf_[i] = grid_.centre(cells[i]);
  predictor_.predict(grid_.centre(position_), query_buf_, pred_buf_);
  connect_buf_.resize(cells.size());
  for (std::size_t i = 0; i < cells.size(); ++i)
    connect_buf_[i] = log_q((power_threshold_db_ - pred_buf_[i].mean_db) / pred_buf_[i].std_db);  // eq. 13
  connect_generation_ = predictor_.generation();
  connect_anchor_ = position_;
  connect_cells_ = cells;
  return connect_buf_;
}

void RobotAgent::plan(std::uint32_t step) {
  candidates_.clear();
  const int px = grid_.ix(position_), py = grid_.iy(position_);
  for (const auto& o : moves_)
    if (grid_.contains(px + o.dx, py + o.dy)) candidates_.push_back(grid_.index(px + o.dx, py + o.dy));
  PlanInput in;
  in.grid = &grid_;
  in.current = position_;
  in.candidates = &candidates_;
  in.robot = id_;
  in.step = step;
  in.seed = scenario_.seed;
  // Every term the candidates' gains need, brought up to date once.
  gain_.prepare(position_, moves_, S_, I_);
  in.sensing = [this]() -> const std::vector<double>& { return sensing_objective(candidates_, true); };
  in.log_connect = [this]() -> const std::vector<double>& { return log_connect(candidates_); };
  in.sensing_one = [this](std::size_t i) { return sensing_bracket(candidates_[i], true); };
  // gain <= w * max dI/dS per disk cell (mean value theorem), plus a margin
  // for rounding; the backlog is exact.
  in.sensing_upper_bound = (info_total_ - info_at_kept_) * (1 + 1e-12) +
                           grid_.cell_area_m2() * info_.max_slope() * gain_.weight_sum() * (1 + 1e-9) + 1e-12;
  in.information = &S_;
  in.undelivered_poses = &pending_poses_;
  in.steps_total = static_cast<std::uint32_t>(scenario_.steps);
  in.log_connect_at = [this](const std::vector<Cell>& cells, std::vector<double>& out) {
    std::vector<Point2> q(cells.size());
    for (std::size_t i = 0; i < cells.size(); ++i) q[i] = grid_.centre(cells[i]);
    std::vector<Prediction> p;
    predictor_.predict(grid_.centre(position_), q, p);
    out.resize(cells.size());
    for (std::size_t i = 0; i < cells.size(); ++i)
      out[i] = log_q((power_threshold_db_ - p[i].mean_db) / p[i].std_db);  // eq. 13
  };
  in.predictions = [this](std::vector<double>& mean_db, std::vector<double>& std_db) {
    log_connect(candidates_);  // pred_buf_ holds the predictions for connect_cells_ == candidates_
    mean_db.resize(pred_buf_.size());
    std_db.resize(pred_buf_.size());
    for (std::size_t i = 0; i < pred_buf_.size(); ++i) mean_db[i] = pred_buf_[i].mean_db, std_db[i] = pred_buf_[i].std_db;
  };
  in.backlog = info_total_ - info_at_kept_;
  const std::size_t k = planner_->choose(in);
  if (k >= candidates_.size()) throw std::logic_error("planner chose a candidate out of range");
  position_ = candidates_[k];
}

std::vector<LinkReport> RobotAgent::journal() const {
  std::vector<LinkReport> out = applied_;
  for (const auto& [key, r] : reports_)
    if (key.first <= last_step_) out.push_back(r);
  return out;
}

std::vector<DecisionMap> RobotAgent::replay(std::uint32_t steps, const std::vector<LinkReport>& journal) {
  if (last_step_ != 0 || !has_survey_)
    throw std::logic_error("robot " + std::to_string(id_) + ": replay needs a fresh agent with its survey");
  for (const auto& r : journal)
    if (r.step <= steps && !on_link_report(r))
      throw std::invalid_argument("robot " + std::to_string(id_) + ": a journal report is invalid: " + last_rejection_);
  std::vector<DecisionMap> last;
  for (std::uint32_t k = 1; k <= steps; ++k) {
    if (k > 1 && !reports_.count({k - 1, id_}))
      throw std::invalid_argument("robot " + std::to_string(id_) + ": the journal has no link report of step " +
                                  std::to_string(k - 1));
    last.push_back(act(k));
    if (last.size() > 2) last.erase(last.begin());
  }
  return last;
}

namespace {
// One report: robot, step, cell (u32), power (the double's bits), kept (u8).
constexpr std::size_t kReportBytes = 4 + 4 + 4 + 8 + 1;
}  // namespace

std::string encode_journal(const std::vector<LinkReport>& journal) {
  ByteWriter w;
  w.put<std::uint64_t>(journal.size());
  for (const auto& r : journal) {
    w.put(r.robot);
    w.put(r.step);
    w.put(r.cell);
    w.put(r.power_db);
    w.put<std::uint8_t>(r.kept ? 1 : 0);
  }
  return w.take();
}

std::vector<LinkReport> decode_journal(std::string_view payload, const std::string& where) {
  ByteReader rd(payload, where);
  const auto n = rd.get<std::uint64_t>();
  if (n > payload.size() / kReportBytes) rd.fail("the journal claims more reports than it holds");
  std::vector<LinkReport> out(static_cast<std::size_t>(n));
  for (auto& r : out) {
    r.robot = rd.get<std::uint32_t>();
    r.step = rd.get<std::uint32_t>();
    r.cell = rd.get<std::uint32_t>();
    r.power_db = rd.get<double>();
    const auto kept = rd.get<std::uint8_t>();
    if (kept > 1) rd.fail("a report whose kept flag is " + std::to_string(kept));
    r.kept = kept == 1;
  }
  if (!rd.done()) rd.fail("bytes after the journal");
  return out;
}

ObjectiveDump RobotAgent::objective_window(double radius_m) {
  if (last_step_ > 0 && has_reports(last_step_, {})) apply_reports(last_step_);
  ObjectiveDump d;
  d.robot = id_;
  d.step = last_step_;
  d.current = position_;
  const int px = grid_.ix(position_), py = grid_.iy(position_);
  for (const auto& o : grid_.disk(radius_m, true))
    if (grid_.contains(px + o.dx, py + o.dy)) d.cells.push_back(grid_.index(px + o.dx, py + o.dy));
  d.sensing = sensing_objective(d.cells, false);
  const auto& lc = log_connect(d.cells);
  for (double v : lc) d.comm.push_back(std::exp(v));
  return d;
}

}  // namespace cas
