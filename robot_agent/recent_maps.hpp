// A robot's maps of its last two steps, kept (with checkpoints) for a step
// announced again: a map sent to an emulator that died, or fused by a base
// station that died before its checkpoint, must go out again. For step k
// those are the maps of steps k - 1 and k (the base station's checkpoint is
// never more than one step behind the robots).
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

#include "cas/messages.hpp"

namespace cas {

class RecentMaps {
 public:
  void push(DecisionMap m) {
    maps_.push_back(std::move(m));
    if (maps_.size() > 2) maps_.pop_front();
  }
  // The maps to publish again when `step` is announced again, oldest first.
  std::vector<const DecisionMap*> for_step(std::uint32_t step) const {
    std::vector<const DecisionMap*> out;
    for (const auto& m : maps_)
      if (m.step + 1 >= step && m.step <= step) out.push_back(&m);
    return out;
  }

 private:
  std::deque<DecisionMap> maps_;
};

}  // namespace cas
