// Portability macros for the device-portable kernels in kernels/.
//
// Every function a kernel body calls is marked SPH_FN so that the same source
// compiles for the host, for OpenMP target offload (declare target) and for
// Kokkos (KOKKOS_INLINE_FUNCTION). Kernel code must not allocate, throw, do
// I/O, call virtual functions or touch `this` of a host object.
#pragma once

#if defined(SPHEROSHEAR_KOKKOS)
#include <Kokkos_Core.hpp>
#define SPH_FN KOKKOS_INLINE_FUNCTION
#elif defined(__GNUC__)
// Always inlined: a kernel body must reach its launcher's loop whole, or the
// `omp simd` pair loop (kernels/launch.hpp) sees a call and stays scalar;
// without it g++ 12 keeps spine_closest and rod_contact out of line once
// several stages launch the same kernel.
#define SPH_FN inline __attribute__((always_inline))
#else
#define SPH_FN inline
#endif

#if defined(SPHEROSHEAR_OFFLOAD)
#define SPH_DECLARE_TARGET _Pragma("omp declare target")
#define SPH_END_DECLARE_TARGET _Pragma("omp end declare target")
#else
#define SPH_DECLARE_TARGET
#define SPH_END_DECLARE_TARGET
#endif
