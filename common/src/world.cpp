#include "cas/world.hpp"

#include <stdexcept>

#include "cas/rng.hpp"

namespace cas {

std::vector<std::uint8_t> make_targets(const Scenario& s, const Grid& grid) {
  std::vector<std::uint8_t> t(grid.size(), 0);
  if (!s.targets.positions_m.empty()) {
    for (const auto& p : s.targets.positions_m) {
      const auto c = grid.cell_at(p);
      if (!c) throw std::invalid_argument("target outside the workspace");
      t[*c] = 1;
    }
    return t;
  }
  Rng rng(s.seed, Purpose::targets);
  for (auto& v : t) v = rng.uniform() < s.targets.density ? 1 : 0;
  return t;
}

std::vector<Cell> start_cells(const Scenario& s, const Grid& grid) {
  std::vector<Cell> out;
  for (const auto& r : s.robots) {
    const auto c = grid.cell_at(r.start_m);
    if (!c) throw std::invalid_argument("robot starts outside the workspace");
    out.push_back(*c);
  }
  return out;
}

}  // namespace cas
