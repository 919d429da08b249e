// The channel emulator's logic (no middleware): owns the true channel field,
// decides for every robot message whether the base station keeps it (SNR above
// threshold) and, if so, corrupts every bit as eq. 2 does.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>

#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/grid.hpp"
#include "cas/messages.hpp"

namespace cas {

// A message that fails validation (the emulator and base station drop and count these).
class InvalidMessage : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Checks a run list against the grid: runs sorted, disjoint, non-empty, inside.
// Returns the number of cells. Throws InvalidMessage naming the problem.
std::size_t validate_runs(const std::vector<CellRun>& runs, const Grid& grid);

class ChannelEmulator {
 public:
  explicit ChannelEmulator(const Scenario& s);

  const Grid& grid() const { return grid_; }
  const ChannelField& field() const { return field_; }
  // The a-priori survey: the true P_dB at round(prior_fraction * cells) cells.
  ChannelSurvey survey() const;

  struct Outcome {
    LinkReport report;
    std::optional<DeliveredMap> delivered;  // present iff kept
  };
  // Transmits a decision map from the robot's current cell (its last pose).
  // Throws InvalidMessage for a malformed map (unknown robot, cells outside
  // the grid, sizes that do not match).
  Outcome transmit(const DecisionMap& m) const;

 private:
  Scenario scenario_;
  Grid grid_;
  ChannelField field_;
  LinkModel link_;
};

}  // namespace cas
