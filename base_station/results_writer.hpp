// Writes a run's results: metrics.csv and trajectories.csv row by row (each
// step appended and, if asked, flushed as it closes), summary.json at the end
// (written to a temporary name and renamed, so it is never half-written).
// Numbers are written in the shortest form that reads back to the same double.
#pragma once

#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <string>
#include <vector>

#include "base_station.hpp"
#include "cas/atomic_file.hpp"
#include "cas/channel.hpp"
#include "cas/config.hpp"

namespace cas {

// The summary.json object of a run whose last step was `last` (JSON text);
// `extra` is merged into it. ResultsWriter::write_summary writes it.
std::string summary_json(const Scenario& s, const BaseStation& bs, const StepStatus& last, double wall_seconds,
                         const std::string& extra_json = "{}");
// maps.csv's text: x_m,y_m,truth,fused,error_bound per cell.
std::string maps_csv(const Scenario& s, const BaseStation& bs);

class ResultsWriter {
 public:
  // Creates `dir` (and parents). Throws std::runtime_error if it cannot.
  ResultsWriter(const std::filesystem::path& dir, bool flush_each_step);
  // Where the CSV files stand after a step: what a checkpoint records, so
  // that a restarted base station continues them exactly there.
  struct Position {
    std::uint64_t metrics_bytes = 0, trajectories_bytes = 0;
    StepStatus last;  // the last step written (for summary.json)
  };
  // Continues the files of a run at `at`: each is cut back to its length
  // then (a restarted base station may have written rows after its last
  // checkpoint) and appended to. Throws std::runtime_error if a file is
  // missing or shorter than that.
  ResultsWriter(const std::filesystem::path& dir, bool flush_each_step, const Position& at);
  Position position();
  void write_step(const StepStatus& st, const std::vector<TrajectoryRow>& rows);
  // Writes scenario.yaml, the fully resolved scenario (cas::resolved_yaml:
  // `cas_sim --scenario DIR/scenario.yaml` runs this run again), and makes
  // write_summary() record the provenance: `argv` (the command line; by
  // default this process's, from /proc/self/cmdline), `version` (cas::version())
  // and `scenario_hash` (cas::scenario_hash(s)). Throws std::runtime_error if
  // the file cannot be written. `durability`: see cas/atomic_file.hpp (a
  // study's runs use kProcessCrash: their completeness check hashes the file).
  void write_scenario(const Scenario& s, std::vector<std::string> argv = {},
                      Durability durability = Durability::kPowerLoss);
  // What write_scenario does but the writing: records the provenance and
  // returns scenario.yaml's text, for a caller that writes it itself (cas_sim
  // syncs it on another thread while the run goes on).
  std::string provenance(const Scenario& s, std::vector<std::string> argv = {});
  // Writes the files `make` returns (cas::write_files_atomically) on a second
  // thread while the caller goes on: their formatting and fsyncs overlap the
  // run instead of delaying its first step. write_summary waits for them
  // first and throws what the writing threw; discard and the destructor wait
  // too. A second call waits for the first.
  void write_in_background(std::function<std::vector<FileText>()> make);
  // Writes summary.json; `extra` is merged into the object (JSON text).
  // `with`: files written in the same batch (cas::write_files_atomically:
  // their syncs shared), each before summary.json, which appears last.
  void write_summary(const Scenario& s, const BaseStation& bs, double wall_seconds, const std::string& extra_json = "{}",
                     std::vector<FileText> with = {});
  // Writes maps.csv: x_m,y_m,truth,fused,error_bound per cell (atomically).
  void write_maps(const Scenario& s, const BaseStation& bs);
  // Writes field.csv: the true channel, as `cas_channel field` writes it (atomically).
  void write_field(const Scenario& s, const ChannelField& field);
  const std::filesystem::path& dir() const { return dir_; }
  // A run refused after its files were opened (a duplicate identity found
  // late): closes and removes the files this writer created. Only a writer
  // that started the files (the first constructor) removes them; one that
  // continues a run's files (a restart) leaves them as they are.
  void discard();

 private:
  std::filesystem::path dir_;
  bool flush_;
  bool created_ = false;  // the first constructor: these files are this writer's
  static void put(std::ofstream& f, std::uint64_t& bytes, const std::string& text);
  std::ofstream metrics_, traj_;
  std::uint64_t metrics_bytes_ = 0, traj_bytes_ = 0;
  StepStatus last_{};
  bool provenance_ = false;  // write_scenario() was called
  std::vector<std::string> argv_;
  std::string scenario_hash_;
  std::future<void> background_;  // last: destroyed (waited for) first
};

// This process's command line (/proc/self/cmdline; empty where there is none).
std::vector<std::string> process_argv();

}  // namespace cas
