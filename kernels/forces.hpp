// Contact forces and torques, and the sampled measurements built on them.
//
// Owner computes over the full Verlet list: particle i sums its own pairs in
// stored order, so results are bitwise identical for any number of threads
// and no kernel writes another particle's data (no atomics, GPU-friendly).
// Each pair is evaluated in canonical order (lower index as "i") and the
// higher-index owner negates the force, so F_ji = -F_ij bitwise.
//
//   F_i   = sum_j F_ij                          (seed eq. for F_i^el)
//   tau_i = sum_j s_ij x F_ij                   (seed eq. for tau_i^el)
// Work per pair: one spine_closest (four clamped projections, ~60 flops),
// one sqrt and one division; memory: 6 doubles of j gathered.
#pragma once

#include "kernels/box.hpp"
#include "kernels/views.hpp"

namespace spheroshear {

SPH_DECLARE_TARGET

// Evaluates pair (lo, hi), lo < hi, with d = r_lo - r_hi. Returns false when
// the two are not in contact.
template <class T>
SPH_FN bool pair_contact(const ParticleView& p, const LeesEdwardsBox& box, int lo, int hi,
                         double& dx, double& dy, PairContact& c) {
  dx = p.x[lo] - p.x[hi];
  dy = p.y[lo] - p.y[hi];
  box.min_image<T::sheared>(dx, dy);
  if constexpr (T::rods) {
    return rod_contact<typename T::Law>(dx, dy, p.ux[lo], p.uy[lo], p.A<T>(lo), p.R<T>(lo),
                                        p.ux[hi], p.uy[hi], p.A<T>(hi), p.R<T>(hi), c);
  } else {
    return disk_contact<typename T::Law>(dx, dy, p.R<T>(lo), p.R<T>(hi), c);
  }
}

template <class T>
struct ForceKernel {
  ParticleView p;
  NeighborView nl;
  ForceView out;
  LeesEdwardsBox box;

  SPH_FN void operator()(int i) const {
    double fx = 0, fy = 0, tau = 0;
    int crossings = 0;
    const int m = nl.count[i];
    const int* row = nl.list + static_cast<long>(i) * nl.stride;
    for (int k = 0; k < m; ++k) {
      const int j = row[k];
      const bool i_is_lo = i < j;
      double dx, dy;
      PairContact c;
      if (!pair_contact<T>(p, box, i_is_lo ? i : j, i_is_lo ? j : i, dx, dy, c)) continue;
      if (i_is_lo) {
        fx += c.fx;
        fy += c.fy;
        tau += c.tau_i;
      } else {
        fx -= c.fx;
        fy -= c.fy;
        tau += c.tau_j;
      }
      crossings += c.branch == kBranchCrossing;
    }
    out.fx[i] = fx;
    out.fy[i] = fy;
    if constexpr (T::rods) out.tau[i] = tau;
    out.crossings[i] += crossings;
  }
};

// Per-particle halves of the pair sums that a sample needs. The host adds
// them in index order, so the totals do not depend on the thread count.
//   energy  U = sum_pairs U_ij
//   virial  W_ab = sum_pairs d_a F_b, d = r_i - r_j (Lees-Edwards image), F on i
//   contacts, big-small contacts, parallel-branch contacts
struct MeasureView {
  double* energy;
  double* wxx;
  double* wxy;
  double* wyx;
  double* wyy;
  int* contacts;
  int* contacts_bs;
  int* parallel;
};

template <class T>
struct MeasureKernel {
  ParticleView p;
  NeighborView nl;
  MeasureView out;
  LeesEdwardsBox box;

  SPH_FN void operator()(int i) const {
    double e = 0, xx = 0, xy = 0, yx = 0, yy = 0;
    int z = 0, zbs = 0, par = 0;
    const int m = nl.count[i];
    const int* row = nl.list + static_cast<long>(i) * nl.stride;
    for (int k = 0; k < m; ++k) {
      const int j = row[k];
      const int lo = i < j ? i : j, hi = i < j ? j : i;
      double dx, dy;
      PairContact c;
      if (!pair_contact<T>(p, box, lo, hi, dx, dy, c)) continue;
      e += 0.5 * c.energy;
      xx += 0.5 * dx * c.fx;
      xy += 0.5 * dx * c.fy;
      yx += 0.5 * dy * c.fx;
      yy += 0.5 * dy * c.fy;
      ++z;
      zbs += p.type_id[i] != p.type_id[j];
      par += c.branch == kBranchParallel;
    }
    out.energy[i] = e;
    out.wxx[i] = xx;
    out.wxy[i] = xy;
    out.wyx[i] = yx;
    out.wyy[i] = yy;
    out.contacts[i] = z;
    out.contacts_bs[i] = zbs;
    out.parallel[i] = par;
  }
};

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
