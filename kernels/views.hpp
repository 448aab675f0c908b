// Plain views that kernels read and write: raw pointers and sizes, trivially
// copyable, so one kernel body runs serially, under OpenMP threads, in an
// OpenMP target region or in a Kokkos parallel_for. The host owns the memory
// (host/engine/engine.hpp); a view never outlives the step that made it.
//
// ModelTraits picks, at compile time, the effects a scene calls for: the
// contact law, spine geometry (rods) or not (disks), shear or not, and one
// particle size or per-particle sizes, and the precision of the pair kernel.
// Kernels branch on these with `if constexpr`, so an effect a scene does not
// use costs nothing.
#pragma once

#include "kernels/contact.hpp"

namespace spheroshear {

// RealT is the precision of the pair force kernel's geometry and contact law
// (double, or float for mixed precision); every other kernel is double and
// uses Double, the same effects in double, so it is compiled once.
template <class LawT, bool Rods, bool Sheared, bool Mono, class RealT = double>
struct ModelTraits {
  using Law = LawT;
  using Real = RealT;
  using Double = ModelTraits<LawT, Rods, Sheared, Mono, double>;
  static constexpr bool rods = Rods;        // spine geometry, torques, rotation
  static constexpr bool sheared = Sheared;  // affine flow and Lees-Edwards offset
  static constexpr bool mono = Mono;        // one cap radius and spine length
};

// Structure-of-arrays particle state. Orientation is kept as the unit spine
// vector u = (cos theta, sin theta), rotated in place each stage, so the time
// loop never calls cos/sin of theta (cos 2 theta = ux^2 - uy^2).
struct ParticleView {
  const double* x;
  const double* y;
  const double* ux;
  const double* uy;
  const double* radius;       // cap radius R_i (unused when Mono)
  const double* half_length;  // spine half-length A_i (unused when Mono)
  const int* type_id;         // 0 small, 1 big
  // Particle id (scene order) of each index. The engine stores particles in
  // cell order (spatial sorting, host/engine/neighbor_list.cpp); every pair is evaluated in
  // the canonical order of ids, never of indices, so results do not depend
  // on the storage order.
  const int* id;
  double radius0;             // R when Mono
  double half_length0;        // A when Mono
  int n;

  template <class T>
  SPH_FN double R(int i) const {
    if constexpr (T::mono) return radius0; else return radius[i];
  }
  template <class T>
  SPH_FN double A(int i) const {
    if constexpr (T::mono) return half_length0; else return half_length[i];
  }
};

// Full Verlet list in fixed-width rows: row i holds count[i] neighbors j of i
// (both directions), at list[i * stride + k]. A build that finds more than
// `stride` neighbors stores the true count so the host can grow and rebuild:
// no pair is ever dropped silently.
struct NeighborView {
  const int* count;
  const int* list;
  int stride;
};

struct ForceView {
  double* fx;
  double* fy;
  double* tau;
};

}  // namespace spheroshear
