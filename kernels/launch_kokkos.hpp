// Kokkos launcher: the same kernel bodies as kernels/launch.hpp, run by
// Kokkos::parallel_for on the default execution space. Kernel functors hold
// pointers into memory of that space (host/engine/device_array.hpp) and are passed
// by value, so nothing captures `this` of a host object.
//
// Built only with SPHEROSHEAR_KOKKOS (cmake -DSPHEROSHEAR_ENABLE_KOKKOS=ON);
// SPH_FN is then KOKKOS_INLINE_FUNCTION.
#pragma once

#if defined(SPHEROSHEAR_KOKKOS)

#include <Kokkos_Core.hpp>

namespace spheroshear {

struct KokkosExec {};

template <class F>
inline void parallel_for(KokkosExec, int n, const F& f) {
  Kokkos::parallel_for("spheroshear::kernel", Kokkos::RangePolicy<>(0, n), f);
  Kokkos::fence();
}

template <class F>
inline double parallel_max(KokkosExec, int n, const F& f) {
  double m = 0;
  Kokkos::parallel_reduce(
      "spheroshear::max", Kokkos::RangePolicy<>(0, n),
      KOKKOS_LAMBDA(int i, double& acc) {
        const double v = f(i);
        acc = v > acc ? v : acc;
      },
      Kokkos::Max<double>(m));
  return m < 0 ? 0 : m;
}

// The two-loop forms of kernels/launch.hpp: Kokkos orders kernels launched
// on one execution space, so the second loop sees the first one's results.
template <class F1, class F2>
inline void parallel_for_then(KokkosExec ex, int n1, const F1& f1, int n2, const F2& f2) {
  parallel_for(ex, n1, f1);
  parallel_for(ex, n2, f2);
}

template <class F1, class F2>
inline double parallel_for_then_max(KokkosExec ex, int n1, const F1& f1, int n2, const F2& f2) {
  parallel_for(ex, n1, f1);
  return parallel_max(ex, n2, f2);
}

}  // namespace spheroshear

#endif
