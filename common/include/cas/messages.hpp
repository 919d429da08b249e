// Plain message structs exchanged by the three roles. They mirror the wire
// types of idl/cas.idl one to one; each DDS node converts between the two in a
// single file, so the same role logic runs in-process (cas_sim) and over DDS.
//
// Cells are linear indices into the grid (cell = iy * nx + ix). A set of cells
// travels as runs of consecutive indices, so a map's size grows with the area a
// robot covered, not with the grid.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

namespace cas {

// Consecutive cells [start, start + length).
struct CellRun {
  std::uint32_t start = 0;
  std::uint32_t length = 0;
  bool operator==(const CellRun& o) const { return start == o.start && length == o.length; }
};

// Base station -> everyone: run step `step` (1-based). `reported_robots` lists the
// robots whose outcome of step - 1 was recorded (robots that share measurements
// wait for exactly these link reports before planning). `final` announces the
// end of the run (step is then steps + 1 and nothing is to be done).
// `lost_robots` lists every robot the coordinator has declared lost so far
// (a robot that finds itself in it stops at once: it was paused or cut off).
struct StepCommand {
  std::uint32_t step = 0;
  std::vector<std::uint32_t> reported_robots;
  bool final = false;
  std::vector<std::uint32_t> lost_robots;
};

// Robot -> channel emulator: the robot's binary decision map of step `step`.
// `poses` are the cells the robot sensed from at every step since its last kept
// message, oldest first, ending with the current cell; with the shared sensing
// model they let the base station rebuild the robot's information sums exactly.
// `cells` are the runs of all cells the robot has sensed so far (sorted,
// disjoint), `bits` the decisions u of those cells in run order, packed LSB-first.
struct DecisionMap {
  std::uint32_t robot = 0;
  std::uint32_t step = 0;
  std::vector<std::uint32_t> poses;
  std::vector<CellRun> cells;
  std::vector<std::uint8_t> bits;
};

// Channel emulator -> base station: a kept DecisionMap after the channel (eq. 2).
// `soft[j]` = sqrt(P) * u_j + w_j for the j-th cell in run order; `amplitude` is
// h = sqrt(P), known to the receiver (perfect receiver CSI).
struct DeliveredMap {
  std::uint32_t robot = 0;
  std::uint32_t step = 0;
  double amplitude = 0.0;
  std::vector<std::uint32_t> poses;
  std::vector<CellRun> cells;
  std::vector<float> soft;
};

// Channel emulator -> robots and base station: the outcome of one transmission.
struct LinkReport {
  std::uint32_t robot = 0;
  std::uint32_t step = 0;
  std::uint32_t cell = 0;  // where the robot transmitted from
  double power_db = 0.0;   // measured channel power P_dB at that cell
  bool kept = false;       // SNR above threshold: the base station keeps the map
};

// Channel emulator -> base station: the outcome of one transmission and, iff
// it was kept, the map after the channel.
struct Transmission {
  LinkReport report;
  std::optional<DeliveredMap> delivered;
};

// Channel emulator -> robots: the a-priori channel survey (Sec. V: 1 % of cells).
struct ChannelSurvey {
  std::vector<std::uint32_t> cells;
  std::vector<double> power_db;
};

// Base station -> everyone: the metrics of a closed step.
struct StepStatus {
  std::uint32_t step = 0;
  double error_bound = 0.0;
  double empirical_error = 0.0;
  std::uint32_t robots_connected = 0;
  std::vector<std::uint32_t> lost_robots;
  // The spatial average of the fused decision's exact error probability
  // (error_probability.hpp). Written to metrics.csv; not on the wire.
  double error_probability = 0.0;
  // Its accuracy: the spatial average of each cell's half-width (0 where
  // the sum over bit patterns applies; the grid method's elsewhere).
  double error_probability_halfwidth = 0.0;
};

}  // namespace cas
