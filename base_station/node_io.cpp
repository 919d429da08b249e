#include "node_io.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <utility>

#include "cas/maps_output.hpp"
#include "cas/run_id.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/node.hpp"
#include "node_checkpoint.hpp"

namespace cas {

BaseStationLinks::BaseStationLinks(const cas_dds::Participant& p,
                                   std::function<void(const cas_idl::Transmission&)> on_transmission)
    : commands_(p, cas_dds::topics::kStepCommand),
      run_end_(p, cas_dds::topics::kRunEnd),
      status_(p, cas_dds::topics::kStepStatus),
      transmissions_(p, cas_dds::topics::kTransmission, std::move(on_transmission)) {}

std::string BaseStationLinks::missing(std::size_t robots) const {
  std::string out;
  if (commands_.matched() < robots)
    out += fmt::format("step commands reach {} of {} robots; ", commands_.matched(), robots);
  if (run_end_.matched() < 1) out += "the end of the run does not reach the channel emulator; ";
  if (transmissions_.matched() < 1) out += "no transmissions from the channel emulator; ";
  return out;
}

void BaseStationLinks::announce(const StepCommand& cmd, bool to_robots, bool to_emulator) {
  const auto wire = cas_dds::to_wire(cmd);
  if ((to_robots && !commands_.write(wire)) || (cmd.final && to_emulator && !run_end_.write(wire)))
    throw std::runtime_error(fmt::format("could not publish the command of step {}", cmd.step));
}

void BaseStationLinks::publish(const StepStatus& st) { status_.write(cas_dds::to_wire(st)); }

std::string node_summary_extra(const Scenario& s, const BaseStation& bs, const cas_dds::Checkpointer& checkpoints,
                               const NodeRestarts& restarts, const NodeRunRecord& record, bool timings, const std::string& more_json) {
  nlohmann::json extra = nlohmann::json::parse(more_json);
  if (timings) {
    std::vector<double> sorted = record.step_seconds;
    std::sort(sorted.begin(), sorted.end());
    extra["discovery_seconds"] = record.discovery_s;
    extra["steps_per_second"] = s.steps / std::max(record.run_s, 1e-9);
    extra["step_seconds_median"] = sorted.empty() ? 0.0 : sorted[sorted.size() / 2];
    extra["domain"] = record.domain;
    extra["decode_failures"] = cas_dds::decode_failures();  // see cas_dds::decode_failures
    extra["run_id"] = run_id(s);
  }
  extra["restarts"] = restarts_json(restarts, bs.duplicate_messages());
  if (checkpoints.enabled())
    extra["checkpoints"] = {{"seconds_median", checkpoints.median_save_seconds()},
                            {"seconds_max", checkpoints.max_save_seconds()}};
  return extra.dump();
}

int finish_results(ResultsWriter& writer, const Scenario& s, const BaseStation& bs,
                   cas_dds::Checkpointer& checkpoints, const NodeRestarts& restarts, const NodeRunRecord& record,
                   double wall_seconds) {
  std::vector<FileText> maps;  // for the figures; synced with summary.json
  if (maps_by_default(s)) maps.push_back({writer.dir() / "maps.csv", maps_csv(s, bs)});
  writer.write_summary(s, bs, wall_seconds, node_summary_extra(s, bs, checkpoints, restarts, record, true),
                       std::move(maps));
  checkpoints.crash_point("summary");  // test hook: summary.json written
  if (bs.duplicate_messages() > 0)
    spdlog::info("{} copies of messages already used were ignored (re-announced steps)", bs.duplicate_messages());
  const double rate = s.steps / std::max(record.run_s, 1e-9);
  spdlog::info("{} steps in {:.3f} s ({:.0f} steps/s); results in {}", s.steps, record.run_s, rate,
               writer.dir().string());
  return cas_dds::exit_code_after_losses();
}

}  // namespace cas
