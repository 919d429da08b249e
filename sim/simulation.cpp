#include "simulation.hpp"

#include <atomic>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>
#include <utility>

namespace cas {

Simulation::Simulation(const Scenario& s) : Simulation(s, PlannerFactory{}) {}

Simulation::Simulation(const Scenario& s, const PlannerFactory& planners) : scenario_(s), emulator_(s), base_(s) {
  const ChannelSurvey survey = emulator_.survey();
  const Grid grid(s.workspace);
  for (std::uint32_t i = 0; i < s.robots.size(); ++i) {
    robots_.push_back(std::make_unique<RobotAgent>(s, i, planners ? planners(s, grid, i) : nullptr));
    robots_.back()->on_survey(survey);
  }
}

StepStatus Simulation::step() {
  const std::uint32_t k = done_ + 1;
  // Reports of the previous step reach every robot before it acts.
  for (auto& r : robots_)
    for (const auto& rep : reports_) r->on_link_report(rep);
  reports_.clear();
  for (auto& r : robots_) {
    const DecisionMap m = r->act(k);
    auto out = emulator_.transmit(m);
    reports_.push_back(out.report);
    base_.on_transmission(std::move(out));
  }
  done_ = k;
  return base_.close_step();
}

void Simulation::run_overlapped(const std::function<void(const StepStatus&)>& closed,
                                const std::function<bool()>& idle, const std::function<void()>& robots_done) {
  // The steps' transmissions, handed to the base station's thread in order.
  std::mutex mutex;
  std::condition_variable ready;
  std::deque<std::vector<Transmission>> queue;
  bool no_more = false;
  std::atomic<bool> failed{false};
  std::exception_ptr base_error;
  std::thread base([&] {
    try {
      for (;;) {
        std::vector<Transmission> step;
        {
          std::unique_lock<std::mutex> lock(mutex);
          if (idle && queue.empty() && !no_more) {
            lock.unlock();
            if (idle()) continue;  // and look again
            lock.lock();
          }
          ready.wait(lock, [&] { return !queue.empty() || no_more; });
          if (queue.empty()) return;
          step = std::move(queue.front());
          queue.pop_front();
        }
        for (auto& t : step) base_.on_transmission(std::move(t));
        closed(base_.close_step());
      }
    } catch (...) {
      base_error = std::current_exception();
      failed = true;
    }
  });
  // Ends the base station's thread on every path out (its queue runs dry).
  struct Join {
    std::mutex& mutex;
    std::condition_variable& ready;
    bool& no_more;
    std::thread& base;
    ~Join() {
      {
        std::lock_guard<std::mutex> lock(mutex);
        no_more = true;
      }
      ready.notify_one();
      base.join();
    }
  };
  {
    const Join join{mutex, ready, no_more, base};
    for (int k = static_cast<int>(done_) + 1; k <= scenario_.steps && !failed; ++k) {
      for (auto& r : robots_)
        for (const auto& rep : reports_) r->on_link_report(rep);
      reports_.clear();
      std::vector<Transmission> step;
      step.reserve(robots_.size());
      for (auto& r : robots_) {
        const DecisionMap m = r->act(static_cast<std::uint32_t>(k));
        step.push_back(emulator_.transmit(m));
        reports_.push_back(step.back().report);
      }
      done_ = static_cast<std::uint32_t>(k);
      {
        std::lock_guard<std::mutex> lock(mutex);
        queue.push_back(std::move(step));
      }
      ready.notify_one();
    }
    if (robots_done && !failed) robots_done();
  }
  if (base_error) std::rethrow_exception(base_error);
}

}  // namespace cas
