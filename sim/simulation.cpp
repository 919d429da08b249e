#include "simulation.hpp"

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

}  // namespace cas
