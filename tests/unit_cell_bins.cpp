// The host cell list against a plain sort: every item once, in its cell,
// in visiting order within a cell; empty cells and a refill with fewer items.
#include "host/base/cell_bins.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <utility>
#include <vector>

namespace spheroshear {
namespace {

TEST(CellBins, GroupsByCellStableInVisitingOrder) {
  std::mt19937 rng(7);
  const int ncell = 13, n = 500;
  std::vector<int> cell(n), order(n);
  for (int i = 0; i < n; ++i) cell[i] = static_cast<int>(rng() % ncell);
  for (int k = 0; k < n; ++k) order[k] = n - 1 - k;  // visit in reverse id order
  CellBins bins;
  bins.fill(ncell, n, [&](int k) { return std::pair{order[k], cell[order[k]]}; });
  ASSERT_EQ(bins.cells(), ncell);
  // The reference: a stable sort of the visiting order by cell.
  std::vector<int> want = order;
  std::stable_sort(want.begin(), want.end(), [&](int a, int b) { return cell[a] < cell[b]; });
  EXPECT_EQ(bins.items, want);
  for (int c = 0; c < ncell; ++c)
    for (int s = bins.begin(c); s < bins.end(c); ++s) EXPECT_EQ(cell[bins.items[s]], c);
  EXPECT_EQ(bins.end(ncell - 1), n);
}

TEST(CellBins, RefillForgetsTheOldItemsAndKeepsEmptyCells) {
  CellBins bins;
  bins.fill(4, 3, [](int k) { return std::pair{k, 3}; });
  bins.fill(6, 2, [](int k) { return std::pair{10 + k, k == 0 ? 5 : 1}; });
  EXPECT_EQ(bins.cells(), 6);
  EXPECT_EQ(bins.items, (std::vector<int>{11, 10}));
  EXPECT_EQ(bins.start, (std::vector<int>{0, 0, 1, 1, 1, 1, 2}));
}

}  // namespace
}  // namespace spheroshear
