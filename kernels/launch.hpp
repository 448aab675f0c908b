// Thin launchers: the same kernel body (a functor `void operator()(int i)`)
// run serially or by OpenMP threads. Every loop is schedule(static) and every
// reduction is a max, so no result depends on the thread count. The
// target-offload and Kokkos launchers are files beside this one
// (kernels/launch_offload.hpp, kernels/launch_kokkos.hpp); kernel bodies do
// not change.
#pragma once

#include <omp.h>

#include <algorithm>
#include <type_traits>
#include <utility>

#include "kernels/portability.hpp"
#include "kernels/simd.hpp"

namespace spheroshear {

struct SerialExec {};

// A kernel whose indices are independent (each writes only its own slots and
// reads nothing another index writes) says so with
// `static constexpr bool independent_lanes = true`; launchers then run its
// loop with `omp simd`. IEEE operations are lane-wise, so a vector lane gives
// the bits of the scalar loop (-ffp-contract=off, cmake/Flags.cmake), and
// schedule(simd:static) changes only which thread owns which index.
// A kernel without the member runs without `omp simd` (an ordinary `&&`
// would still name F::independent_lanes and fail to compile).
template <class F>
constexpr bool independent_lanes_of() {
  if constexpr (requires { F::independent_lanes; }) return F::independent_lanes;
  else return false;
}
template <class F>
constexpr bool independent_lanes_v = independent_lanes_of<F>();

struct OpenMPExec {
  int threads = 1;
};

// Every OpenMP launcher below gives each thread its own copy of the functor
// (`const F k = f;` inside the region). A functor reached through the
// caller's reference lives on the master's stack: the loop body reloads its
// pointers after every store it cannot prove apart from them, so one thread
// reads the other's stack lines while that one writes beside them, and the
// two threads' shares of a loop take unequal times (docs/performance.md,
// "Each thread copies the kernel functors").

template <class F>
inline void parallel_for(SerialExec, int n, const F& f) {
  for (int i = 0; i < n; ++i) f(i);
}

template <class F>
inline void parallel_for(OpenMPExec ex, int n, const F& f) {
#pragma omp parallel num_threads(ex.threads)
  {
    const F k = f;
#pragma omp for schedule(static)
    for (int i = 0; i < n; ++i) k(i);
  }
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
#pragma omp parallel num_threads(ex.threads)
  {
    const F k = f;
#pragma omp for schedule(static) reduction(max : m)
    for (int i = 0; i < n; ++i) m = std::max(m, k(i));
  }
  return m;
}

// A second loop that can run by blocks (Fused, below), and the block size:
// 64 indices, eight 512-bit vectors, 16 blocks at N = 1024.
template <class F>
concept Blocked = requires(const F& f) { f.block(0, 0); };
constexpr int kBlock = 64;

namespace detail {

template <class F>
constexpr bool returns_void_v = std::is_void_v<decltype(std::declval<const F&>()(0))>;

// The first loop of the two-loop launchers below, vectorised when its kernel
// declares independent lanes: serially over [i0, i1), and as a worksharing
// loop of the enclosing parallel region (an orphaned `omp for`, so it must be
// called from inside one).
// A first-loop kernel with packs (`pack(q)`: indices [q, q + kLanes) at
// once, kernels/forces.hpp) runs them over whole packs and its scalar body
// over the rest, after its `prologue` (the records its packs read) over
// every particle. Only one band runs packs: with several, the prologue would
// need a barrier between the threads, which costs more than the packs gain
// at N ~ 10^3 (docs/performance.md, "The pair kernel by packs"), so they run
// the scalar body under `omp simd`, the same bits.
template <class F>
concept Packed = requires(const F& f) { f.pack(0); };
template <class F>
concept WithPrologue = requires(const F& f) { f.prologue(0); };

template <class F>
inline void prologue_loop(int i0, int i1, const F& f) {
  if constexpr (WithPrologue<F>) {
#pragma omp simd
    for (int i = i0; i < i1; ++i) f.prologue(i);
  }
}

template <bool Packs = false, class F>
inline void serial_loop(int i0, int i1, const F& f) {
  if constexpr (Packs && Packed<F>) {
    int q = i0;
    for (; q + kLanes <= i1; q += kLanes) f.pack(q);
    for (; q < i1; ++q) f(q);
  } else if constexpr (independent_lanes_v<F>) {
#pragma omp simd
    for (int i = i0; i < i1; ++i) f(i);
  } else {
    for (int i = i0; i < i1; ++i) f(i);
  }
}

// The second loop, serially over [i0, i1): by blocks when f runs by blocks;
// returns the max of f (>= 0), or 0 when f returns nothing.
template <class F>
inline double serial_max(int i0, int i1, const F& f) {
  double m = 0;
  if constexpr (Blocked<F>) {
    for (int b = i0; b < i1; b += kBlock) m = std::max(m, f.block(b, std::min(i1, b + kBlock)));
  } else if constexpr (returns_void_v<F>) {
    for (int i = i0; i < i1; ++i) f(i);
  } else {
    for (int i = i0; i < i1; ++i) m = std::max(m, f(i));
  }
  return m;
}

template <class F>
inline void shared_loop(int n, const F& f) {
  if constexpr (independent_lanes_v<F>) {
#pragma omp for simd schedule(simd : static)
    for (int i = 0; i < n; ++i) f(i);
  } else {
#pragma omp for schedule(static)
    for (int i = 0; i < n; ++i) f(i);
  }
}

}  // namespace detail

// Two dependent loops in one parallel region: every f1(i) completes before
// any f2(k) starts (the barrier that ends the first worksharing loop). A Heun
// step at N ~ 1000 is short enough that each fork-join is a visible cost, so
// a step launches two of these instead of six separate loops.
template <class F1, class F2>
inline void parallel_for_then(SerialExec, int n1, const F1& f1, int n2, const F2& f2) {
  detail::serial_loop(0, n1, f1);
  detail::serial_max(0, n2, f2);
}

template <class F1, class F2>
inline void parallel_for_then(OpenMPExec ex, int n1, const F1& f1, int n2, const F2& f2) {
#pragma omp parallel num_threads(ex.threads)
  {
    const F1 k1 = f1;
    const F2 k2 = f2;
    detail::shared_loop(n1, k1);
#pragma omp for schedule(static)
    for (int i = 0; i < n2; ++i) k2(i);
  }
}

// As parallel_for_then, returning the max over k of f2(k) (>= 0).
template <class F1, class F2>
inline double parallel_for_then_max(SerialExec, int n1, const F1& f1, int n2, const F2& f2) {
  detail::serial_loop(0, n1, f1);
  return detail::serial_max(0, n2, f2);
}

template <class F1, class F2>
inline double parallel_for_then_max(OpenMPExec ex, int n1, const F1& f1, int n2, const F2& f2) {
  double m = 0;
#pragma omp parallel num_threads(ex.threads)
  {
    const F1 k1 = f1;
    const F2 k2 = f2;
    detail::shared_loop(n1, k1);
    if constexpr (Blocked<F2>) {
      const int blocks = (n2 + kBlock - 1) / kBlock;
#pragma omp for schedule(static) reduction(max : m)
      for (int b = 0; b < blocks; ++b)
        m = std::max(m, k2.block(b * kBlock, std::min(n2, (b + 1) * kBlock)));
    } else {
#pragma omp for schedule(static) reduction(max : m)
      for (int i = 0; i < n2; ++i) m = std::max(m, k2(i));
    }
  }
  return m;
}

// Bands (kernels/neighbor.hpp, PairFillKernel): `count` contiguous particle
// ranges [particles[t], particles[t + 1]), each starting on a kBlock
// boundary, and the pairs of band t's particles, [pairs[t], pairs[t + 1]).
// The OpenMP form runs band t on thread t: its pairs, then its particles,
// and reads no slot another thread wrote, so the two loops need no barrier
// between them unless the second overwrites what the first reads from other
// bands (`barrier`: Euler advances in place). Every other launcher ignores
// the bands (the engine builds one band for them) and runs the two loops
// over all pairs and particles.
//
// `ready` (optional, host launchers): ready[i] pairs, [0, ready[i]), hold
// every slot that the rows of particles [0, i) read (the pair buffer's
// pair_start: a pair belongs to its particle of lower index). The serial and
// OpenMP launchers then interleave a band's two loops: the pairs of a block
// of particles, then that block, so the block's slots and particle data are
// still in cache when it is gathered and integrated. Pairs are independent
// and each particle's sum keeps its row order, so the results are those of
// the two whole loops, bit for bit. Every pair that reads a particle of
// [0, i) is stored at a particle of [0, i), so with one band even a second
// loop that overwrites what the first reads (`barrier`, Euler) may run
// interleaved; with several, another band's copies of the edge pairs read
// this band's particles, so `barrier` keeps the two whole loops.
struct Bands {
  const int* pairs;
  const int* particles;
  int count;
  const int* ready = nullptr;
};

namespace detail {

// All pairs, then all particles, as one unbanded two-loop launch.
template <class Exec, class F1, class F2>
inline double unbanded(Exec ex, const Bands& b, const F1& f1, const F2& f2) {
  if constexpr (returns_void_v<F2>) {
    parallel_for_then(ex, b.pairs[b.count], f1, b.particles[b.count], f2);
    return 0;
  } else {
    return parallel_for_then_max(ex, b.pairs[b.count], f1, b.particles[b.count], f2);
  }
}

// Band t's two loops interleaved by blocks of kBlock particles (Bands::ready):
// before each block, the pairs it still needs, rounded up to whole vectors of
// kPairChunk so that only the band's last run of pairs has a scalar remainder.
constexpr int kPairChunk = 16;

template <bool Packs = false, class F1, class F2>
inline double interleaved(const Bands& b, int t, const F1& f1, const F2& f2) {
  // Local copies: their pointers stay in registers (as in Fused::block).
  const F1 k1 = f1;
  const F2 k2 = f2;
  int q = b.pairs[t];
  const int qend = b.pairs[t + 1], iend = b.particles[t + 1];
  double m = 0;
  for (int i = b.particles[t]; i < iend; i += kBlock) {
    const int i1 = std::min(iend, i + kBlock);
    const int need = b.ready[i1];
    if (need > q) {
      const int qe = std::min(qend, q + (need - q + kPairChunk - 1) / kPairChunk * kPairChunk);
      serial_loop<Packs>(q, qe, k1);
      q = qe;
    }
    m = std::max(m, serial_max(i, i1, k2));
  }
  serial_loop<Packs>(q, qend, k1);
  return m;
}

}  // namespace detail

// Returns the max of f2 (>= 0), or 0 when f2 returns nothing.
template <class Exec, class F1, class F2>
inline double banded_for_then_max(Exec ex, const Bands& b, const F1& f1, const F2& f2, bool) {
  return detail::unbanded(ex, b, f1, f2);
}

// One band: interleaved whenever `ready` is given, in-place loops included.
template <class F1, class F2>
inline double banded_for_then_max(SerialExec ex, const Bands& b, const F1& f1, const F2& f2, bool) {
  if (!b.ready || b.count != 1) return detail::unbanded(ex, b, f1, f2);
  detail::prologue_loop(0, b.particles[b.count], f1);
  return detail::interleaved<true>(b, 0, f1, f2);
}

template <class F1, class F2>
inline double banded_for_then_max(OpenMPExec ex, const Bands& b, const F1& f1, const F2& f2,
                                  bool barrier) {
  // One band on one thread: as the serial launcher, with no parallel region,
  // whose cost is not negligible against a step at N ~ 10^3
  // (docs/performance.md, "Pairs and particles interleaved by blocks").
  if (ex.threads == 1) return banded_for_then_max(SerialExec{}, b, f1, f2, barrier);
  if (b.count == 1) return detail::unbanded(ex, b, f1, f2);
  // Several bands: interleaved unless the second loop overwrites what other
  // bands' pair loops read.
  const bool interleave = b.ready && !barrier;
  double m = 0;
#pragma omp parallel num_threads(std::min(ex.threads, b.count)) reduction(max : m)
  {
    const F1 k1 = f1;
    const F2 k2 = f2;
    // One band per thread; a team smaller than asked takes several each.
    const int tid = omp_get_thread_num(), nth = omp_get_num_threads();
    if (interleave) {
      for (int t = tid; t < b.count; t += nth) m = std::max(m, detail::interleaved(b, t, k1, k2));
    } else {
      for (int t = tid; t < b.count; t += nth) detail::serial_loop(b.pairs[t], b.pairs[t + 1], k1);
      if (barrier) {
#pragma omp barrier
      }
      for (int t = tid; t < b.count; t += nth)
        m = std::max(m, detail::serial_max(b.particles[t], b.particles[t + 1], k2));
    }
  }
  return m;
}

// Index-wise fusion of kernels that read and write only index i (besides
// their read-only inputs): a(i), then b(i), then the value of c(i). Lets one
// loop gather a particle's forces, advance it and measure its displacement.
//
// The CPU launchers run it by blocks (block(i0, i1)): a for every index of
// the block (a gather: an inner loop of varying length, scalar), then b and
// c as one `omp simd` loop when both declare independent lanes. The scalar
// particle loop is latency bound (the chain gather -> velocity -> rotation
// series -> displacement, with little overlap between particles); lanes do
// the scalar operations, so the bits are those of operator()
// (docs/performance.md, "Vectorised particle loop").
template <class A, class B, class C>
struct Fused {
  A a;
  B b;
  C c;
  SPH_FN double operator()(int i) const {
    a(i);
    b(i);
    return c(i);
  }
  // The max of c over [i0, i1) and 0; a NaN value is ignored, as by
  // std::max(m, v) in the per-index launchers.
  //
  // The kernels are copied into locals first: their pointers then live in
  // registers. Through `this` they are loaded in every lane (g++ cannot tell
  // that a store through one of them leaves the others unchanged), and the
  // loop vectorised into gathers and scatters of every array.
  double block(int i0, int i1) const {
    const A ka = a;
    const B kb = b;
    const C kc = c;
    for (int i = i0; i < i1; ++i) ka(i);
    double m = 0;
    if constexpr (independent_lanes_v<B> && independent_lanes_v<C>) {
#pragma omp simd reduction(max : m)
      for (int i = i0; i < i1; ++i) {
        kb(i);
        const double v = kc(i);
        m = v > m ? v : m;
      }
    } else {
      for (int i = i0; i < i1; ++i) {
        kb(i);
        const double v = kc(i);
        m = v > m ? v : m;
      }
    }
    return m;
  }
};

}  // namespace spheroshear
