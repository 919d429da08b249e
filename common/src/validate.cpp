#include "cas/validate.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cas/grid.hpp"

namespace cas {
namespace {

using std::to_string;

[[noreturn]] void reject(const char* message, const std::string& what) {
  throw InvalidMessage(std::string(message) + ": " + what);
}

void check_robot(const char* msg, std::uint32_t robot, const MessageBounds& b) {
  if (robot >= b.robots)
    reject(msg, "robot " + to_string(robot) + " does not exist (the team has " + to_string(b.robots) + ")");
}

void check_step(const char* msg, std::uint32_t step, const MessageBounds& b) {
  if (step < 1 || step > b.steps) reject(msg, "step " + to_string(step) + " outside 1.." + to_string(b.steps));
}

void check_cell(const char* msg, const char* field, std::uint32_t cell, const MessageBounds& b) {
  if (cell >= b.cells)
    reject(msg, std::string(field) + " " + to_string(cell) + " outside the grid of " + to_string(b.cells) + " cells");
}

void check_power(const char* msg, double p_db) {
  if (!(std::abs(p_db) <= kMaxMessagePowerDb))
    reject(msg, "power " + std::to_string(p_db) + " dB is not a finite number within +-" +
                    std::to_string(kMaxMessagePowerDb) + " dB");
}

// Poses: one per step since the robot's last kept map, so 1..step of them.
void check_poses(const char* msg, const std::vector<std::uint32_t>& poses, std::uint32_t step, const MessageBounds& b) {
  if (poses.empty()) reject(msg, "no pose");
  if (poses.size() > step) reject(msg, to_string(poses.size()) + " poses for step " + to_string(step));
  for (auto p : poses) check_cell(msg, "pose cell", p, b);
}

// Robot ids that must be strictly increasing and exist.
void check_robot_list(const char* msg, const char* field, const std::vector<std::uint32_t>& ids,
                      const MessageBounds& b) {
  for (std::size_t i = 0; i < ids.size(); ++i) {
    check_robot(msg, ids[i], b);
    if (i > 0 && ids[i] <= ids[i - 1]) reject(msg, std::string(field) + " not strictly increasing");
  }
}

void check_fraction(const char* msg, const char* field, double v) {
  if (!(v >= 0.0 && v <= 1.0)) reject(msg, std::string(field) + " " + std::to_string(v) + " is not in [0, 1]");
}

}  // namespace

MessageBounds MessageBounds::of(const Scenario& s) {
  MessageBounds b;
  b.robots = static_cast<std::uint32_t>(s.robots.size());
  b.steps = static_cast<std::uint32_t>(std::max(0, s.steps));
  b.cells = Grid(s.workspace).size();
  return b;
}

std::size_t validate_runs(const std::vector<CellRun>& runs, std::size_t cells) {
  std::size_t total = 0;
  std::uint64_t prev_end = 0;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const auto& r = runs[i];
    const std::uint64_t end = std::uint64_t{r.start} + r.length;
    if (r.length == 0) throw InvalidMessage("cell run " + to_string(i) + " is empty");
    if (end > cells)
      throw InvalidMessage("cell run " + to_string(i) + " [" + to_string(r.start) + ", " + to_string(end) +
                           ") is outside the grid of " + to_string(cells) + " cells");
    if (i > 0 && r.start <= prev_end)
      throw InvalidMessage("cell runs are not sorted and separated at run " + to_string(i));
    prev_end = end;
    total += r.length;
  }
  return total;
}

void validate(const StepCommand& m, const MessageBounds& b) {
  constexpr const char* msg = "step command";
  if (m.final) {
    if (m.step != b.steps + 1)
      reject(msg, "final command for step " + to_string(m.step) + " (the run ends after step " + to_string(b.steps) +
                      ")");
  } else {
    check_step(msg, m.step, b);
  }
  check_robot_list(msg, "reported_robots", m.reported_robots, b);
  check_robot_list(msg, "lost_robots", m.lost_robots, b);
}

std::size_t validate(const DecisionMap& m, const MessageBounds& b) {
  constexpr const char* msg = "decision map";
  check_robot(msg, m.robot, b);
  check_step(msg, m.step, b);
  check_poses(msg, m.poses, m.step, b);
  const std::size_t n = validate_runs(m.cells, b.cells);
  if (m.bits.size() != (n + 7) / 8)
    reject(msg, to_string(m.bits.size()) + " bytes of bits for " + to_string(n) + " cells");
  if (n % 8 != 0 && (m.bits.back() >> (n % 8)) != 0) reject(msg, "bits set past the last cell");
  return n;
}

std::size_t validate(const DeliveredMap& m, const MessageBounds& b) {
  constexpr const char* msg = "delivered map";
  check_robot(msg, m.robot, b);
  check_step(msg, m.step, b);
  // h = 10^(P/20) for a power within the message bound.
  if (!(m.amplitude > 0.0 && m.amplitude <= std::pow(10.0, kMaxMessagePowerDb / 20.0)))
    reject(msg, "amplitude " + std::to_string(m.amplitude) + " is not a positive finite channel amplitude");
  check_poses(msg, m.poses, m.step, b);
  const std::size_t n = validate_runs(m.cells, b.cells);
  if (m.soft.size() != n) reject(msg, to_string(m.soft.size()) + " soft values for " + to_string(n) + " cells");
  for (float z : m.soft)
    if (!std::isfinite(z)) reject(msg, "a non-finite soft value");
  return n;
}

void validate(const LinkReport& m, const MessageBounds& b) {
  constexpr const char* msg = "link report";
  check_robot(msg, m.robot, b);
  check_step(msg, m.step, b);
  check_cell(msg, "cell", m.cell, b);
  check_power(msg, m.power_db);
}

std::size_t validate(const Transmission& m, const MessageBounds& b) {
  constexpr const char* msg = "transmission";
  validate(m.report, b);
  if (m.report.kept != m.delivered.has_value())
    reject(msg, m.report.kept ? "a kept transmission without its map" : "a map with a transmission that was not kept");
  if (!m.delivered) return 0;
  const DeliveredMap& d = *m.delivered;
  if (d.robot != m.report.robot || d.step != m.report.step)
    reject(msg, "the map of robot " + to_string(d.robot) + ", step " + to_string(d.step) + " with the report of robot " +
                    to_string(m.report.robot) + ", step " + to_string(m.report.step));
  return validate(d, b);  // that it fits the robot's history is the base station's to check
}

void validate(const ChannelSurvey& m, const MessageBounds& b) {
  constexpr const char* msg = "channel survey";
  if (m.cells.size() != m.power_db.size())
    reject(msg, to_string(m.cells.size()) + " cells but " + to_string(m.power_db.size()) + " powers");
  if (m.cells.size() > b.cells) reject(msg, "more cells than the grid has");
  for (auto c : m.cells) check_cell(msg, "cell", c, b);
  for (double p : m.power_db) check_power(msg, p);
  std::vector<std::uint32_t> sorted = m.cells;
  std::sort(sorted.begin(), sorted.end());
  if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) reject(msg, "a cell listed twice");
}

void validate(const StepStatus& m, const MessageBounds& b) {
  constexpr const char* msg = "step status";
  check_step(msg, m.step, b);
  check_fraction(msg, "error_bound", m.error_bound);
  check_fraction(msg, "empirical_error", m.empirical_error);
  if (m.robots_connected > b.robots)
    reject(msg, to_string(m.robots_connected) + " robots connected of " + to_string(b.robots));
  check_robot_list(msg, "lost_robots", m.lost_robots, b);
}

}  // namespace cas
