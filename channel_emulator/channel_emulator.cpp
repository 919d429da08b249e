#include "channel_emulator.hpp"

#include <cmath>

#include "cas/rng.hpp"

namespace cas {

std::size_t validate_runs(const std::vector<CellRun>& runs, const Grid& grid) {
  std::size_t total = 0;
  std::uint64_t prev_end = 0;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const auto& r = runs[i];
    const std::uint64_t end = std::uint64_t{r.start} + r.length;
    if (r.length == 0) throw InvalidMessage("cell run " + std::to_string(i) + " is empty");
    if (end > grid.size())
      throw InvalidMessage("cell run " + std::to_string(i) + " [" + std::to_string(r.start) + ", " +
                           std::to_string(end) + ") is outside the grid of " + std::to_string(grid.size()) + " cells");
    if (i > 0 && r.start <= prev_end)
      throw InvalidMessage("cell runs are not sorted and separated at run " + std::to_string(i));
    prev_end = end;
    total += r.length;
  }
  return total;
}

ChannelEmulator::ChannelEmulator(const Scenario& s)
    : scenario_(s), grid_(s.workspace), field_(s, grid_), link_(s.channel) {}

ChannelSurvey ChannelEmulator::survey() const {
  ChannelSurvey out;
  out.cells = survey_cells(grid_, scenario_.assessment.prior_fraction, scenario_.seed);
  for (Cell c : out.cells) out.power_db.push_back(field_.power_db(c));
  return out;
}

ChannelEmulator::Outcome ChannelEmulator::transmit(const DecisionMap& m) const {
  if (m.robot >= scenario_.robots.size())
    throw InvalidMessage("unknown robot " + std::to_string(m.robot) + " (the scenario has " +
                         std::to_string(scenario_.robots.size()) + ")");
  if (m.step < 1 || m.step > static_cast<std::uint32_t>(scenario_.steps))
    throw InvalidMessage("step " + std::to_string(m.step) + " outside 1.." + std::to_string(scenario_.steps));
  if (m.poses.empty()) throw InvalidMessage("decision map without a pose");
  for (Cell p : m.poses)
    if (!grid_.valid(p)) throw InvalidMessage("pose cell " + std::to_string(p) + " outside the grid");
  const std::size_t n = validate_runs(m.cells, grid_);
  if (m.bits.size() != (n + 7) / 8)
    throw InvalidMessage("decision map has " + std::to_string(m.bits.size()) + " bytes of bits for " +
                         std::to_string(n) + " cells");

  Outcome out;
  const Cell at = m.poses.back();
  const double p_db = field_.power_db(at);
  out.report = {m.robot, m.step, at, p_db, link_.kept(p_db)};
  if (!out.report.kept) return out;

  // Eq. 2: z = sqrt(P) u + w, u in {-1, +1}, one w ~ N(0, sigma_th^2) per bit.
  DeliveredMap d;
  d.robot = m.robot;
  d.step = m.step;
  d.amplitude = LinkModel::amplitude(p_db);
  d.poses = m.poses;
  d.cells = m.cells;
  d.soft.resize(n);
  Rng rng(scenario_.seed, Purpose::receiver, m.robot, m.step);
  const double sigma = link_.noise_std();
  for (std::size_t j = 0; j < n; ++j) {
    const double u = (m.bits[j >> 3] >> (j & 7)) & 1u ? 1.0 : -1.0;
    d.soft[j] = static_cast<float>(d.amplitude * u + sigma * rng.normal());
  }
  out.delivered = std::move(d);
  return out;
}

}  // namespace cas
