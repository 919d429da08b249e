// The base station node's Fast DDS side, apart from its run(): the endpoints
// it talks through, what it still waits for at start-up, what it publishes,
// and the run's record at the end (summary.json's node fields, the last log
// lines). The lockstep's policy is not here (cas_dds/coordinator.hpp).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "base_station.hpp"
#include "cas_dds/checkpointer.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/types.hpp"
#include "results_writer.hpp"

namespace cas {

class BaseStationLinks {
 public:
  // `on_transmission` runs on a Fast DDS thread, once per sample.
  BaseStationLinks(const cas_dds::Participant& p, std::function<void(const cas_idl::Transmission&)> on_transmission);
  // What is not matched yet with `robots` robots expected (empty: all is).
  // The robots read the step commands; the emulator the run's end and
  // writes the transmissions.
  std::string missing(std::size_t robots) const;
  // Publishes the command of `cmd.step`: to the robots, and, when it is the
  // final one, on cas_run_end to the emulator (each if asked). Throws
  // std::runtime_error if a write fails.
  void announce(const StepCommand& cmd, bool to_robots, bool to_emulator);
  void publish(const StepStatus& st);

 private:
  cas_dds::Writer<cas_idl::StepCommand> commands_;
  cas_dds::Writer<cas_idl::StepCommand> run_end_;
  cas_dds::Writer<cas_idl::StepStatus> status_;
  cas_dds::Reader<cas_idl::Transmission> transmissions_;
};

// How the node's run went, for summary.json and the last log lines.
struct NodeRunRecord {
  double discovery_s = 0;
  double run_s = 0;
  std::vector<double> step_seconds;  // command written -> every outcome in
  int domain = 0;
};

// node -> open step at each restart (BaseStationCheckpoint::restarts).
using NodeRestarts = std::map<std::string, std::vector<std::uint32_t>>;

// summary.json's fields of the node beyond the fusion's: restarts,
// checkpoint timings and, with `timings`, discovery, step rate and medians,
// the domain, decode failures and the run id. JSON text.
std::string node_summary_extra(const Scenario& s, const BaseStation& bs, const cas_dds::Checkpointer& checkpoints,
                               const NodeRestarts& restarts, const NodeRunRecord& record, bool timings, const std::string& more_json = "{}");

// The run is over: maps.csv (where the scenario asks for it), summary.json,
// the test hook "summary", the closing log lines. Returns the node's exit
// code: a failure if Fast DDS lost or refused any sample during the run.
int finish_results(ResultsWriter& writer, const Scenario& s, const BaseStation& bs,
                   cas_dds::Checkpointer& checkpoints, const NodeRestarts& restarts, const NodeRunRecord& record,
                   double wall_seconds);

}  // namespace cas
