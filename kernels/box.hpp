// Lees-Edwards box: the one value type that owns minimum image and wrapping.
//
// Box [0, lx) x [0, ly), periodic in x; the image of a point at y + ly sits at
// x + offset with offset = gamma * ly, gamma the strain coordinate kept in
// (-lx/2ly, lx/2ly] by the host (host/engine/engine_data.hpp gamma_of wraps
// it, and the step forces a neighbor rebuild when it does). Passed to kernels by value. Callers guarantee that every
// interaction range is below min(lx, ly)/2 so the minimum image is unique.
#pragma once

#include <cmath>

#include "kernels/portability.hpp"

namespace spheroshear {

SPH_DECLARE_TARGET

struct LeesEdwardsBox {
  double lx = 1, ly = 1;
  double inv_lx = 1, inv_ly = 1;
  double offset = 0;  // gamma * ly

  static SPH_FN LeesEdwardsBox make(double lx_, double ly_, double gamma) {
    LeesEdwardsBox b;
    b.lx = lx_;
    b.ly = ly_;
    b.inv_lx = 1.0 / lx_;
    b.inv_ly = 1.0 / ly_;
    b.offset = gamma * ly_;
    return b;
  }

  // Minimum-image separation r_i - r_j. floor(v + 0.5) rather than nearbyint
  // so the loop vectorises and the result does not depend on the rounding mode.
  template <bool Sheared = true>
  SPH_FN void min_image(double& dx, double& dy) const {
    const double k = std::floor(dy * inv_ly + 0.5);
    dy -= k * ly;
    if constexpr (Sheared) dx -= k * offset;
    dx -= lx * std::floor(dx * inv_lx + 0.5);
  }

  // Maps a point to its image in [0, lx) x [0, ly); crossing y = 0 or
  // y = ly moves x by the offset. A point already inside keeps its bits
  // (k = 0 by a select, not by floor(y / ly), which for y = nextafter(ly, 0)
  // can round to 1). After the fold, rounding can leave y = -tiny (a
  // denormal y, or y * inv_ly just below an integer) or y = ly: one image
  // more is taken; the same for x. Selects, no data-dependent jumps, so the
  // integrator's loop still vectorises.
  SPH_FN void wrap(double& x, double& y) const {
    const double k = (y >= 0 && y < ly) ? 0.0 : std::floor(y * inv_ly);
    y -= k * ly;
    x -= k * offset;
    if (y < 0) {
      y += ly;
      x += offset;
    }
    if (y >= ly) {
      y -= ly;
      x -= offset;
    }
    const double kx = (x >= 0 && x < lx) ? 0.0 : std::floor(x * inv_lx);
    x -= kx * lx;
    if (x < 0) x += lx;
    if (x >= lx) x -= lx;
  }
};

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
