// Square buckets of point ids for a k-nearest search: the one search behind
// the channel predictor's local kriging (its K nearest samples) and the
// Vecchia likelihood's conditioning sets (the m nearest earlier samples).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "cas/config.hpp"

namespace cas {

class PointBuckets {
 public:
  // One bucket of 1 m (replace it before use).
  PointBuckets() = default;
  // nbx x nby buckets of side `bucket_m` (> 0) from the origin; nbx, nby >= 1.
  PointBuckets(double bucket_m, int nbx, int nby);

  // Files `id` under the bucket of `p`; a point beyond the buckets' extent
  // goes to the nearest edge bucket.
  void add(std::uint32_t id, const Point2& p);

  // The min(k, added) ids nearest to `q`, nearest first, in `out`; `pos[id]`
  // is each added id's position. Ties: equal squared distances in ascending
  // id order (the order is that of the pairs (squared distance, id)). Rings
  // of buckets around q's bucket are scanned until the k-th nearest so far is
  // no farther than the next ring can be (r bucket sides).
  void nearest(const Point2& q, std::size_t k, const std::vector<Point2>& pos, std::vector<std::uint32_t>& out) const;

 private:
  int bucket_x(double x) const;
  int bucket_y(double y) const;

  double bucket_m_ = 1;
  int nbx_ = 1, nby_ = 1;
  std::vector<std::vector<std::uint32_t>> buckets_ = std::vector<std::vector<std::uint32_t>>(1);
};

}  // namespace cas
