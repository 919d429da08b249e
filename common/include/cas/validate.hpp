// Validation of every plain message (cas/messages.hpp) before a role uses it:
// finite numbers in range, sizes that match, robot ids below the team size,
// steps inside the run, cells inside the grid, cell runs sorted and disjoint.
// One function per message, so every role (robot_agent, channel_emulator,
// base_station) and every node checks a sample the same way, in one place.
// A sample that fails gets an InvalidMessage naming the field; the caller
// drops and counts it, and never crashes on it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "cas/config.hpp"
#include "cas/messages.hpp"

namespace cas {

// A message that fails validation (the roles drop and count these).
class InvalidMessage : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Largest |power| in dB a message may carry. The scenario loader refuses
// channels whose field could come near it (config.cpp, kMaxFieldPowerDb), and
// the amplitude 10^(P/20) of a power below it fits a float soft value.
constexpr double kMaxMessagePowerDb = 700.0;

// What a message is checked against: the scenario's team, run and grid.
struct MessageBounds {
  std::uint32_t robots = 0;  // ids 0..robots-1
  std::uint32_t steps = 0;   // steps 1..steps (a final command: steps + 1)
  std::size_t cells = 0;     // cells 0..cells-1
  static MessageBounds of(const Scenario& s);
};

// Checks a run list: runs non-empty, sorted, separated, inside `cells`.
// Returns the number of cells the runs cover.
std::size_t validate_runs(const std::vector<CellRun>& runs, std::size_t cells);

// Each throws InvalidMessage naming the first field that is wrong; the two
// maps return the number of cells they carry.
void validate(const StepCommand& m, const MessageBounds& b);
std::size_t validate(const DecisionMap& m, const MessageBounds& b);
std::size_t validate(const DeliveredMap& m, const MessageBounds& b);
void validate(const LinkReport& m, const MessageBounds& b);
// The report, and a delivered map present iff the report says kept, of the
// same robot and step; returns the map's cells (0 without a map).
std::size_t validate(const Transmission& m, const MessageBounds& b);
void validate(const ChannelSurvey& m, const MessageBounds& b);
void validate(const StepStatus& m, const MessageBounds& b);

}  // namespace cas
