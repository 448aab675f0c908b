// The analysis pair search: every pair within a reach through a cell list
// with the Lees-Edwards row shift, O(N) per frame, or the O(N^2) loop the
// tests compare it with. Internal to host/analysis.
#pragma once

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "host/base/cell_bins.hpp"
#include "kernels/box.hpp"

namespace spheroshear::analysis_detail {

// Calls f(i, j, dx, dy) once for every pair i < j whose minimum-image
// separation (dx, dy) = r_j - r_i has |dx| <= reach and |dy| <= reach.
// Requires reach <= min(lx, ly) / 2 so that the minimum image is unique.
template <class F>
void for_each_pair(const std::vector<double>& x, const std::vector<double>& y, const LeesEdwardsBox& box,
                   double reach, bool brute, F&& f) {
  const int n = static_cast<int>(x.size());
  auto visit = [&](int i, int j) {
    double dx = x[j] - x[i], dy = y[j] - y[i];
    box.min_image(dx, dy);
    if (std::abs(dx) <= reach && std::abs(dy) <= reach) f(i, j, dx, dy);
  };
  if (brute) {
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) visit(i, j);
    return;
  }
  // Cells of side >= reach / m; the image of row r reached across the y
  // boundary k times sits shifted by k * offset in x, so its column window
  // is shifted back by that much. Small grids may list a cell twice: the
  // candidate cells of each particle are deduplicated.
  constexpr int m = 3;
  const int ncx = std::max(1, static_cast<int>(std::floor(box.lx * m / reach)));
  const int ncy = std::max(1, static_cast<int>(std::floor(box.ly * m / reach)));
  const double cw = box.lx / ncx, ch = box.ly / ncy;
  auto cell_x = [&](double v) { return std::clamp(static_cast<int>(std::floor(v / cw)), 0, ncx - 1); };
  auto cell_y = [&](double v) { return std::clamp(static_cast<int>(std::floor(v / ch)), 0, ncy - 1); };
  // Within a cell the particles stay in index order, so the pairs reach f
  // in an order that depends on the positions alone.
  CellBins bins;
  bins.fill(ncx * ncy, n, [&](int i) { return std::pair{i, cell_y(y[i]) * ncx + cell_x(x[i])}; });
  auto floordiv = [](int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); };
  std::vector<int> cells;
  for (int i = 0; i < n; ++i) {
    cells.clear();
    const int cyi = cell_y(y[i]);
    for (int dr = -m; dr <= m; ++dr) {
      const int r = cyi + dr;
      const int k = floordiv(r, ncy);
      const int rr = r - k * ncy;
      const double xc = x[i] - k * box.offset;
      const int c0 = static_cast<int>(std::floor((xc - reach) / cw));
      const int c1 = static_cast<int>(std::floor((xc + reach) / cw));
      if (c1 - c0 + 1 >= ncx) {
        for (int c = 0; c < ncx; ++c) cells.push_back(rr * ncx + c);
      } else {
        for (int c = c0; c <= c1; ++c) cells.push_back(rr * ncx + (c - floordiv(c, ncx) * ncx));
      }
    }
    std::sort(cells.begin(), cells.end());
    cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
    for (int c : cells)
      for (int s = bins.begin(c); s < bins.end(c); ++s)
        if (bins.items[s] > i) visit(i, bins.items[s]);
  }
}

}  // namespace spheroshear::analysis_detail
