// The spherocylinder contact: a law's |F| (kernels/laws.hpp) on the contact
// geometry (seed Sec. II; units k_e = 1).
//
// With r = r_ij the spine-spine distance, d = R_i + R_j and delta = 1 - r/d,
// F_ij = |F| n_ij on i, n_ij the unit chord from j's closest spine point to
// i's. The force acts on the chord, so the torque about c_i is
//   tau_i = (s u_i) x F_ij,   tau_j = (t u_j) x (-F_ij)
// (any point of the chord gives the same torque). Crossing spines (r = 0)
// take n = +-perp(u_i), the sign towards c_i from c_j, so the force stays
// finite (|F| = 1/d) and deterministic; the caller always passes the pair in
// canonical order (lower index as i), so F_ji = -F_ij bitwise.
#pragma once

#include <cmath>
#include <type_traits>

#include "kernels/geometry.hpp"
#include "kernels/laws.hpp"
#include "kernels/portability.hpp"

namespace spheroshear {

SPH_DECLARE_TARGET

// The force and the two contact functions take the number type Real (double,
// float, or a pack of doubles or floats, kernels/simd.hpp) as a template parameter, like
// the laws (kernels/laws.hpp); they return Real's mask.
template <class Real>
struct PairContactT {
  Real fx, fy;       // force on i
  Real tau_i, tau_j; // torques on i and j
  Real energy;
  Real r;            // spine-spine distance
  BranchOf<Real> branch;  // SpineBranch of the geometry (scalars only)
};
using PairContact = PairContactT<double>;

// The reach of a pair: d = R_i + R_j and 1/d. The pair list stores both per
// pair at each build (kernels/neighbor.hpp PairView), so the time loop's pair
// kernel does one division per pair (1/r), not two; the values are those
// that contact_range computes, so either source gives the same bits.
template <class Real>
struct ContactRangeT {
  Real d;
  Real inv_d;
};

template <class Real>
SPH_FN ContactRangeT<Real> contact_range(Real ri, Real rj) {
  const Real d = ri + rj;
  return {d, Real(1) / d};
}

// Force along the unit normal n for spine distance r < d; returns |F|.
template <class Law, class Real>
SPH_FN Real contact_force(Real r, ContactRangeT<Real> range, Real nx, Real ny, BranchOf<Real> branch,
                          PairContactT<Real>& out) {
  Real fmag, energy;
  Law::eval(Real(1) - r * range.inv_d, range.inv_d, fmag, energy);
  out.fx = fmag * nx;
  out.fy = fmag * ny;
  out.energy = energy;
  out.r = r;
  out.branch = branch;
  return fmag;
}

// Rods: returns whether r < d = R_i + R_j. Straight-line code like
// spine_closest (selects, no early return), so the pair loop vectorises; out
// is filled either way and holds meaningless values when the result is
// false. Real is deduced from out; the scalars convert to it (type_identity).
template <class Law, class Real>
SPH_FN MaskOf<Real> rod_contact(std::type_identity_t<Real> dx, std::type_identity_t<Real> dy,
                                std::type_identity_t<Real> uix, std::type_identity_t<Real> uiy,
                                std::type_identity_t<Real> ai, std::type_identity_t<Real> ujx,
                                std::type_identity_t<Real> ujy, std::type_identity_t<Real> aj,
                                ContactRangeT<Real> range, PairContactT<Real>& out) {
  const SpineClosestT<Real> cl = spine_closest<Real>(dx, dy, uix, uiy, ai, ujx, ujy, aj);
  const MaskOf<Real> touching = cl.r2 < range.d * range.d;
  const Real r = vsqrt(cl.r2);
  const MaskOf<Real> apart = r > Real(0);
  const Real inv_r = Real(1) / r;  // one division for both components
  // Crossing spines: n = +-perp(u_i), towards c_i.
  const Real px = -uiy, py = uix;
  const Real sign = select((px * dx + py * dy) >= Real(0), Real(1), Real(-1));
  const Real nx = select(apart, cl.wx * inv_r, sign * px);
  const Real ny = select(apart, cl.wy * inv_r, sign * py);
  BranchOf<Real> branch{};
  if constexpr (is_scalar_v<Real>) branch = apart ? cl.branch : static_cast<int>(kBranchCrossing);
  const Real fmag = contact_force<Law>(r, range, nx, ny, branch, out);
  out.tau_i = fmag * cl.s * cross2(uix, uiy, nx, ny);
  out.tau_j = -fmag * cl.t * cross2(ujx, ujy, nx, ny);
  return touching;
}

// The same from the two cap radii.
template <class Law, class Real>
SPH_FN MaskOf<Real> rod_contact(std::type_identity_t<Real> dx, std::type_identity_t<Real> dy,
                        std::type_identity_t<Real> uix, std::type_identity_t<Real> uiy,
                        std::type_identity_t<Real> ai, std::type_identity_t<Real> ri,
                        std::type_identity_t<Real> ujx, std::type_identity_t<Real> ujy,
                        std::type_identity_t<Real> aj, std::type_identity_t<Real> rj,
                        PairContactT<Real>& out) {
  return rod_contact<Law, Real>(dx, dy, uix, uiy, ai, ujx, ujy, aj, contact_range<Real>(ri, rj), out);
}

// Disks (alpha = 0): no spine geometry, no torque; straight-line as rod_contact.
template <class Law, class Real>
SPH_FN MaskOf<Real> disk_contact(std::type_identity_t<Real> dx, std::type_identity_t<Real> dy,
                                 ContactRangeT<Real> range, PairContactT<Real>& out) {
  const Real r2 = dx * dx + dy * dy;
  const MaskOf<Real> touching = r2 < range.d * range.d;
  const Real r = vsqrt(r2);
  const MaskOf<Real> apart = r > Real(0);
  const Real inv_r = Real(1) / r;
  const Real nx = select(apart, dx * inv_r, Real(1));
  const Real ny = select(apart, dy * inv_r, Real(0));
  BranchOf<Real> branch{};
  if constexpr (is_scalar_v<Real>)
    branch = apart ? static_cast<int>(kBranchEndpoint) : static_cast<int>(kBranchCrossing);
  contact_force<Law>(r, range, nx, ny, branch, out);
  out.tau_i = 0;
  out.tau_j = 0;
  return touching;
}

template <class Law, class Real>
SPH_FN MaskOf<Real> disk_contact(std::type_identity_t<Real> dx, std::type_identity_t<Real> dy,
                         std::type_identity_t<Real> ri, std::type_identity_t<Real> rj,
                         PairContactT<Real>& out) {
  return disk_contact<Law, Real>(dx, dy, contact_range<Real>(ri, rj), out);
}

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
