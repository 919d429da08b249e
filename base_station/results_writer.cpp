#include "results_writer.hpp"

#include <fmt/compile.h>
#include <fmt/format.h>

#include <nlohmann/json.hpp>
#include <stdexcept>

#include "cas/run_id.hpp"
#include "cas/version.hpp"

namespace cas {

ResultsWriter::ResultsWriter(const std::filesystem::path& dir, bool flush_each_step)
    : dir_(dir), flush_(flush_each_step), created_(true) {
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec) throw std::runtime_error("cannot create the results folder " + dir_.string() + ": " + ec.message());
  metrics_.open(dir_ / "metrics.csv", std::ios::binary | std::ios::trunc);
  traj_.open(dir_ / "trajectories.csv", std::ios::binary | std::ios::trunc);
  if (!metrics_ || !traj_) throw std::runtime_error("cannot write the results in " + dir_.string());
  put(metrics_, metrics_bytes_, "step,error_bound,empirical_error,robots_connected,error_probability,error_probability_halfwidth\n");
  put(traj_, traj_bytes_, "step,robot,x_m,y_m,connected,power_db\n");
}

ResultsWriter::ResultsWriter(const std::filesystem::path& dir, bool flush_each_step, const Position& at)
    : dir_(dir), flush_(flush_each_step), last_(at.last) {
  auto reopen = [&](std::ofstream& f, const char* name, std::uint64_t bytes) {
    const auto path = dir_ / name;
    std::error_code ec;
    const auto size = std::filesystem::file_size(path, ec);
    if (ec || size < bytes)
      throw std::runtime_error(fmt::format("cannot resume {}: it {} (the checkpoint needs {} bytes)", path.string(),
                                           ec ? "is missing" : fmt::format("has only {} bytes", size), bytes));
    std::filesystem::resize_file(path, bytes, ec);
    if (ec) throw std::runtime_error("cannot cut back " + path.string() + ": " + ec.message());
    f.open(path, std::ios::binary | std::ios::app);
    if (!f) throw std::runtime_error("cannot append to " + path.string());
  };
  reopen(metrics_, "metrics.csv", at.metrics_bytes);
  reopen(traj_, "trajectories.csv", at.trajectories_bytes);
  metrics_bytes_ = at.metrics_bytes;
  traj_bytes_ = at.trajectories_bytes;
}

void ResultsWriter::write_in_background(std::function<std::vector<FileText>()> make) {
  if (background_.valid()) background_.get();
  background_ = std::async(std::launch::async, [make = std::move(make)] { write_files_atomically(make()); });
}

void ResultsWriter::discard() {
  if (background_.valid()) background_.wait();  // its files are removed below
  if (!created_) return;
  metrics_.close();
  traj_.close();
  std::error_code ec;  // best effort: the run is refused either way
  std::filesystem::remove(dir_ / "metrics.csv", ec);
  std::filesystem::remove(dir_ / "trajectories.csv", ec);
  if (provenance_) std::filesystem::remove(dir_ / "scenario.yaml", ec);
}

void ResultsWriter::put(std::ofstream& f, std::uint64_t& bytes, const std::string& text) {
  f << text;
  bytes += text.size();
}

ResultsWriter::Position ResultsWriter::position() {
  metrics_.flush();
  traj_.flush();
  return {metrics_bytes_, traj_bytes_, last_};
}

void ResultsWriter::write_step(const StepStatus& st, const std::vector<TrajectoryRow>& rows) {
  put(metrics_, metrics_bytes_,
      fmt::format("{},{},{},{},{},{}\n", st.step, st.error_bound, st.empirical_error, st.robots_connected,
                  st.error_probability, st.error_probability_halfwidth));
  for (const auto& r : rows)
    put(traj_, traj_bytes_,
        fmt::format("{},{},{},{},{},{}\n", r.step, r.robot, r.x_m, r.y_m, r.connected ? 1 : 0, r.power_db));
  if (flush_) {
    metrics_.flush();
    traj_.flush();
  }
  if (!metrics_ || !traj_) throw std::runtime_error("error writing the results in " + dir_.string());
  last_ = st;
}

std::vector<std::string> process_argv() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  std::vector<std::string> out;
  for (std::string arg; std::getline(in, arg, '\0');) out.push_back(arg);
  return out;
}

std::string ResultsWriter::provenance(const Scenario& s, std::vector<std::string> argv) {
  argv_ = argv.empty() ? process_argv() : std::move(argv);
  std::string yaml = resolved_yaml(s);  // once: scenario_hash(s) is its hash
  scenario_hash_ = hex64(fnv1a64(yaml));
  provenance_ = true;
  return yaml;
}

