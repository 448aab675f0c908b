// Thin launchers: the same kernel body (a functor `void operator()(int i)`)
// run serially or by OpenMP threads. Target-offload and Kokkos launchers
// (issue 5) add files beside this one; kernel bodies do not change.
#pragma once

#include <omp.h>

#include <algorithm>

namespace spheroshear {

struct SerialExec {};

struct OpenMPExec {
  int threads = 1;
};

template <class F>
inline void parallel_for(SerialExec, int n, const F& f) {
  for (int i = 0; i < n; ++i) f(i);
}

template <class F>
inline void parallel_for(OpenMPExec ex, int n, const F& f) {
#pragma omp parallel for num_threads(ex.threads) schedule(static)
  for (int i = 0; i < n; ++i) f(i);
}

// max over i of f(i) (>= 0); max is order independent, so deterministic.
template <class F>
inline double parallel_max(SerialExec, int n, const F& f) {
  double m = 0;
  for (int i = 0; i < n; ++i) m = std::max(m, f(i));
  return m;
}

template <class F>
inline double parallel_max(OpenMPExec ex, int n, const F& f) {
  double m = 0;
#pragma omp parallel for num_threads(ex.threads) schedule(static) reduction(max : m)
  for (int i = 0; i < n; ++i) m = std::max(m, f(i));
  return m;
}

}  // namespace spheroshear
