// Cell list and Verlet list under Lees-Edwards shear, and the rebuild test.
//
// Cells: ncx x ncy bins of the wrapped positions, each side at least `reach`
// = max(A_i + A_j + R_i + R_j) + skin, so every candidate of i lies in the
// rows cy-1..cy+1. A row reached across the y boundary belongs to an image
// shifted by -+offset in x, so its x window is centred on x_i +- offset; any
// window of width 2 reach covers at most three cells. With fewer than three
// cells in a direction the host falls back to an all-pairs search.
//
// Verlet list: pair (i, j) is listed when the spine-spine distance is below
// R_i + R_j + skin (disks: centre distance). The distance is computed in
// canonical order (lower particle id first), so j is in i's row exactly when
// i is in j's. A row lists its cells in a fixed order and each cell's
// particles in id order, so the rows, the pair buffer and every sum over them
// are functions of the configuration alone, whatever the storage order of the
// particles (host/engine/neighbor_list.cpp sorts them by cell at list rebuilds).
//
// Rebuild test: since the build, let na_i be the non-affine displacement of
// i (relative to the affinely advected reference point, any Lees-Edwards
// image) and A_i |u_i - u_i0| its tip motion; m = max_i (na_i +
// A_i |du_i|). A spine-spine distance changes by at most m_i + m_j plus the
// affine change |dgamma| |dy_ij| of the pair separation, and a pair that can
// touch has |dy_ij| <= range + 2m. So the list is valid while
//   2 m + |dgamma| (range + 2 m) < skin.
#pragma once

#include <cmath>

#include "kernels/box.hpp"
#include "kernels/views.hpp"

namespace spheroshear {

SPH_DECLARE_TARGET

struct CellGrid {
  int ncx, ncy;
  double inv_wx, inv_wy;  // 1 / cell width
  double reach;           // centre-to-centre search radius
  bool all_pairs;         // too few cells: search every j
};

// Clamped in double before the conversion, so a non-finite or runaway
// position (a blown-up state the run is about to report) bins to an edge
// cell instead of overflowing the int.
SPH_FN int cell_coord(double v, double inv_w, int nc) {
  const double c = v * inv_w;
  return c >= 0 ? (c < nc ? static_cast<int>(c) : nc - 1) : 0;
}

// Cell index of each particle (from its wrapped position).
struct BinKernel {
  const double* x;
  const double* y;
  CellGrid g;
  LeesEdwardsBox box;
  int* cell;

  SPH_FN void operator()(int i) const {
    double xi = x[i], yi = y[i];
    box.wrap<false>(xi, yi);
    cell[i] = cell_coord(yi, g.inv_wy, g.ncy) * g.ncx + cell_coord(xi, g.inv_wx, g.ncx);
  }
};

// Whether (lo, hi) belongs in the Verlet list.
template <class T>
SPH_FN bool within_list_range(const ParticleView& p, const LeesEdwardsBox& box, double skin, int lo,
                              int hi) {
  double dx = p.x[lo] - p.x[hi];
  double dy = p.y[lo] - p.y[hi];
  box.min_image<T::sheared>(dx, dy);
  const double cut = p.R<T>(lo) + p.R<T>(hi) + skin;
  if constexpr (T::rods) {
    const double ai = p.A<T>(lo), aj = p.A<T>(hi);
    const double outer = cut + ai + aj;
    if (dx * dx + dy * dy >= outer * outer) return false;
    const SpineClosest cl =
        spine_closest(dx, dy, p.ux[lo], p.uy[lo], ai, p.ux[hi], p.uy[hi], aj);
    return cl.r2 < cut * cut;
  } else {
    return dx * dx + dy * dy < cut * cut;
  }
}

// Fills row i of the list; stores the true count even past `stride`.
template <class T>
struct NeighborBuildKernel {
  ParticleView p;
  CellGrid g;
  const int* cell_start;      // ncx*ncy + 1 offsets into cell_particles
  const int* cell_particles;  // particle indices sorted by cell, by id within a cell
  LeesEdwardsBox box;
  double skin;
  int* count;
  int* list;
  int stride;

  SPH_FN void consider(int i, int j, int& m, int* row) const {
    if (j == i) return;
    const bool lo = p.id[i] < p.id[j];
    if (!within_list_range<T>(p, box, skin, lo ? i : j, lo ? j : i)) return;
    if (m < stride) row[m] = j;
    ++m;
  }

