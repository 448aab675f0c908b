// Initial configurations: particle sizes and box from the scene, and the
// paper's random placement (seed Sec. II): particles placed one by one at
// random positions and orientations, rejecting any placement whose spine
// would cross another's (cap overlaps are allowed). Also the pieces the
// ordered starts (host/setup/ordered.hpp) share with it: the seeded random numbers
// and the cell grid for neighbor queries while placing. Seeded and
// reproducible across compilers: the generator is std::mt19937_64 and its
// output is turned into doubles by this file, not by std:: distributions.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "host/engine/model.hpp"
#include "host/scene/scene.hpp"
#include "kernels/neighbor.hpp"  // CellGrid, cell_coord

namespace spheroshear {

struct SystemLayout {
  ParticleState state;  // sizes, types, inertia; positions zero
  double lx = 0, ly = 0;
  ShapeConstants small, big;
  double total_area = 0;
};

// Sizes (bidisperse: equal numbers, i even small, i odd big; R_s = 0.5,
// R_b = size_ratio R_s) and the box from packing_fraction or box.
SystemLayout make_layout(const Scene& scene);

// Fills positions and orientations at random. Throws InputError naming
// system.packing_fraction when a particle cannot be placed.
void place_random(SystemLayout& layout, const Scene& scene);

// Uniform double in [0, 1) from 53 random bits.
inline double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

// Centres binned in the periodic box [0, lx) x [0, ly) (no shear offset: the
// strain is zero while a start is built) in cells of side >= reach, so every
// stored centre within `reach` of a point is in the 3 x 3 block of cells
// around it. Boxes with fewer than three cells along a side visit each cell
// once, i.e. everything. The cell geometry is kernels/neighbor.hpp's
// CellGrid and cell_coord; the storage is a list per cell because placement
// queries between inserts and moves one rod at a time, which the counting
// sort of host/base/cell_bins.hpp would have to redo each time.
class PlacementGrid {
 public:
  PlacementGrid(double lx, double ly, double reach);
  void insert(int i, double x, double y) { cells_[cell_of(x, y)].push_back(i); }
  void erase(int i, double x, double y);
  // Calls f(j) for the stored j near (x, y) until f returns false; returns
  // whether every call returned true.
  template <class F>
  bool visit(double x, double y, F&& f) const {
    const int ncx = grid_.ncx, ncy = grid_.ncy;
    const int c = cell_of(x, y);
    const int cx = c % ncx, cy = c / ncx;
    for (int oy = lo_y_; oy <= hi_y_; ++oy)
      for (int ox = lo_x_; ox <= hi_x_; ++ox) {
        const int cell = ((cy + oy + ncy) % ncy) * ncx + (cx + ox + ncx) % ncx;
        for (int j : cells_[static_cast<std::size_t>(cell)])
          if (!f(j)) return false;
      }
    return true;
  }

 private:
  int cell_of(double x, double y) const;
  double lx_, ly_;
  // Cells of the fractions x / lx, y / ly: inv_wx = ncx, inv_wy = ncy.
  CellGrid grid_;
  // Offsets visited along each side: -1..1, or 0..1 with two cells, 0 with one.
  int lo_x_, hi_x_, lo_y_, hi_y_;
  std::vector<std::vector<int>> cells_;
};

}  // namespace spheroshear
