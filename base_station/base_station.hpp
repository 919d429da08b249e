// The base station's logic (no middleware): keeps each robot's last kept map,
// fuses them by the likelihood ratio of eq. 9 in the log domain, and scores
// the fused map each step (the s = 1/2 bound of eqs. 10-11 and the empirical
// error against the ground truth).
//
// pi_d and pi_f of each robot's last kept map are those of the robot's
// information sums S at that time. The base station rebuilds S exactly: every
// map carries the poses the robot sensed from since its last kept map, and the
// sensing model is shared, so S here is the same sum of the same doubles in the
// same order as in the robot.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cas/config.hpp"
#include "cas/detection.hpp"
#include "cas/error_probability.hpp"
#include "cas/fusion.hpp"
#include "cas/grid.hpp"
#include "cas/messages.hpp"
#include "cas/validate.hpp"

namespace cas {

struct TrajectoryRow {
  std::uint32_t step = 0, robot = 0;
  double x_m = 0, y_m = 0;
  bool connected = false;
  double power_db = 0;
};

struct RobotRecord {
  std::uint32_t outcomes = 0, connected = 0;
  std::optional<std::uint32_t> first_connected_step;
  std::uint32_t connected_after_first = 0, steps_after_first = 0;
  std::optional<std::uint32_t> lost_at_step;  // the first step without its outcome
  std::uint32_t kept_step = 0;                // kappa
};

class BaseStation {
 public:
  explicit BaseStation(const Scenario& s);

  // The emulator's outcome of a robot's transmission. Throws InvalidMessage
  // if it fails cas::validate or is for a later step than the open one; one
  // for a step already closed is counted as late and ignored.
  void on_outcome(const LinkReport& r);
  // A kept, delivered map. Shape errors (cas::validate) throw InvalidMessage
  // at once; a map inconsistent with the robot's history or with its outcome
  // (cell, amplitude) is dropped (and counted) when the step closes. Late
  // maps are counted and ignored, as outcomes are.
  void on_delivered(const DeliveredMap& m);
  // Both in one: the outcome, then the map iff kept (cas::validate of a
  // Transmission first: a map without a kept outcome, or of another robot
  // or step, throws InvalidMessage and neither part is used).
  // (By value: a caller done with it moves it in, and its map is not copied.)
  void on_transmission(Transmission t);

  std::uint32_t open_step() const { return open_step_; }
  // All robots in `live` have an outcome for the open step, and every kept
  // outcome has its delivered map.
  bool ready_to_close(const std::vector<std::uint32_t>& live) const;
  // Robots whose outcome of the open step is in, in id order.
  std::vector<std::uint32_t> reported() const;
  // Fuses the open step's maps (robot-id order), scores, and opens the next.
  StepStatus close_step();
  // A robot that stopped responding: its last kept map stays in the fusion.
  void mark_lost(std::uint32_t robot);
  std::vector<std::uint32_t> lost_robots() const;

  const std::vector<TrajectoryRow>& last_rows() const { return rows_; }
  const std::vector<RobotRecord>& records() const { return records_; }
  std::uint64_t rejected_messages() const { return rejected_; }
  void count_rejected() { ++rejected_; }
  // Well-formed maps and link reports of a step that had already closed (a
  // robot declared lost, or paused, whose last step was still in flight):
  // ignored, and counted apart from the malformed ones.
  std::uint64_t late_messages() const { return late_; }
  // Copies of a step's message that had already been used (a restarted
  // node, or one that a re-announced step made send again): ignored and
  // counted apart, neither rejected nor late.
  std::uint64_t duplicate_messages() const { return duplicates_; }

  // Checkpoints (the node's --checkpoint-dir): the whole state between two
  // steps (after close_step), and back. A fresh BaseStation of the same
  // scenario given it continues bit for bit. Derived values (pi_d, pi_f and
  // the bound factor of each cell) are recomputed from S by the functions
  // that computed them, so they are the same doubles. restore_state throws
  // cas::CheckpointError naming `where` if the payload does not fit.
  std::string save_state() const;
  void restore_state(std::string_view payload, const std::string& where);
  double mean_error_bound() const { return steps_closed_ ? sum_bound_ / steps_closed_ : 0.0; }
  double mean_empirical_error() const { return steps_closed_ ? sum_empirical_ / steps_closed_ : 0.0; }
  // The exact error probability of the fused decision per cell (error_probability.hpp).
  std::vector<double> error_probability_map() const;

