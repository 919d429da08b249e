// Writes a run's results: metrics.csv and trajectories.csv row by row (each
// step appended and, if asked, flushed as it closes), summary.json at the end
// (written to a temporary name and renamed, so it is never half-written).
// Numbers are written in the shortest form that reads back to the same double.
#pragma once

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "base_station.hpp"
#include "cas/atomic_file.hpp"
#include "cas/config.hpp"

namespace cas {

class ResultsWriter {
 public:
  // Creates `dir` (and parents). Throws std::runtime_error if it cannot.
  ResultsWriter(const std::filesystem::path& dir, bool flush_each_step);
  void write_step(const StepStatus& st, const std::vector<TrajectoryRow>& rows);
  // Writes summary.json; `extra` is merged into the object (JSON text).
  void write_summary(const Scenario& s, const BaseStation& bs, double wall_seconds, const std::string& extra_json = "{}");
  // Writes maps.csv: x_m,y_m,truth,fused,error_bound per cell (atomically).
  void write_maps(const Scenario& s, const BaseStation& bs);
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
  bool flush_;
  std::ofstream metrics_, traj_;
  StepStatus last_{};
};

}  // namespace cas
