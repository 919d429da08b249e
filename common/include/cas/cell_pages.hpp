// Per-cell values of one planner on the pages of cells it touches: a page
// of kPage consecutive cells is made, filled with the default value, on its
// first use. As fast as a grid-sized array (two loads), with memory for the
// region a robot works in only: on a 10^6-cell grid a grid-sized array per
// robot and per quantity costs tens of MB a robot.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace cas {

template <class T>
class CellPages {
 public:
  static constexpr int kPageBits = 10;
  static constexpr std::size_t kPage = std::size_t{1} << kPageBits;

  CellPages() = default;
  // Cells 0 .. cells - 1, each `fill` until written.
  CellPages(std::size_t cells, T fill) : fill_(fill), pages_((cells + kPage - 1) / kPage) {}

  T& operator[](std::uint32_t c) {
    auto& page = pages_[c >> kPageBits];
    if (!page) {
      page = std::make_unique<T[]>(kPage);
      std::fill(page.get(), page.get() + kPage, fill_);
    }
    return page[c & (kPage - 1)];
  }
  // Every cell back to `fill` (the pages are released).
  void reset() {
    for (auto& page : pages_) page.reset();
  }
  std::size_t pages_made() const {
    return static_cast<std::size_t>(std::count_if(pages_.begin(), pages_.end(), [](const auto& p) { return p != nullptr; }));
  }

 private:
  T fill_{};
  std::vector<std::unique_ptr<T[]>> pages_;
};

}  // namespace cas
