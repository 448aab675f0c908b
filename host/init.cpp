#include "host/init.hpp"

#include <cmath>
#include <numbers>
#include <sstream>
#include <vector>

#include "host/errors.hpp"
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

void place_random(SystemLayout& L, const Scene& scene) {
  ParticleState& s = L.state;
  const int n = s.size();
  std::mt19937_64 rng(scene.system.seed);
  // Spines can only cross when centres are closer than A_i + A_j, so a grid
  // with cells of side 2 A_max finds every candidate in the 3 x 3 block.
  double amax = 0;
  for (int i = 0; i < n; ++i) amax = std::max(amax, s.half_length[i]);
  const bool check = amax > 0;
  const double cell = std::max(2 * amax, 1e-9);
  const int ncx = std::max(1, static_cast<int>(L.lx / cell));
  const int ncy = std::max(1, static_cast<int>(L.ly / cell));
  std::vector<std::vector<int>> cells(static_cast<std::size_t>(ncx) * ncy);
  const LeesEdwardsBox box = LeesEdwardsBox::make(L.lx, L.ly, 0.0);
  const bool small_grid = ncx < 3 || ncy < 3;
  for (int i = 0; i < n; ++i) {
    bool placed = false;
    for (std::int64_t attempt = 0; attempt < scene.initial.max_attempts && !placed; ++attempt) {
      const double x = uniform01(rng) * L.lx;
      const double y = uniform01(rng) * L.ly;
      const double theta = (uniform01(rng) * 2 - 1) * std::numbers::pi;
      const double ux = std::cos(theta), uy = std::sin(theta);
      bool ok = true;
      if (check) {
        const int cx = std::min(ncx - 1, static_cast<int>(x / L.lx * ncx));
        const int cy = std::min(ncy - 1, static_cast<int>(y / L.ly * ncy));
        auto test = [&](int j) {
          double dx = x - s.x[j], dy = y - s.y[j];
          box.min_image<false>(dx, dy);
          const SpineClosest c =
              spine_closest(dx, dy, ux, uy, s.half_length[i], s.ux[j], s.uy[j], s.half_length[j]);
          return !(c.branch == kBranchCrossing || c.r2 == 0);
        };
        if (small_grid) {
          for (int j = 0; j < i && ok; ++j) ok = test(j);
        } else {
          for (int ddy = -1; ddy <= 1 && ok; ++ddy)
            for (int ddx = -1; ddx <= 1 && ok; ++ddx) {
              const int c = ((cy + ddy + ncy) % ncy) * ncx + (cx + ddx + ncx) % ncx;
              for (int j : cells[c])
                if (!(ok = test(j))) break;
            }
        }
      }
      if (!ok) continue;
      s.x[i] = x;
      s.y[i] = y;
      s.theta[i] = theta;
      s.ux[i] = ux;
      s.uy[i] = uy;
      if (check) {
        const int cx = std::min(ncx - 1, static_cast<int>(x / L.lx * ncx));
        const int cy = std::min(ncy - 1, static_cast<int>(y / L.ly * ncy));
        cells[static_cast<std::size_t>(cy) * ncx + cx].push_back(i);
      }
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
