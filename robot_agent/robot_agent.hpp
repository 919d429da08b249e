// A robot's logic (no middleware): sequential detection over its own map
// (eqs. 3-8), channel assessment from the survey and its link reports
// (Sec. IV-A), and motion planning (eqs. 13-15). Driven by plain messages, so
// the same object runs inside cas_sim and behind a DDS node.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cas/config.hpp"
#include "cas/detection.hpp"
#include "cas/grid.hpp"
#include "cas/messages.hpp"
#include "cas/planner.hpp"
#include "cas/predictor.hpp"
#include "cas/sensing_gain.hpp"
#include "cas/validate.hpp"

namespace cas {

// Both parts of eq. 14 over a window of cells around a robot (Fig. 3).
struct ObjectiveDump {
  std::uint32_t robot = 0, step = 0;
  Cell current = 0;
  std::vector<Cell> cells;
  std::vector<double> comm;     // E[lambda] (eq. 13)
  std::vector<double> sensing;  // backlog + gain (bracket of eq. 14)
};

class RobotAgent {
 public:
  RobotAgent(const Scenario& s, std::uint32_t id);
  // With a planner of the caller's (null: the scenario's planner.strategy).
  RobotAgent(const Scenario& s, std::uint32_t id, std::unique_ptr<Planner> planner);
  RobotAgent(const RobotAgent&) = delete;
  RobotAgent& operator=(const RobotAgent&) = delete;

  std::uint32_t id() const { return id_; }
  Cell position() const { return position_; }

  // The a-priori survey; required before the first planning decision. A
  // survey that fails cas::validate (a non-finite power, a cell outside the
  // grid, sizes that differ) is dropped and counted: returns false, never
  // throws, and the robot keeps waiting for a valid one.
  bool on_survey(const ChannelSurvey& survey);
  bool has_survey() const { return has_survey_; }
  // A link report of any robot (the own one always matters; others only when
  // measurements are shared). Reports are buffered and applied, in robot-id
  // order, at the start of the next act(). One that fails cas::validate is
  // dropped and counted (returns false).
  bool on_link_report(const LinkReport& r);
  // Messages dropped by on_survey and on_link_report.
  std::uint64_t rejected_messages() const { return rejected_; }
  // The last rejection's reason (empty if none), for the node's log.
  const std::string& last_rejection() const { return last_rejection_; }
  // Whether the reports of `step` from all `robots` are in (own included).
  bool has_reports(std::uint32_t step, const std::vector<std::uint32_t>& robots) const;

  // Step `step`: apply the reports of step - 1, plan and move (from step 2 on),
  // sense from the new cell, and return the decision map to transmit.
  DecisionMap act(std::uint32_t step);

  // Both parts of the objective over every cell within `radius_m` of the
  // robot, as the planner would see them for the next move (after act(step)
  // and the reports of that step).
  ObjectiveDump objective_window(double radius_m);

  // Checkpoints (the nodes' --checkpoint-dir). A robot's state is a pure
  // function of the scenario, the survey and the link reports it was given,
  // so a checkpoint holds only those reports and the last step: replay()
  // rebuilds the whole state (map, position, predictor, estimator, planner)
  // bit for bit by acting every step again (about a step's time per step).
  std::uint32_t last_step() const { return last_step_; }
  // The reports applied so far, in the order applied, then those held for
  // steps up to last_step() (own, and the others' when shared).
  std::vector<LinkReport> journal() const;
  // On a fresh agent that has its survey: acts steps 1..`steps`, given the
  // reports of `journal`; returns the maps of the last two steps (oldest
  // first; one if `steps` is 1, none if 0). Throws std::invalid_argument if
  // the journal lacks a report the steps need.
  std::vector<DecisionMap> replay(std::uint32_t steps, const std::vector<LinkReport>& journal);

  // State, for tests and tools.
  const std::vector<double>& information_sums() const { return S_; }
  const std::vector<double>& log_likelihood_ratios() const { return llr_; }
  std::uint32_t last_kept_step() const { return kept_step_; }
  ChannelPredictor& predictor() { return predictor_; }

 private:
  bool reject(const InvalidMessage& e);  // counts it; returns false
  void apply_reports(std::uint32_t step);
  void plan(std::uint32_t step);
  void sense(std::uint32_t step);
  // backlog + area * gain (sensing_gain.hpp); `candidate`: c is one of this
  // plan's candidates (the gain's terms were prepared for them).
  double sensing_bracket(Cell c, bool candidate);
  const std::vector<double>& sensing_objective(const std::vector<Cell>& cells, bool candidates);
  const std::vector<double>& log_connect(const std::vector<Cell>& cells);

  Scenario scenario_;
  std::uint32_t id_;
  Grid grid_;
  SensingModel sensing_;
  std::shared_ptr<const InformationTable> table_;
  const InformationTable& info_;
  double t_;
  double power_threshold_db_;
  std::vector<std::uint8_t> targets_;
  std::vector<Offset> moves_;
  ChannelPredictor predictor_;
  std::unique_ptr<Planner> planner_;
  SensingGain gain_;  // the local gain of eq. 14, its terms kept per cell

  Cell position_;
  bool has_survey_ = false;
  std::vector<double> llr_, S_, I_;  // per cell: LLR sum, information sum, I(S)
  MessageBounds bounds_;
  std::uint64_t rejected_ = 0;
  std::string last_rejection_;
  std::vector<Cell> visited_;        // sorted cells with S > 0
  std::vector<Cell> fresh_;          // scratch of sense(): the cells it senses first
  double info_total_ = 0.0;          // area * sum I(S) now
  double info_at_kept_ = 0.0;        // ... at the last kept message (C_k)
  std::uint32_t kept_step_ = 0;      // kappa
  std::uint32_t last_step_ = 0;
  std::uint32_t applied_through_ = 0;  // reports applied up to this step
  std::vector<Cell> pending_poses_;  // poses since the last kept message
  std::map<std::pair<std::uint32_t, std::uint32_t>, LinkReport> reports_;  // (step, robot)
  std::vector<LinkReport> applied_;  // every report applied, in order (the journal)

  // Scratch.
  std::vector<Cell> candidates_;
  std::vector<double> sensing_buf_, connect_buf_;
  std::uint64_t connect_generation_ = ~std::uint64_t{0};  // what connect_buf_ was computed for
  Cell connect_anchor_ = 0;
  std::vector<Cell> connect_cells_;
  std::vector<Point2> query_buf_;
  std::vector<Prediction> pred_buf_;
};

// A journal as a checkpoint payload, and back (throws cas::CheckpointError
// naming `where` if the payload is malformed).
std::string encode_journal(const std::vector<LinkReport>& journal);
std::vector<LinkReport> decode_journal(std::string_view payload, const std::string& where);

}  // namespace cas
