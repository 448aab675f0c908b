// Shortest distance between two spines in 2D, with the closest points.
//
// Spine i is c_i + s u_i, s in [-A_i, A_i]; spine j likewise with t. The
// caller passes d = c_i - c_j (minimum image). In 2D two segments either
// cross (distance 0) or reach their minimum with an endpoint involved, so:
//   1. crossing test from orientation signs (no division by parallelness);
//   2. otherwise the best of the four endpoint-to-segment projections;
//   3. exactly or nearly parallel spines whose projections overlap have a
//      segment of closest points: take the midpoint of the overlap (Pournin
//      et al., Granular Matter 7, 119 (2005); the paper's own rule). It is
//      symmetric in (i, j) and continuous under translation.
// Output: parameters s, t of the closest points and w = p_i - p_j, the chord
// from j's closest point to i's (|w| = r_ij). Flags say which branch ran.
// Alpha = 0 is A = 0: every branch reduces to s = t = 0 without division.
#pragma once

#include <cmath>

#include "kernels/portability.hpp"

namespace spheroshear {

SPH_DECLARE_TARGET

// |u_i x u_j| below this counts as parallel (relative angle < 1e-12 rad). The
// midpoint and the endpoint answer differ in r by at most angle * overlap.
constexpr double kParallelTolerance = 1e-12;

enum SpineBranch : int { kBranchEndpoint = 0, kBranchParallel = 1, kBranchCrossing = 2 };

struct SpineClosest {
  double s, t;    // parameters of the closest points on spines i and j
  double wx, wy;  // p_i - p_j
  double r2;      // |w|^2
  int branch;     // SpineBranch
};

SPH_FN double cross2(double ax, double ay, double bx, double by) { return ax * by - ay * bx; }
SPH_FN double clamp_abs(double v, double a) { return v < -a ? -a : (v > a ? a : v); }

SPH_FN SpineClosest spine_closest(double dx, double dy, double uix, double uiy, double ai,
                                  double ujx, double ujy, double aj) {
  SpineClosest out;
  const double uxu = cross2(uix, uiy, ujx, ujy);  // sin of the relative angle
  const double cj_d = cross2(ujx, ujy, dx, dy);   // side of c_i relative to j's line
  const double ci_d = cross2(uix, uiy, dx, dy);   // side of c_j relative to i's line (sign flipped)
  const double abs_uxu = std::fabs(uxu);

  // 1. Proper crossing: i's endpoints on opposite sides of j's line and vice versa.
  //    cross(u_j, d +- A_i u_i) = cj_d -+ A_i uxu; same for j's endpoints.
  if (std::fabs(cj_d) < ai * abs_uxu && std::fabs(ci_d) < aj * abs_uxu) {
    // d + s u_i lies on j's line: cross(u_j, d + s u_i) = 0.
    out.s = cj_d / uxu;
    out.t = dx * ujx + dy * ujy + out.s * (uix * ujx + uiy * ujy);
    out.wx = 0;
    out.wy = 0;
    out.r2 = 0;
    out.branch = kBranchCrossing;
    return out;
  }

  const double uiuj = uix * ujx + uiy * ujy;
  const double d_ui = dx * uix + dy * uiy;
  const double d_uj = dx * ujx + dy * ujy;

  // 3. Parallel with overlapping projections: midpoint of the overlap, in i's
  //    parameter. j's endpoints project onto i's axis at -d.u_i +- A_j |u_i.u_j|.
  if (abs_uxu <= kParallelTolerance) {
    const double half = aj * std::fabs(uiuj);
    const double lo = std::fmax(-d_ui - half, -ai);
    const double hi = std::fmin(-d_ui + half, ai);
    if (lo <= hi) {
      const double s = 0.5 * (lo + hi);
      const double t = clamp_abs(d_uj + s * uiuj, aj);
      out.s = s;
      out.t = t;
      out.wx = dx + s * uix - t * ujx;
      out.wy = dy + s * uiy - t * ujy;
      out.r2 = out.wx * out.wx + out.wy * out.wy;
      out.branch = kBranchParallel;
      return out;
    }
  }

  // 2. Four endpoint projections; ties go to the first candidate, in a fixed order.
  double best_s = 0, best_t = 0, best_r2 = 0;
  bool have = false;
  for (int e = 0; e < 4; ++e) {
    double s, t;
    if (e < 2) {  // endpoint of i projected onto j
      s = e == 0 ? -ai : ai;
      t = clamp_abs(d_uj + s * uiuj, aj);
    } else {  // endpoint of j projected onto i
      t = e == 2 ? -aj : aj;
      s = clamp_abs(t * uiuj - d_ui, ai);
    }
    const double wx = dx + s * uix - t * ujx;
    const double wy = dy + s * uiy - t * ujy;
    const double r2 = wx * wx + wy * wy;
    if (!have || r2 < best_r2) {
      have = true;
      best_s = s;
      best_t = t;
      best_r2 = r2;
    }
  }
  out.s = best_s;
  out.t = best_t;
  out.wx = dx + best_s * uix - best_t * ujx;
  out.wy = dy + best_s * uiy - best_t * ujy;
  out.r2 = best_r2;
  out.branch = kBranchEndpoint;
  return out;
}

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
