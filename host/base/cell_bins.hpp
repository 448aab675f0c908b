// The host's cell list: items grouped by cell with a counting sort.
//
// One owner for the binning that the engine's list build (particles by
// cell, by id within a cell), the analysis pair search and the spatial sort
// of the particle storage all need. The sort is stable in the order the
// items are visited, so the grouping is a function of the cells and of that
// order alone, never of how the work is scheduled. The cell geometry (how
// many cells, which cell a point is in) is kernels/neighbor.hpp's CellGrid
// and cell_coord, shared with the kernels that bin on the device.
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

namespace spheroshear {

struct CellBins {
  // Cell c holds items[start[c]] .. items[start[c + 1] - 1].
  std::vector<int> start;
  std::vector<int> items;

  // Groups `count` items into `ncell` cells: entry(k), k = 0 .. count-1,
  // returns {item, cell}, cell in [0, ncell). Within a cell the items keep
  // the order of k.
  template <class Entry>
  void fill(int ncell, int count, Entry&& entry) {
    start.assign(static_cast<std::size_t>(ncell) + 1, 0);
    for (int k = 0; k < count; ++k) ++start[static_cast<std::size_t>(entry(k).second) + 1];
    for (int c = 0; c < ncell; ++c) start[c + 1] += start[c];
    items.resize(static_cast<std::size_t>(count));
    next_.assign(start.begin(), start.end() - 1);
    for (int k = 0; k < count; ++k) {
      const std::pair<int, int> e = entry(k);
      items[next_[e.second]++] = e.first;
    }
  }

  int cells() const { return static_cast<int>(start.size()) - 1; }
  int begin(int c) const { return start[c]; }
  int end(int c) const { return start[c + 1]; }

 private:
  std::vector<int> next_;  // kept between fills: a rebuild allocates nothing new
};

}  // namespace spheroshear
