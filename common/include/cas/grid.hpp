// Grid geometry of the discretised workspace (DESIGN.md section 1).
// Cell (ix, iy) has centre ((ix + 1/2) h, (iy + 1/2) h); its linear index is
// iy * nx + ix. Positions of robots are cells.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include "cas/config.hpp"

namespace cas {

using Cell = std::uint32_t;

// A relative cell offset with its centre distance in metres.
struct Offset {
  int dx = 0;
  int dy = 0;
  double distance_m = 0.0;
};

class Grid {
 public:
  Grid(int nx, int ny, double cell_m) : nx_(nx), ny_(ny), cell_m_(cell_m) {}
  explicit Grid(const WorkspaceConfig& w)
      : Grid(static_cast<int>(std::lround(w.width_m / w.cell_m)),
             static_cast<int>(std::lround(w.height_m / w.cell_m)), w.cell_m) {}

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  std::size_t size() const { return static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_); }
  double cell_m() const { return cell_m_; }
  double cell_area_m2() const { return cell_m_ * cell_m_; }

  Cell index(int ix, int iy) const { return static_cast<Cell>(iy) * static_cast<Cell>(nx_) + static_cast<Cell>(ix); }
  int ix(Cell c) const { return static_cast<int>(c % static_cast<Cell>(nx_)); }
  int iy(Cell c) const { return static_cast<int>(c / static_cast<Cell>(nx_)); }
  bool contains(int ix, int iy) const { return ix >= 0 && iy >= 0 && ix < nx_ && iy < ny_; }
  bool valid(Cell c) const { return c < size(); }

  Point2 centre(Cell c) const { return {(ix(c) + 0.5) * cell_m_, (iy(c) + 0.5) * cell_m_}; }
  // The cell containing a point, if the point is inside the workspace.
  std::optional<Cell> cell_at(const Point2& p) const {
    const double x = std::floor(p[0] / cell_m_), y = std::floor(p[1] / cell_m_);
    // Compared as doubles before any cast (NaN fails both tests).
    if (!(x >= 0 && y >= 0 && x < nx_ && y < ny_)) return std::nullopt;
    return index(static_cast<int>(x), static_cast<int>(y));
  }
  double distance_m(Cell a, Cell b) const {
    const double dx = (ix(a) - ix(b)) * cell_m_, dy = (iy(a) - iy(b)) * cell_m_;
    return std::sqrt(dx * dx + dy * dy);
  }

  // Offsets whose centre distance is < radius_m (strict) or <= radius_m
  // (inclusive), in row-major order (dy, then dx): the fixed order that every
  // loop over a disk uses, so results never depend on iteration order.
  std::vector<Offset> disk(double radius_m, bool inclusive) const {
    std::vector<Offset> out;
    // No offset of a disk larger than the grid can be used (every caller
    // keeps only offsets inside the grid), so the scan stops at nx + ny cells:
    // an exact result, and no overflow in the cast for any radius.
    const double reach = std::ceil(radius_m / cell_m_);
    if (!(reach >= 0)) return out;  // NaN or negative radius: an empty disk
    const int r = static_cast<int>(std::min(reach, static_cast<double>(nx_) + ny_)) + 1;
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        const double d = std::sqrt(double(dx) * dx + double(dy) * dy) * cell_m_;
        // A relative tolerance keeps exact multiples (2.0 m at 0.5 m cells) in.
        const bool in = inclusive ? d <= radius_m * (1 + 1e-12) : d < radius_m * (1 - 1e-12);
        if (in) out.push_back({dx, dy, d});
      }
    return out;
  }

 private:
  int nx_, ny_;
  double cell_m_;
};

}  // namespace cas
