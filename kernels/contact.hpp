// The spherocylinder contact law, written once (seed Sec. II; units k_e = 1).
//
// With r = r_ij the spine-spine distance, d = R_i + R_j and delta = 1 - r/d:
//   harmonic: U = delta^2 / 2,        |F| = delta / d
//   hertz:    U = 2 delta^(5/2) / 5,  |F| = delta^(3/2) / d
// F_ij = |F| n_ij on i, n_ij the unit chord from j's closest spine point to
// i's. The force acts on the chord, so the torque about c_i is
//   tau_i = (s u_i) x F_ij,   tau_j = (t u_j) x (-F_ij)
// (any point of the chord gives the same torque). Crossing spines (r = 0)
// take n = +-perp(u_i), the sign towards c_i from c_j, so the force stays
// finite (|F| = 1/d) and deterministic; the caller always passes the pair in
// canonical order (lower index as i), so F_ji = -F_ij bitwise.
#pragma once

#include <cmath>

#include "kernels/geometry.hpp"
#include "kernels/portability.hpp"

namespace spheroshear {

SPH_DECLARE_TARGET

struct HarmonicLaw {
  static SPH_FN void eval(double delta, double inv_d, double& fmag, double& energy) {
    fmag = delta * inv_d;
    energy = 0.5 * delta * delta;
  }
};

struct HertzLaw {
  static SPH_FN void eval(double delta, double inv_d, double& fmag, double& energy) {
    const double root = std::sqrt(delta);
    fmag = delta * root * inv_d;
    energy = 0.4 * delta * delta * root;
  }
};

struct PairContact {
  double fx, fy;       // force on i
  double tau_i, tau_j; // torques on i and j
  double energy;
  double r;            // spine-spine distance
  int branch;          // SpineBranch of the geometry
};

// Force along the unit normal n for spine distance r < d; returns |F|.
template <class Law>
SPH_FN double contact_force(double r, double d, double nx, double ny, int branch, PairContact& out) {
  const double inv_d = 1.0 / d;
  double fmag, energy;
  Law::eval(1.0 - r * inv_d, inv_d, fmag, energy);
  out.fx = fmag * nx;
  out.fy = fmag * ny;
  out.energy = energy;
  out.r = r;
  out.branch = branch;
  return fmag;
}

// Rods: returns whether r < R_i + R_j. Straight-line code like spine_closest
// (selects, no early return), so the pair loop vectorises; out is filled
// either way and holds meaningless values when the result is false.
template <class Law>
SPH_FN bool rod_contact(double dx, double dy, double uix, double uiy, double ai, double ri,
                        double ujx, double ujy, double aj, double rj, PairContact& out) {
  const SpineClosest cl = spine_closest(dx, dy, uix, uiy, ai, ujx, ujy, aj);
  const double dsum = ri + rj;
  const bool touching = cl.r2 < dsum * dsum;
  const double r = std::sqrt(cl.r2);
  const bool apart = r > 0;
  const double inv_r = 1.0 / r;  // one division for both components
  // Crossing spines: n = +-perp(u_i), towards c_i.
  const double px = -uiy, py = uix;
  const double sign = (px * dx + py * dy) >= 0 ? 1.0 : -1.0;
  const double nx = apart ? cl.wx * inv_r : sign * px;
  const double ny = apart ? cl.wy * inv_r : sign * py;
  const int branch = apart ? cl.branch : static_cast<int>(kBranchCrossing);
  const double fmag = contact_force<Law>(r, dsum, nx, ny, branch, out);
  out.tau_i = fmag * cl.s * cross2(uix, uiy, nx, ny);
  out.tau_j = -fmag * cl.t * cross2(ujx, ujy, nx, ny);
  return touching;
}

// Disks (alpha = 0): no spine geometry, no torque; straight-line as rod_contact.
template <class Law>
SPH_FN bool disk_contact(double dx, double dy, double ri, double rj, PairContact& out) {
  const double r2 = dx * dx + dy * dy;
  const double dsum = ri + rj;
  const bool touching = r2 < dsum * dsum;
  const double r = std::sqrt(r2);
  const bool apart = r > 0;
  const double inv_r = 1.0 / r;
  const double nx = apart ? dx * inv_r : 1.0;
  const double ny = apart ? dy * inv_r : 0.0;
  const int branch = apart ? static_cast<int>(kBranchEndpoint) : static_cast<int>(kBranchCrossing);
  contact_force<Law>(r, dsum, nx, ny, branch, out);
  out.tau_i = 0;
  out.tau_j = 0;
  return touching;
}

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
