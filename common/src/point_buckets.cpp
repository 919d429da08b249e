#include "cas/point_buckets.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace cas {

PointBuckets::PointBuckets(double bucket_m, int nbx, int nby)
    : bucket_m_(bucket_m), nbx_(nbx), nby_(nby) {
  if (!(bucket_m > 0) || nbx < 1 || nby < 1)
    throw std::invalid_argument("PointBuckets: the bucket side must be positive and there must be a bucket");
  buckets_.assign(static_cast<std::size_t>(nbx_) * static_cast<std::size_t>(nby_), {});
}

// floor, then clamped: a point at or beyond the far edge falls in the last
// bucket, one below 0 in the first.
int PointBuckets::bucket_x(double x) const {
  return std::clamp(static_cast<int>(std::floor(x / bucket_m_)), 0, nbx_ - 1);
}
int PointBuckets::bucket_y(double y) const {
  return std::clamp(static_cast<int>(std::floor(y / bucket_m_)), 0, nby_ - 1);
}

void PointBuckets::add(std::uint32_t id, const Point2& p) {
  buckets_[static_cast<std::size_t>(bucket_y(p[1])) * nbx_ + bucket_x(p[0])].push_back(id);
}

void PointBuckets::nearest(const Point2& q, std::size_t k, const std::vector<Point2>& pos,
                           std::vector<std::uint32_t>& out) const {
  out.clear();
  if (k == 0) return;
  const int bx = bucket_x(q[0]), by = bucket_y(q[1]);
  std::vector<std::pair<double, std::uint32_t>> found;
  const int rmax = std::max(nbx_, nby_);
  for (int r = 0; r <= rmax; ++r) {
    // Ring r: the full top and bottom rows, the two end buckets of the others.
    for (int j = by - r; j <= by + r; ++j) {
      if (j < 0 || j >= nby_) continue;
      const bool edge_row = j == by - r || j == by + r;
      for (int i = bx - r; i <= bx + r; i += (edge_row || r == 0 ? 1 : 2 * r)) {
        if (i < 0 || i >= nbx_) continue;
        for (std::uint32_t id : buckets_[static_cast<std::size_t>(j) * nbx_ + i]) {
          const double dx = pos[id][0] - q[0], dy = pos[id][1] - q[1];
          found.emplace_back(dx * dx + dy * dy, id);
        }
      }
    }
    if (found.size() >= k) {
      // Only the k smallest pairs can be among the k nearest in the end.
      std::nth_element(found.begin(), found.begin() + static_cast<std::ptrdiff_t>(k - 1), found.end());
      found.resize(k);
      const double kth = std::max_element(found.begin(), found.end())->first;
      // Every point of ring r + 1 is at least r bucket sides away.
      if (kth <= (r * bucket_m_) * (r * bucket_m_)) break;
    }
  }
  std::sort(found.begin(), found.end());
  const std::size_t m = std::min(k, found.size());
  for (std::size_t a = 0; a < m; ++a) out.push_back(found[a].second);
}

}  // namespace cas
