#include "host/setup/init.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <vector>

#include "host/base/errors.hpp"
#include "kernels/box.hpp"
#include "kernels/geometry.hpp"

namespace spheroshear {

SystemLayout make_layout(const Scene& scene) {
  const SystemSpec& sys = scene.system;
  SystemLayout L;
  const int n = static_cast<int>(sys.n);
  L.small = shape_constants(0.5, sys.asphericity);
  L.big = sys.dispersity == Dispersity::Bidisperse ? shape_constants(0.5 * sys.size_ratio, sys.asphericity)
                                                   : L.small;
  L.state.resize(n);
  for (int i = 0; i < n; ++i) {
    const bool big = sys.dispersity == Dispersity::Bidisperse && (i % 2 == 1);
    const ShapeConstants& c = big ? L.big : L.small;
    L.state.type_id[i] = big ? 1 : 0;
    L.state.radius[i] = c.radius;
    L.state.half_length[i] = c.half_length;
    L.state.inv_inertia[i] = 1.0 / c.inertia;
    L.state.ux[i] = 1;
    L.total_area += c.area;
  }
  if (sys.box) {
    L.lx = (*sys.box)[0];
    L.ly = (*sys.box)[1];
  } else {
    const double area = L.total_area / *sys.packing_fraction;
    L.ly = std::sqrt(area / sys.aspect_ratio_xy);
    L.lx = area / L.ly;
  }
  return L;
}

namespace {

// Cells along a side of `length`, each >= reach: at least 1, at most 1024
// (larger cells are still correct, only slower). Without the cap a tiny
// reach (disks place with reach 1e-9) overflowed the cast to int, which is
// undefined behaviour (UBSan, scripts/run-sanitize), and alpha = 0.01 rods
// asked for ~16 million cells.
int cells_along(double length, double reach) {
  const double c = std::floor(length / reach);
  if (!(c >= 1)) return 1;
  return c >= 1024 ? 1024 : static_cast<int>(c);
}

}  // namespace

PlacementGrid::PlacementGrid(double lx, double ly, double reach) : lx_(lx), ly_(ly) {
  const int ncx = cells_along(lx, reach), ncy = cells_along(ly, reach);
  // all_pairs stays false: a side with fewer than three cells is visited
  // whole by the offsets below, the other side still cell by cell.
  grid_ = CellGrid{ncx, ncy, static_cast<double>(ncx), static_cast<double>(ncy), reach, false};
  lo_x_ = ncx >= 3 ? -1 : 0;
  hi_x_ = ncx >= 2 ? 1 : 0;
  lo_y_ = ncy >= 3 ? -1 : 0;
  hi_y_ = ncy >= 2 ? 1 : 0;
  cells_.resize(static_cast<std::size_t>(ncx) * ncy);
}

int PlacementGrid::cell_of(double x, double y) const {
  // On the fractions x / lx and y / ly: x / lx * ncx is how placement has
  // always binned, and x * (ncx / lx) can round into the next cell at a
  // cell edge. cell_coord's clamp absorbs rounding at lx, ly (points are
  // wrapped into the box).
  return cell_coord(y / ly_, grid_.inv_wy, grid_.ncy) * grid_.ncx +
         cell_coord(x / lx_, grid_.inv_wx, grid_.ncx);
}

void PlacementGrid::erase(int i, double x, double y) {
  std::vector<int>& c = cells_[cell_of(x, y)];
  c.erase(std::find(c.begin(), c.end(), i));
}

void place_random(SystemLayout& L, const Scene& scene) {
  ParticleState& s = L.state;
  const int n = s.size();
  std::mt19937_64 rng(scene.system.seed);
  // Spines can only cross when centres are closer than A_i + A_j <= 2 A_max.
  double amax = 0;
  for (int i = 0; i < n; ++i) amax = std::max(amax, s.half_length[i]);
  const bool check = amax > 0;
  PlacementGrid grid(L.lx, L.ly, std::max(2 * amax, 1e-9));
  const LeesEdwardsBox box = LeesEdwardsBox::make(L.lx, L.ly, 0.0);
  for (int i = 0; i < n; ++i) {
    bool placed = false;
    for (std::int64_t attempt = 0; attempt < scene.initial.max_attempts && !placed; ++attempt) {
      const double x = uniform01(rng) * L.lx;
      const double y = uniform01(rng) * L.ly;
      const double theta = (uniform01(rng) * 2 - 1) * std::numbers::pi;
      const double ux = std::cos(theta), uy = std::sin(theta);
      const bool ok = !check || grid.visit(x, y, [&](int j) {
        double dx = x - s.x[j], dy = y - s.y[j];
        box.min_image<false>(dx, dy);
        const SpineClosest c =
            spine_closest(dx, dy, ux, uy, s.half_length[i], s.ux[j], s.uy[j], s.half_length[j]);
        return !(c.branch == kBranchCrossing || c.r2 == 0);
      });
      if (!ok) continue;
      s.x[i] = x;
      s.y[i] = y;
      s.theta[i] = theta;
      s.ux[i] = ux;
      s.uy[i] = uy;
      if (check) grid.insert(i, x, y);
      placed = true;
    }
    if (!placed) {
      std::ostringstream msg;
      msg << "system.packing_fraction";
      if (scene.system.packing_fraction) msg << " = " << *scene.system.packing_fraction;
      msg << ": random placement could not place particle " << i << " of " << n << " after "
          << scene.initial.max_attempts
          << " attempts (spines must not cross); lower the packing fraction or raise "
             "initial.max_attempts";
      throw InputError(msg.str());
    }
  }
}

}  // namespace spheroshear
