// Lees-Edwards box: the one value type that owns minimum image and wrapping.
//
// Box [0, lx) x [0, ly), periodic in x; the image of a point at y + ly sits at
// x + offset with offset = gamma * ly, gamma the strain coordinate kept in
// (-lx/2ly, lx/2ly] by the host (host/engine/engine_data.hpp gamma_of wraps
// it, and the step forces a neighbor rebuild when it does). Passed to
// kernels by value. Callers guarantee that every interaction range is below
// min(lx, ly)/2 so the minimum image is unique.
#pragma once

#include <cmath>

#include "kernels/portability.hpp"
#include "kernels/simd.hpp"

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
  // V is double or a pack of doubles (kernels/simd.hpp: the same operations
  // lane by lane).
  template <bool Sheared = true, class V = double>
  SPH_FN void min_image(V& dx, V& dy) const {
    const V k = vfloor(dy * V(inv_ly) + V(0.5));
    dy = dy - k * V(ly);
    if constexpr (Sheared) dx = dx - k * V(offset);
    dx = dx - V(lx) * vfloor(dx * V(inv_lx) + V(0.5));
  }

  // The same for the separation of two wrapped points (each in the box, to
  // an ulp: the state the kernels see): then |dy| < ly and, after the
  // offset, |dx| < 1.5 lx, so one image at most each way, chosen by
  // compares instead of floor. For every pair within reach the result is
  // min_image's bit for bit: the same subtractions of ly, offset and lx; the
  // two can differ only where |dy| or |dx| is within an ulp of half the box,
  // far beyond any reach. The roofline probe uses it; the engine's pair
  // kernels keep min_image, measured as fast for the rod packs and faster
  // for the disks' vectorised loop (docs/performance.md).
  template <bool Sheared = true, class V = double>
  SPH_FN void min_image_wrapped(V& dx, V& dy) const {
    const auto up = dy > V(0.5 * ly), down = dy < V(-0.5 * ly);
    dy = select(up, dy - V(ly), select(down, dy + V(ly), dy));
    if constexpr (Sheared) dx = select(up, dx - V(offset), select(down, dx + V(offset), dx));
    const auto right = dx > V(0.5 * lx), left = dx < V(-0.5 * lx);
    dx = select(right, dx - V(lx), select(left, dx + V(lx), dx));
  }

  // Maps a point to its image in [0, lx) x [0, ly); crossing y = 0 or
  // y = ly moves x by the offset. The fold by y * inv_ly can round a point
  // just inside the far edge one image too far (y = -tiny, which y + ly
  // gives back exactly) or leave a tiny negative or denormal y below 0 or
  // at ly. Exact (the host: GSD frames, starts, the run loop) corrects the
  // image count before x moves, so a point inside keeps its bits and every
  // result is inside. The kernels' per-step fold (Exact = false) skips the
  // two corrections it does not need: a point within an ulp of an edge may
  // come out an ulp outside, which the kernels take as it is (cell_coord
  // clamps it, min_image folds it) and the next exact fold brings inside.
  // Selects only, so the integrator's loop still vectorises.
  template <bool Exact = true>
  SPH_FN void wrap(double& x, double& y) const {
    double k = std::floor(y * inv_ly);
    y -= k * ly;
    if constexpr (Exact) {
      if (y < 0) {
        y += ly;
        k -= 1;
      }
      if (y >= ly) {
        y -= ly;
        k += 1;
      }
      x -= k * offset;
    } else {
      x -= k * offset;
      if (y >= ly) {
        y -= ly;
        x -= offset;
      }
    }
    x -= lx * std::floor(x * inv_lx);
    if constexpr (Exact) {
      if (x < 0) x += lx;
    }
    if (x >= lx) x -= lx;
  }
};

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
