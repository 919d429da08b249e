#include "callback_planner.hpp"

#include <utility>

namespace cas {
namespace {

class CallbackPlanner final : public Planner {
 public:
  explicit CallbackPlanner(CandidateChooser choose) : choose_(std::move(choose)) {}
  std::size_t choose(const PlanInput& in) override {
    // Everything the view offers is computed, whatever the function reads:
    // the same work every step, so the run does not depend on what it reads.
    in.predictions(mean_, std_);
    CandidateView v;
    v.robot = in.robot;
    v.step = in.step;
    v.steps_total = in.steps_total;
    v.grid = in.grid;
    v.current = in.current;
    v.candidates = in.candidates;
    v.mean_db = &mean_;
    v.std_db = &std_;
    v.log_connect = &in.log_connect();
    v.sensing = &in.sensing();
    v.backlog = in.backlog;
    v.information = in.information;
    const std::size_t k = choose_(v);
    if (k >= in.candidates->size())
      throw PlannerChoiceError("robot " + std::to_string(in.robot) + ", step " + std::to_string(in.step) +
                               ": the planner chose candidate " + std::to_string(k) + " of " +
                               std::to_string(in.candidates->size()) + " (0.." +
                               std::to_string(in.candidates->size() - 1) + ")");
    return k;
  }

 private:
  CandidateChooser choose_;
  std::vector<double> mean_, std_;
};

}  // namespace

std::unique_ptr<Planner> make_callback_planner(CandidateChooser choose) {
  return std::make_unique<CallbackPlanner>(std::move(choose));
}

}  // namespace cas
