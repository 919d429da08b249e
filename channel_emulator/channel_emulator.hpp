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
#include "cas/validate.hpp"  // InvalidMessage

namespace cas {

class ChannelEmulator {
 public:
  explicit ChannelEmulator(const Scenario& s);

  const Grid& grid() const { return grid_; }
  const ChannelField& field() const { return field_; }
  // The a-priori survey: the true P_dB at round(prior_fraction * cells) cells.
  ChannelSurvey survey() const;

  // The report, and the delivered map iff kept.
  using Outcome = Transmission;
  // Transmits a decision map from the robot's current cell (its last pose).
  // Throws InvalidMessage for a malformed map (cas::validate: unknown robot,
  // step outside the run, cells outside the grid, sizes that do not match).
  Outcome transmit(const DecisionMap& m) const;

 private:
  Scenario scenario_;
  Grid grid_;
  ChannelField field_;
  LinkModel link_;
  MessageBounds bounds_;
};

}  // namespace cas
