// The ground truth of a run: where the targets are. A pure function of the
// scenario and its seed, so every process that simulates a sensor or scores
// the result computes the same world.
#pragma once

#include <cstdint>
#include <vector>

#include "cas/config.hpp"
#include "cas/grid.hpp"

namespace cas {

// One byte per cell, 1 = target. Explicit positions if given, else i.i.d.
// Bernoulli(density) per cell in index order.
std::vector<std::uint8_t> make_targets(const Scenario& s, const Grid& grid);

// The start cell of every robot.
std::vector<Cell> start_cells(const Scenario& s, const Grid& grid);

}  // namespace cas
