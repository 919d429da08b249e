#include "node_checkpoint.hpp"

#include "cas/checkpoint.hpp"

namespace cas {

std::string encode_base_station_checkpoint(const BaseStationCheckpoint& c, const BaseStation& bs) {
  ByteWriter w;
  w.put_vector(c.reported);
  w.put_vector(c.lost_ids);
  w.put(c.files.metrics_bytes);
  w.put(c.files.trajectories_bytes);
  const StepStatus& st = c.files.last;
  w.put(st.step);
  w.put(st.error_bound);
  w.put(st.empirical_error);
  w.put(st.robots_connected);
  w.put_vector(st.lost_robots);
  w.put(st.error_probability);
  w.put(st.error_probability_halfwidth);
  w.put<std::uint64_t>(c.restarts.size());
  for (const auto& [node, steps] : c.restarts) {
    w.put_vector(std::vector<char>(node.begin(), node.end()));
    w.put_vector(steps);
  }
  w.put_vector(std::vector<char>());  // room for later fields
  std::string out = w.take();
  out += bs.save_state();
  return out;
}

BaseStationCheckpoint decode_base_station_checkpoint(const std::string& payload, const std::string& where,
                                                     BaseStation& bs) {
  ByteReader r(payload, where);
  BaseStationCheckpoint c;
  c.reported = r.get_vector<std::uint32_t>();
  c.lost_ids = r.get_vector<std::uint32_t>();
  c.files.metrics_bytes = r.get<std::uint64_t>();
  c.files.trajectories_bytes = r.get<std::uint64_t>();
  StepStatus& st = c.files.last;
  st.step = r.get<std::uint32_t>();
  st.error_bound = r.get<double>();
  st.empirical_error = r.get<double>();
  st.robots_connected = r.get<std::uint32_t>();
  st.lost_robots = r.get_vector<std::uint32_t>();
  st.error_probability = r.get<double>();
  st.error_probability_halfwidth = r.get<double>();
  const auto count = r.get<std::uint64_t>();
  if (count > 64) r.fail("a restart record of " + std::to_string(count) + " nodes");
  for (std::uint64_t i = 0; i < count; ++i) {
    const auto name = r.get_vector<char>();
    c.restarts[std::string(name.begin(), name.end())] = r.get_vector<std::uint32_t>();
  }
  r.get_vector<char>();  // room for later fields
  bs.restore_state(r.rest(), where);
  return c;
}

BaseStationStart start_base_station(const std::optional<Checkpoint>& c, bool resuming, int steps,
                                    const std::string& where, BaseStation& bs) {
  BaseStationStart out;
  if (c) {
    out.ended = c->step == static_cast<std::uint32_t>(steps) + 1;
    out.state = decode_base_station_checkpoint(c->payload, where, bs);
    if (bs.open_step() != (out.ended ? c->step : c->step + 1))
      throw CheckpointError("checkpoint " + where + " refused: it names step " + std::to_string(c->step) +
                            " but holds the state after step " + std::to_string(bs.open_step() - 1));
  }
  if (resuming) out.state.restarts["base_station"].push_back(bs.open_step());
  return out;
}

nlohmann::json restarts_json(const std::map<std::string, std::vector<std::uint32_t>>& restarts,
                             std::uint64_t duplicate_messages) {
  nlohmann::json nodes = nlohmann::json::array();
  std::size_t count = 0;
  for (const auto& [node, steps] : restarts) {
    nodes.push_back({{"node", node}, {"count", steps.size()}, {"steps", steps}});
    count += steps.size();
  }
  return {{"count", count}, {"nodes", nodes}, {"duplicate_messages", duplicate_messages}};
}

}  // namespace cas
