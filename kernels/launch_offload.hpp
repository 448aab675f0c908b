// OpenMP target offload launcher: the same kernel bodies as kernels/launch.hpp,
// each loop one `target teams distribute parallel for simd` region on the
// engine's device. Kernel functors hold device addresses (host/engine/device_array.hpp)
// and travel by value (firstprivate), so a region maps no host array: data
// stays resident on the device between launches, and nothing of a host
// object is reached through `this`.
//
// simd on every loop: GCC's nvptx code generation maps `parallel for` to
// warps and `simd` to the lanes of a warp, so without it 31 of 32 lanes
// idle. Each index still does the scalar operations, and every
// kernel writes only its own index's slots, so any lane mapping gives the
// serial results (-ffp-contract=off in device code too, cmake/Offload.cmake).
// The regions are synchronous (no nowait): the second loop of the two-loop
// forms starts after the first has finished on the device.
//
// Built only with SPHEROSHEAR_OFFLOAD (cmake -DSPHEROSHEAR_ENABLE_OFFLOAD=ON).
#pragma once

#if defined(SPHEROSHEAR_OFFLOAD)

namespace spheroshear {

struct OffloadExec {
  int device = 0;
};

template <class F>
inline void parallel_for(OffloadExec ex, int n, const F& f) {
  if (n <= 0) return;
  const F k = f;
#pragma omp target teams distribute parallel for simd device(ex.device) firstprivate(k)
  for (int i = 0; i < n; ++i) k(i);
}

// max over i of f(i) (>= 0); max is order independent, so deterministic.
template <class F>
inline double parallel_max(OffloadExec ex, int n, const F& f) {
  double m = 0;
  if (n <= 0) return m;
  const F k = f;
#pragma omp target teams distribute parallel for simd device(ex.device) firstprivate(k) \
    map(tofrom : m) reduction(max : m)
  for (int i = 0; i < n; ++i) {
    const double v = k(i);
    m = v > m ? v : m;
  }
  return m;
}

template <class F1, class F2>
inline void parallel_for_then(OffloadExec ex, int n1, const F1& f1, int n2, const F2& f2) {
  parallel_for(ex, n1, f1);
  parallel_for(ex, n2, f2);
}

template <class F1, class F2>
inline double parallel_for_then_max(OffloadExec ex, int n1, const F1& f1, int n2, const F2& f2) {
  parallel_for(ex, n1, f1);
  return parallel_max(ex, n2, f2);
}

}  // namespace spheroshear

#endif
