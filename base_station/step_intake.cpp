#include "step_intake.hpp"

namespace cas {

StepIntake::StepIntake(BaseStation& bs, std::size_t robots, std::function<void(const std::string&)> on_rejected)
    : bs_(bs), max_early_(16 * robots + 256), on_rejected_(std::move(on_rejected)) {}

void StepIntake::apply(Transmission t) {
  try {
    bs_.on_transmission(std::move(t));
  } catch (const InvalidMessage& e) {
    bs_.count_rejected();
    on_rejected_(std::string("dropped a malformed message: ") + e.what());
  }
}

bool StepIntake::open(const std::vector<std::uint32_t>& live) {
  accepting_ = true;
  std::vector<Transmission> queued;
  queued.swap(early_);
  for (auto& t : queued) apply(std::move(t));
  return check(live);
}

bool StepIntake::receive(Transmission t, const std::vector<std::uint32_t>& live) {
  if (!accepting_) {
    if (early_.size() < max_early_) {
      early_.push_back(std::move(t));
    } else {
      bs_.count_rejected();
      on_rejected_("dropped a transmission: too many ahead of the open step");
    }
    return false;
  }
  apply(std::move(t));
  return check(live);
}

bool StepIntake::check(const std::vector<std::uint32_t>& live) {
  if (!accepting_ || !bs_.ready_to_close(live)) return false;
  accepting_ = false;
  return true;
}

}  // namespace cas
