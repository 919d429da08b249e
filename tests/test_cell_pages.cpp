// CellPages (cell_pages.hpp): per-cell values on pages made at first use.
#include <gtest/gtest.h>

#include <limits>

#include "cas/cell_pages.hpp"

namespace cas {
namespace {

// Unwritten cells read the fill value, on made pages and on new ones; a write
// stays; only the pages touched are made; the last page of a grid whose size
// is not a multiple of the page is whole; reset() brings every cell back.
TEST(CellPages, ReadsTheFillUntilWrittenAndMakesOnlyTouchedPages) {
  constexpr std::size_t kPage = CellPages<double>::kPage;
  const std::size_t cells = 3 * kPage + 7;
  CellPages<double> v(cells, std::numeric_limits<double>::infinity());
  EXPECT_EQ(v.pages_made(), 0u);
  EXPECT_EQ(v[5], std::numeric_limits<double>::infinity());
  v[5] = 2.5;
  EXPECT_EQ(v[5], 2.5);
  EXPECT_EQ(v[kPage - 1], std::numeric_limits<double>::infinity());  // the same page, unwritten
  EXPECT_EQ(v.pages_made(), 1u);
  v[static_cast<std::uint32_t>(cells - 1)] = -1.0;  // the partial last page
  EXPECT_EQ(v[static_cast<std::uint32_t>(cells - 1)], -1.0);
  EXPECT_EQ(v[static_cast<std::uint32_t>(3 * kPage)], std::numeric_limits<double>::infinity());
  EXPECT_EQ(v.pages_made(), 2u);
  EXPECT_EQ(v[5], 2.5);
  v.reset();
  EXPECT_EQ(v.pages_made(), 0u);
  EXPECT_EQ(v[5], std::numeric_limits<double>::infinity());
  CellPages<std::uint32_t> stamps(1, 7);  // a grid of one cell: one page
  EXPECT_EQ(stamps[0], 7u);
  EXPECT_EQ(stamps.pages_made(), 1u);
}

}  // namespace
}  // namespace cas
