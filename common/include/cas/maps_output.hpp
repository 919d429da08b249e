// Which runs write maps.csv and field.csv (the per-cell files behind the
// figures) when not told: those of at most kMapsMaxCells cells, about 36 MB
// of CSV. Larger runs write them only when asked (cas_sim --maps).
#pragma once

#include <cstddef>

#include "cas/config.hpp"
#include "cas/grid.hpp"

namespace cas {

constexpr std::size_t kMapsMaxCells = 400000;

// A workspace of `cells` cells (a double: the resource estimate counts cells
// before the grid is known to fit an int).
constexpr bool maps_by_default(double cells) { return cells <= static_cast<double>(kMapsMaxCells); }
inline bool maps_by_default(const Scenario& s) { return maps_by_default(static_cast<double>(Grid(s.workspace).size())); }

}  // namespace cas
