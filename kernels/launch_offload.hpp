// OpenMP target-offload launcher: the same kernel bodies as kernels/launch.hpp,
// run in target regions on the default device. Kernel functors hold device
// pointers (host/device_array.hpp keeps the data resident on the device), and
// are copied in by value (map(to:)), so no clause maps particle arrays here.
//
// Built only with SPHEROSHEAR_OFFLOAD (cmake -DSPHEROSHEAR_OFFLOAD=nvptx|host);
// the kernel headers then wrap their functions in `declare target`.
#pragma once

#if defined(SPHEROSHEAR_OFFLOAD)

#include <omp.h>

namespace spheroshear {

struct OffloadExec {
  int device = 0;
};

template <class F>
inline void parallel_for(OffloadExec ex, int n, const F& f) {
  const F fc = f;
  // simd: the nvptx back end maps it to the lanes of a warp; without it most
  // lanes idle (NUMERICS.md).
#pragma omp target teams distribute parallel for simd device(ex.device) map(to : fc)
  for (int i = 0; i < n; ++i) fc(i);
}

template <class F>
inline double parallel_max(OffloadExec ex, int n, const F& f) {
  const F fc = f;
  double m = 0;
#pragma omp target teams distribute parallel for device(ex.device) map(to : fc) map(tofrom : m) reduction(max : m)
  for (int i = 0; i < n; ++i) {
    const double v = fc(i);
    m = v > m ? v : m;
  }
  return m;
}

}  // namespace spheroshear

#endif
