// cas/point_buckets.hpp: the k-nearest search shared by the channel
// predictor and the Vecchia likelihood, against a brute-force reference.
#include "cas/point_buckets.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "cas/rng.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

// nearest()'s answer as the brute-force reference's type.
std::vector<std::size_t> ids(const std::vector<std::uint32_t>& got) { return {got.begin(), got.end()}; }

TEST(PointBuckets, MatchesBruteForceWithTiesOnCellCentres) {
  // 30 x 20 m in buckets of 2 m; points on a 0.5 m lattice, many at equal
  // distances from a lattice query: ties go to the smaller id.
  PointBuckets b(2.0, 15, 10);
  std::vector<Point2> pos;
  Rng rng(5, Purpose::sensing);
  for (int i = 0; i < 400; ++i) {
    const Point2 p{0.25 + 0.5 * static_cast<int>(rng.uniform() * 60), 0.25 + 0.5 * static_cast<int>(rng.uniform() * 40)};
    b.add(static_cast<std::uint32_t>(pos.size()), p);
    pos.push_back(p);
  }
  std::vector<std::uint32_t> got;
  for (const Point2 q : {Point2{0.25, 0.25}, Point2{15.25, 10.25}, Point2{29.75, 19.75}, Point2{7.3, 18.1}})
    for (std::size_t k : {std::size_t{1}, std::size_t{8}, std::size_t{24}, std::size_t{400}, std::size_t{500}}) {
      b.nearest(q, k, pos, got);
      EXPECT_EQ(ids(got), test::k_nearest(pos, q, k)) << "q = (" << q[0] << ", " << q[1] << "), k = " << k;
    }
}

TEST(PointBuckets, PointsAndQueriesBeyondTheExtentUseTheEdgeBuckets) {
  PointBuckets b(1.0, 4, 4);
  const std::vector<Point2> pos{{4.0, 4.0}, {-0.5, 2.0}, {2.0, 9.0}, {0.5, 0.5}};
  for (std::uint32_t id = 0; id < pos.size(); ++id) b.add(id, pos[id]);
  std::vector<std::uint32_t> got;
  for (const Point2 q : {Point2{-3.0, -3.0}, Point2{10.0, 10.0}, Point2{2.0, 2.0}}) {
    b.nearest(q, 3, pos, got);
    EXPECT_EQ(ids(got), test::k_nearest(pos, q, 3));
  }
}

TEST(PointBuckets, EmptyAndZero) {
  PointBuckets b(1.0, 2, 2);
  std::vector<std::uint32_t> got{7};
  b.nearest({0.5, 0.5}, 3, {}, got);
  EXPECT_TRUE(got.empty());
  const std::vector<Point2> pos{{0.5, 0.5}};
  b.add(0, pos[0]);
  b.nearest({0.5, 0.5}, 0, pos, got);
  EXPECT_TRUE(got.empty());
  EXPECT_THROW(PointBuckets(0.0, 1, 1), std::invalid_argument);
  EXPECT_THROW(PointBuckets(1.0, 0, 1), std::invalid_argument);
}

}  // namespace
}  // namespace cas
