// The analysis pair search: every pair within a reach through a cell list
// with the Lees-Edwards row shift, O(N) per frame, or the O(N^2) loop the
// tests compare it with. Internal to host/analysis.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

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
  std::vector<int> start(static_cast<std::size_t>(ncx) * ncy + 1, 0), order(n);
  std::vector<int> cell_of(n);
  for (int i = 0; i < n; ++i) {
    cell_of[i] = cell_y(y[i]) * ncx + cell_x(x[i]);
    ++start[cell_of[i] + 1];
  }
  for (std::size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int i = 0; i < n; ++i) order[fill[cell_of[i]]++] = i;
  }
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
      for (int s = start[c]; s < start[c + 1]; ++s)
        if (order[s] > i) visit(i, order[s]);
  }
}

}  // namespace spheroshear::analysis_detail