void ResultsWriter::write_scenario(const Scenario& s, std::vector<std::string> argv, Durability durability) {
  write_file_atomically(dir_ / "scenario.yaml", provenance(s, std::move(argv)), durability);
}

void ResultsWriter::write_summary(const Scenario& s, const BaseStation& bs, double wall_seconds,
                                  const std::string& extra_json, std::vector<FileText> with) {
  if (background_.valid()) background_.get();  // before summary.json, and its errors are the run's
  metrics_.flush();
  traj_.flush();
  std::string extra = extra_json;
  if (provenance_) {  // what ran (write_scenario)
    nlohmann::json e = nlohmann::json::parse(extra_json);
    e["argv"] = argv_;
    e["version"] = version();
    e["scenario_hash"] = scenario_hash_;
    extra = e.dump();
  }
  with.push_back({dir_ / "summary.json", summary_json(s, bs, last_, wall_seconds, extra)});
  write_files_atomically(with);
}

std::string summary_json(const Scenario& s, const BaseStation& bs, const StepStatus& last, double wall_seconds,
                         const std::string& extra_json) {
  using nlohmann::json;
  json j;
  j["scenario"] = s.name;
  j["seed"] = s.seed;
  j["steps"] = last.step;
  j["strategy"] = s.planner.strategy;
  j["robots"] = s.robots.size();
  j["final_error_bound"] = last.error_bound;
  j["final_empirical_error"] = last.empirical_error;
  j["time_averaged_error_bound"] = bs.mean_error_bound();
  j["time_averaged_empirical_error"] = bs.mean_empirical_error();
  std::uint64_t outcomes = 0, connected = 0;
  json per = json::array();
  double after_sum = 0;
  int after_n = 0;
  for (std::size_t i = 0; i < bs.records().size(); ++i) {
    const auto& r = bs.records()[i];
    outcomes += r.outcomes, connected += r.connected;
    json e;
    e["robot"] = i;
    e["connected_fraction"] = r.outcomes ? double(r.connected) / r.outcomes : 0.0;
    e["first_connected_step"] = r.first_connected_step ? json(*r.first_connected_step) : json(nullptr);
    if (r.steps_after_first) {
      const double f = double(r.connected_after_first) / r.steps_after_first;
      e["connected_after_first_fraction"] = f;
      after_sum += f, ++after_n;
    } else {
      e["connected_after_first_fraction"] = nullptr;
    }
    e["lost_at_step"] = r.lost_at_step ? json(*r.lost_at_step) : json(nullptr);
    per.push_back(e);
  }
  j["connected_fraction"] = outcomes ? double(connected) / outcomes : 0.0;
  j["connected_after_first_fraction"] = after_n ? json(after_sum / after_n) : json(nullptr);
  j["lost_robots"] = bs.lost_robots();
  j["rejected_messages"] = bs.rejected_messages();
  j["late_messages"] = bs.late_messages();
  j["per_robot"] = per;
  j["power_threshold_db"] = s.channel.noise_db + s.channel.snr_threshold_db;
  j["base_station_m"] = {s.base_station.position_m[0], s.base_station.position_m[1]};
  j["workspace_m"] = {s.workspace.width_m, s.workspace.height_m};
  j["cell_m"] = s.workspace.cell_m;
  j["d_max_m"] = s.motion.d_max_m;
  j["wall_seconds"] = wall_seconds;
  j.update(json::parse(extra_json));
  return j.dump(2) + "\n";
}

void ResultsWriter::write_maps(const Scenario& s, const BaseStation& bs) {
  write_file_atomically(dir_ / "maps.csv", maps_csv(s, bs));
}

void ResultsWriter::write_field(const Scenario& s, const ChannelField& field) {
  write_file_atomically(dir_ / "field.csv", channel_field_csv(Grid(s.workspace), field));
}

std::string maps_csv(const Scenario& s, const BaseStation& bs) {
  const Grid g(s.workspace);
  const auto bound = bs.error_bound_map();
  std::string text = "x_m,y_m,truth,fused,error_bound\n";
  text.reserve(g.size() * 32);
  for (Cell c = 0; c < g.size(); ++c) {
    const Point2 p = g.centre(c);
    fmt::format_to(std::back_inserter(text), FMT_COMPILE("{},{},{},{},{}\n"), p[0], p[1], bs.ground_truth()[c],
                   bs.fused_decisions()[c], bound[c]);
  }
  return text;
}

}  // namespace cas
