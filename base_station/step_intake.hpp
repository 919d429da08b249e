// How the base station takes in a step's transmissions under the lockstep.
// While step k is open each is applied at once; once every live robot's
// outcome (and each kept map) is in, the step is complete: the node
// announces k + 1 and fuses k meanwhile. Transmissions that arrive while no
// step is open (before the first, or between completing k and closing it:
// the robots' of step k + 1) wait until the next open(), up to a bound: far
// more than a step's worth is a flood from a hostile peer, dropped and
// counted as rejected. A malformed transmission is counted as rejected too.
// Not thread-safe: the node calls it under its lock.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "base_station.hpp"

namespace cas {

class StepIntake {
 public:
  // `on_rejected` gets the reason of each transmission dropped.
  StepIntake(BaseStation& bs, std::size_t robots, std::function<void(const std::string&)> on_rejected);
  // Step bs.open_step() is open: applies what waited. True if that completed it.
  bool open(const std::vector<std::uint32_t>& live);
  // A transmission arrived. True if it completed the open step.
  bool receive(Transmission t, const std::vector<std::uint32_t>& live);
  // True if the open step is complete now (e.g. its last awaited robot was lost).
  bool check(const std::vector<std::uint32_t>& live);
  // A step is open and not complete yet.
  bool accepting() const { return accepting_; }
  std::size_t waiting() const { return early_.size(); }

 private:
  void apply(Transmission t);
  BaseStation& bs_;
  std::size_t max_early_;
  std::function<void(const std::string&)> on_rejected_;
  bool accepting_ = false;
  std::vector<Transmission> early_;
};

}  // namespace cas
