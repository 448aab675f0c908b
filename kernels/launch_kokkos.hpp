// Kokkos launcher: the same kernel bodies as kernels/launch.hpp, run by
// Kokkos::parallel_for on the default execution space. Kernel functors hold
// pointers into memory of that space (host/device_array.hpp) and are passed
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

}  // namespace spheroshear

#endif
