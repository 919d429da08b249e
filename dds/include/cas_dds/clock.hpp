// Time, injected: the lockstep policies (peer.hpp, coordinator.hpp,
// step_driver.hpp) read the time only through a Clock, so that the nodes use
// the steady clock and the tests a FakeClock they advance by hand.
#pragma once

#include <chrono>

namespace cas_dds {

using TimePoint = std::chrono::steady_clock::time_point;

class Clock {
 public:
  virtual ~Clock() = default;
  virtual TimePoint now() const = 0;
};

// std::chrono::steady_clock.
class SteadyClock final : public Clock {
 public:
  TimePoint now() const override { return std::chrono::steady_clock::now(); }
  static const SteadyClock& instance() {
    static const SteadyClock c;
    return c;
  }
};

// A clock that moves only when told (tests). Starts an hour after the epoch,
// so that "long ago" (a zero time point) is in its past.
class FakeClock final : public Clock {
 public:
  TimePoint now() const override { return t_; }
  void advance(std::chrono::steady_clock::duration d) { t_ += d; }

 private:
  TimePoint t_{std::chrono::hours(1)};
};

}  // namespace cas_dds
