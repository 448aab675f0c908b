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
//
// Real is double (the default), float (the mixed-precision pair kernel,
// kernels/forces.hpp, calls spine_closest<float> on a separation already
// formed in double) or a pack of 8 doubles or 16 floats (kernels/simd.hpp:
// the CPU's pair packs, one lane per pair). Every constant is written Real(...),
// so the float version never promotes to double, and every choice is a
// select, so a pack lane gives the scalar's bits.
#pragma once

#include <cmath>
#include <type_traits>

#include "kernels/portability.hpp"
#include "kernels/simd.hpp"

namespace spheroshear {

SPH_DECLARE_TARGET

// |u_i x u_j| below this counts as parallel (relative angle < 1e-12 rad). The
// midpoint and the endpoint answer differ in r by at most angle * overlap.
constexpr double kParallelTolerance = 1e-12;

// The threshold per precision: 1e-12 for both. In double it is ~5000 times
// the rounding noise of u_i x u_j (a few 1e-16), so only truly parallel
// spines (ordered starts, symmetric tests) take the midpoint. In float the
// unit vectors rounded to float carry ~6e-8 of angle each, so below ~1e-7
// the sign of u_i x u_j, i.e. which endpoint is closest, can differ from
// double's. A wider float band (e.g. 2^-21 ~ 4.8e-7, to send that noise to
// the symmetric midpoint) would instead disagree with double on every pair
// inside it: such a pair takes the midpoint torque for a step where double
// takes an endpoint (the torque jump of docs/model.md, moved), and mixed
// trajectories drift far further from double ones than with 1e-12
// (docs/performance/history.md, "Measurements moved from code comments").
// Bitwise-parallel u_i, u_j round to the same floats, so exactly parallel
// pairs still take the midpoint in float. No division depends on the
// threshold (s of the crossing is selected only when |cj_d| < A_i |u_i x u_j|,
// so it stays within [-A_i, A_i]).
template <class Real>
constexpr Real parallel_tolerance() { return Real(kParallelTolerance); }

enum SpineBranch : int { kBranchEndpoint = 0, kBranchParallel = 1, kBranchCrossing = 2 };

// The branch code exists for scalars; a pack (kernels/simd.hpp) has none
// (its lanes may take different branches, and no pack caller reads it).
struct NoBranch {};
template <class Real>
using BranchOf = std::conditional_t<is_scalar_v<Real>, int, NoBranch>;

template <class Real>
struct SpineClosestT {
  Real s, t;    // parameters of the closest points on spines i and j
  Real wx, wy;  // p_i - p_j
  Real r2;      // |w|^2
  BranchOf<Real> branch;  // SpineBranch
};
using SpineClosest = SpineClosestT<double>;

template <class Real>
SPH_FN Real cross2(Real ax, Real ay, Real bx, Real by) { return ax * by - ay * bx; }
template <class Real>
SPH_FN Real clamp_abs(Real v, Real a) { return select(v < -a, -a, select(v > a, a, v)); }

// Straight-line code: every candidate is computed and the answer is chosen by
// selects (?: on values already computed, & on the tests), so a loop over
// pairs if-converts and vectorises (kernels/forces.hpp) and the scalar and
// vector paths run the same floating-point operations, bit for bit. The
// precedence is crossing, then parallel overlap, then the best endpoint
// projection (ties to the first of the fixed order e0..e3). Divisions that are
// not selected (s of the crossing when u_i x u_j = 0) may give inf or NaN;
// they never reach the result.
//
// The arguments are not deduced (type_identity): spine_closest(...) is the
// double version whatever the argument types, spine_closest<float>(...) the
// float one.
template <class Real = double>
SPH_FN SpineClosestT<Real> spine_closest(std::type_identity_t<Real> dx, std::type_identity_t<Real> dy,
                                         std::type_identity_t<Real> uix, std::type_identity_t<Real> uiy,
                                         std::type_identity_t<Real> ai, std::type_identity_t<Real> ujx,
                                         std::type_identity_t<Real> ujy, std::type_identity_t<Real> aj) {
  const Real uxu = cross2(uix, uiy, ujx, ujy);  // sin of the relative angle
  const Real cj_d = cross2(ujx, ujy, dx, dy);   // side of c_i relative to j's line
  const Real ci_d = cross2(uix, uiy, dx, dy);   // side of c_j relative to i's line (sign flipped)
  const Real abs_uxu = vfabs(uxu);
  const Real uiuj = uix * ujx + uiy * ujy;
  const Real d_ui = dx * uix + dy * uiy;
  const Real d_uj = dx * ujx + dy * ujy;

  // 1. Proper crossing: i's endpoints on opposite sides of j's line and vice versa.
  //    cross(u_j, d +- A_i u_i) = cj_d -+ A_i uxu; same for j's endpoints.
  //    Then d + s u_i lies on j's line: cross(u_j, d + s u_i) = 0.
  const MaskOf<Real> crossing = (vfabs(cj_d) < ai * abs_uxu) & (vfabs(ci_d) < aj * abs_uxu);
  // A pack divides only when a lane crosses (rare; the divider is what a
  // pack of pairs waits on); its other lanes' s_cross is never selected.
  Real s_cross;
  if constexpr (is_scalar_v<Real>) s_cross = cj_d / uxu;
  else s_cross = any(crossing) ? cj_d / uxu : Real(0);
  const Real t_cross = d_uj + s_cross * uiuj;

  // 3. Parallel with overlapping projections: midpoint of the overlap, in i's
  //    parameter. j's endpoints project onto i's axis at -d.u_i +- A_j |u_i.u_j|.
  const Real half = aj * vfabs(uiuj);
  const Real lo_a = -d_ui - half, hi_a = -d_ui + half;
  const Real lo = select(lo_a > -ai, lo_a, -ai);  // max, min without the NaN rules of fmax
  const Real hi = select(hi_a < ai, hi_a, ai);
  const MaskOf<Real> parallel = (abs_uxu <= parallel_tolerance<Real>()) & (lo <= hi);
  const Real s_par = Real(0.5) * (lo + hi);
  const Real t_par = clamp_abs(d_uj + s_par * uiuj, aj);

  // 2. Four endpoint projections: e0, e1 ends of i onto j; e2, e3 ends of j onto i.
  const Real s0 = -ai, t0 = clamp_abs(d_uj + s0 * uiuj, aj);
  const Real s1 = ai, t1 = clamp_abs(d_uj + s1 * uiuj, aj);
  const Real t2 = -aj, s2 = clamp_abs(t2 * uiuj - d_ui, ai);
  const Real t3 = aj, s3 = clamp_abs(t3 * uiuj - d_ui, ai);
  const Real w0x = dx + s0 * uix - t0 * ujx, w0y = dy + s0 * uiy - t0 * ujy;
  const Real w1x = dx + s1 * uix - t1 * ujx, w1y = dy + s1 * uiy - t1 * ujy;
  const Real w2x = dx + s2 * uix - t2 * ujx, w2y = dy + s2 * uiy - t2 * ujy;
  const Real w3x = dx + s3 * uix - t3 * ujx, w3y = dy + s3 * uiy - t3 * ujy;
  const Real r0 = w0x * w0x + w0y * w0y, r1 = w1x * w1x + w1y * w1y;
  const Real r2 = w2x * w2x + w2y * w2y, r3 = w3x * w3x + w3y * w3y;
  // Tournament in order: a later candidate wins only when strictly closer.
  const MaskOf<Real> b1 = r1 < r0;
  Real s_end = select(b1, s1, s0), t_end = select(b1, t1, t0), r_end = select(b1, r1, r0);
  const MaskOf<Real> b2 = r2 < r_end;
  s_end = select(b2, s2, s_end);
  t_end = select(b2, t2, t_end);
  r_end = select(b2, r2, r_end);
  const MaskOf<Real> b3 = r3 < r_end;
  s_end = select(b3, s3, s_end);
  t_end = select(b3, t3, t_end);

  SpineClosestT<Real> out;
  out.s = select(crossing, s_cross, select(parallel, s_par, s_end));
  out.t = select(crossing, t_cross, select(parallel, t_par, t_end));
  // The chord from the chosen parameters: the same operations as the winning
  // candidate's, so r2 below equals its r_k bitwise.
  const Real wx = dx + out.s * uix - out.t * ujx;
  const Real wy = dy + out.s * uiy - out.t * ujy;
  out.wx = select(crossing, Real(0), wx);
  out.wy = select(crossing, Real(0), wy);
  out.r2 = out.wx * out.wx + out.wy * out.wy;
  if constexpr (is_scalar_v<Real>)
    out.branch = crossing ? kBranchCrossing : (parallel ? kBranchParallel : kBranchEndpoint);
  return out;
}

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