  SPH_FN void operator()(int i) const {
    int m = 0;
    int* row = list + static_cast<long>(i) * stride;
    if (g.all_pairs) {
      for (int j = 0; j < p.n; ++j) consider(i, j, m, row);
      count[i] = m;
      return;
    }
    double xi = p.x[i], yi = p.y[i];
    box.wrap<false>(xi, yi);
    const int cy = cell_coord(yi, g.inv_wy, g.ncy);
    for (int dr = -1; dr <= 1; ++dr) {
      int rowc = cy + dr;
      double xc = xi;
      if (rowc < 0) {
        rowc += g.ncy;
        if constexpr (T::sheared) xc += box.offset;
      } else if (rowc >= g.ncy) {
        rowc -= g.ncy;
        if constexpr (T::sheared) xc -= box.offset;
      }
      const double w0 = std::floor((xc - g.reach) * g.inv_wx);
      const double w1 = std::floor((xc + g.reach) * g.inv_wx);
      // A wrapped position gives a window within one box width of the grid;
      // anything else (non-finite or runaway x) searches nothing.
      if (!(w0 >= -g.ncx && w1 <= 2 * g.ncx)) continue;
      const int c0 = static_cast<int>(w0), c1 = static_cast<int>(w1);
      for (int c = c0; c <= c1; ++c) {
        const int cx = ((c % g.ncx) + g.ncx) % g.ncx;
        const int cidx = rowc * g.ncx + cx;
        for (int k = cell_start[cidx]; k < cell_start[cidx + 1]; ++k)
          consider(i, cell_particles[k], m, row);
      }
    }
    count[i] = m;
  }
};

// Pair buffer (the "pair buffer plus fixed-order gather" of kernels/forces.hpp):
// the half list holds each listed pair once, (lo, hi) with id[lo] < id[hi] (the
// canonical order of its evaluation), grouped by its owner, the particle of
// lower storage index, in index order; slot[i * stride + k] names the pair of
// row entry k of i as 2 q + (i is hi). Owning by index rather than by id
// bounds the pairs that rows [0, i) read by pair_start[i], so a launcher may
// gather a block of rows as soon as the pairs of its particles are done
// (kernels/launch.hpp, Bands::ready); every pair value and every row sum is
// the same as with any other owner. Built count -> scan (host) -> fill, from
// the full list, so it inherits the full list's deterministic order and its
// symmetry (j is in i's row exactly when i is in j's).
//
// Bands (OpenMP threads; null `band` = one band): the particles are split
// into contiguous index ranges, one per thread, and a pair whose two
// particles lie in different bands is listed once in each, owned by each of
// them. A thread then evaluates exactly the pairs of its own particles and
// its gather reads only slots it wrote itself (kernels/launch.hpp,
// banded_for_then_max). Owner of the entry j in row i: i, when i < j or j
// is in another band; otherwise j.
struct PairView {
  const int* lo;
  const int* hi;
  int n;
  // Per pair, the sizes of lo and hi (host/engine/list_build.hpp fills them at each
  // build; the pair kernel reads them in order): spine half-lengths, and the
  // reach d = R_lo + R_hi with 1 / d (kernels/contact.hpp contact_range).
  // Unused when all particles have one size.
  const double* a_lo = nullptr;
  const double* a_hi = nullptr;
  const double* d = nullptr;
  const double* inv_d = nullptr;
};

SPH_FN bool owns_entry(const int* band, int i, int j) { return i < j || (band && band[i] != band[j]); }

// Number of row entries that i owns: the pairs listed at i.
struct UpperCountKernel {
  NeighborView nl;
  const int* band;
  int* upper;

  SPH_FN void operator()(int i) const {
    const int* row = nl.list + static_cast<long>(i) * nl.stride;
    int m = 0;
    for (int k = 0; k < nl.count[i]; ++k) m += owns_entry(band, i, row[k]);
    upper[i] = m;
  }
};

// Writes the pairs i owns and the slot of every entry of row i. For an entry
// owned by j the pair is j's: its index is pair_start[j] plus the number of
// entries j owns before i in row j (row j holds i, by symmetry). Only a
// non-finite or runaway configuration can break the symmetry; such an entry
// gets `poison`, a slot holding NaN, so the state turns NaN and the run stops
// with a numerical failure instead of reading past a row.
struct PairFillKernel {
  NeighborView nl;
  const int* id;
  const int* band;
  const int* pair_start;  // exclusive scan of UpperCountKernel's counts
  int* pair_lo;
  int* pair_hi;
  int* crossings;         // per pair: the crossing counter, set to its tally bit (PairForceView):
                          // 0 for a two-band pair's copy in hi's band, else 1
  int* slot;              // same shape as the list rows
  int poison;             // 2 * (number of pairs): the NaN slot

  SPH_FN void operator()(int i) const {
    const long base = static_cast<long>(i) * nl.stride;
    const int* row = nl.list + base;
    int q = pair_start[i];
    for (int k = 0; k < nl.count[i]; ++k) {
      const int j = row[k];
      const bool i_lo = id[i] < id[j];
      if (owns_entry(band, i, j)) {
        pair_lo[q] = i_lo ? i : j;
        pair_hi[q] = i_lo ? j : i;
        crossings[q] = i_lo || !band || band[i] == band[j] ? 1 : 0;
        slot[base + k] = 2 * q + (i_lo ? 0 : 1);
        ++q;
      } else {
        const int* rj = nl.list + static_cast<long>(j) * nl.stride;
        int qj = pair_start[j];
        int l = 0;
        for (; l < nl.count[j] && rj[l] != i; ++l) qj += owns_entry(band, j, rj[l]);
        slot[base + k] = l < nl.count[j] ? 2 * qj + (i_lo ? 0 : 1) : poison;
      }
    }
  }
};

// Per-particle term of the rebuild test, squared and bounded without square
// roots: (na_i + A_i |u_i - u_i0|)^2 <= 2 (na_i^2 + A_i^2 |u_i - u_i0|^2). The
// host takes one sqrt of the max; the bound is at most sqrt(2) conservative.
template <class T>
struct DisplacementKernel {
  static constexpr bool independent_lanes = true;
  ParticleView p;
  const double* x0;
  const double* y0;
  const double* ux0;
  const double* uy0;
  LeesEdwardsBox box;   // current box (offset at the current strain)
  double dstrain;       // strain since the build (unwrapped)

  SPH_FN double operator()(int i) const {
    double dy = p.y[i] - y0[i];
    const double k = std::floor(dy * box.inv_ly + 0.5);
    dy -= k * box.ly;
    double dx = p.x[i] - x0[i];
    if constexpr (T::sheared) dx -= k * box.offset + dstrain * y0[i];
    dx -= box.lx * std::floor(dx * box.inv_lx + 0.5);
    double q = dx * dx + dy * dy;
    if constexpr (T::rods) {
      const double ex = p.ux[i] - ux0[i], ey = p.uy[i] - uy0[i];
      const double a = p.A<T>(i);
      q = 2 * (q + a * a * (ex * ex + ey * ey));
    }
    return q;
  }
};

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