  // Maps of the current fused state (for figures and tests).
  const std::vector<std::uint8_t>& fused_decisions() const { return decision_; }
  const std::vector<std::uint8_t>& ground_truth() const { return truth_; }
  std::vector<double> error_bound_map() const;
  // The same two maps as the base station keeps them, in fixed point
  // (kFixedScale units: the maps' values are entry / kFixedScale): a cell's
  // value changed iff its entry did (the recording's changes, RunRecorder).
  static constexpr double kFixedScale = 1099511627776.0;  // 2^40
  // The cells whose fused decision, bound or error probability the last
  // close_step() can have changed (where a map was fused, and where a robot's
  // S changed): a superset of those that did, in no order, with repeats.
  // Valid until the next close_step() or restore_state().
  const std::vector<Cell>& cells_fused_last_step() const { return touched_list_; }
  const std::vector<Cell>& cells_with_new_sums_last_step() const { return changed_list_; }
  const std::vector<std::int64_t>& error_bound_fixed() const { return bound_q_; }
  const std::vector<std::int64_t>& error_probability_fixed() const { return perr_q_; }
  double fused_log_lr(Cell c) const;
  // S of robot `robot`'s last kept map at cell c (0 if never sensed).
  double information_sum(std::uint32_t robot, Cell c) const;

 private:
  void accept_outcome(const LinkReport& r);  // on_outcome after validation
  void accept_delivered(DeliveredMap m);
  struct Robot {
    std::vector<std::int32_t> slot;  // cell -> slot, -1 if never sensed by a kept map
    std::vector<Cell> cell;          // slot -> cell
    std::vector<double> S, log_b, log_l;
    std::vector<DetectionLogs> logs;
    std::vector<Saturation> sat;  // saturation(logs): eq. 9 without its branches where it saturates
    // term_bounds(logs) for the error probability, computed when first
    // needed after the logs changed (bounds_valid).
    std::vector<TermBounds> bounds;
    std::vector<std::uint8_t> bounds_valid;
    std::vector<Cell> visited;  // sorted
  };
  bool consistent(std::uint32_t i, const DeliveredMap& m, std::vector<Cell>& expected);
  void fuse(std::uint32_t i, const DeliveredMap& m, std::vector<Cell>& expected);
  void mark(std::vector<std::uint32_t>& stamp, std::vector<Cell>& list, Cell c) {
    if (stamp[c] != stamp_) {
      stamp[c] = stamp_;
      list.push_back(c);
    }
  }

  Scenario scenario_;
  Grid grid_;
  SensingModel sensing_;
  double t_, prior_;
  double log_bound_prior_;  // log(pi0^1/2 (1 - pi0)^1/2), eq. 11's factor before the maps'
  double noise_var_;
  std::vector<std::uint8_t> truth_, decision_;
  std::vector<Robot> robots_;
  std::vector<RobotRecord> records_;
  std::vector<std::optional<LinkReport>> outcome_;
  std::vector<std::optional<DeliveredMap>> delivered_;
  std::uint32_t open_step_ = 1;
  // Bound per cell in fixed point (2^-40 units): the spatial sum is exact and
  // independent of update order, and updates cost only the changed cells.
  std::vector<std::int64_t> bound_q_;
  std::int64_t bound_sum_q_ = 0;
  // The same for the exact error probability; snr_dependent_ marks the cells
  // whose value depends on the links' SNR (recomputed at every delivery).
  std::vector<std::int64_t> perr_q_;
  std::int64_t perr_sum_q_ = 0;
  std::vector<std::int64_t> perr_hw_q_;  // each cell's half-width, rounded up
  std::int64_t perr_hw_sum_q_ = 0;
  std::vector<std::uint8_t> snr_dependent_;
  std::vector<double> robot_snr_;  // h^2 / sigma^2 of each robot's last kept map
  double snr_min_;
  void update_error_probability(Cell c);
  std::int64_t mismatches_ = 0;
  // snr_stamp_: the cells whose error probability a link's SNR this step changes.
  std::vector<std::uint32_t> changed_stamp_, touched_stamp_, snr_stamp_, scratch_stamp_;
  std::vector<PreparedTerm> ep_terms_;  // scratch of update_error_probability
  ErrorProbabilityMemo ep_memo_;        // the soft cells' results by term set
  std::vector<Cell> changed_list_, touched_list_;
  std::uint32_t stamp_ = 0;
  std::vector<TrajectoryRow> rows_;
  std::uint64_t rejected_ = 0;
  std::uint64_t late_ = 0;
  std::uint64_t duplicates_ = 0;
  // A message of closed step `step` from `robot`: a copy of one used then
  // (true), or late (the step closed without it).
  bool seen_at(std::uint32_t robot, std::uint32_t step) const;
  double sum_bound_ = 0, sum_empirical_ = 0;
  std::uint32_t steps_closed_ = 0;
  MessageBounds bounds_;
};

}  // namespace cas
