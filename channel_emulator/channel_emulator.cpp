#include "channel_emulator.hpp"

#include <cmath>

#include "cas/rng.hpp"

namespace cas {

ChannelEmulator::ChannelEmulator(const Scenario& s)
    : scenario_(s), grid_(s.workspace), field_(s, grid_), link_(s.channel), bounds_(MessageBounds::of(s)) {}

ChannelSurvey ChannelEmulator::survey() const {
  ChannelSurvey out;
  out.cells = survey_cells(grid_, scenario_.assessment.prior_fraction, scenario_.seed);
  for (Cell c : out.cells) out.power_db.push_back(field_.power_db(c));
  return out;
}

ChannelEmulator::Outcome ChannelEmulator::transmit(const DecisionMap& m) const {
  const std::size_t n = validate(m, bounds_);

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
