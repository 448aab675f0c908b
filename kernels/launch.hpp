// Thin launchers: the same kernel body (a functor `void operator()(int i)`)
// run serially or by host threads (the engine's team, kernels/team.hpp, or
// an OpenMP region per launch). Every loop gives each thread a static share
// and every reduction is a max, so no result depends on the thread count. The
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
#include "kernels/team.hpp"

namespace spheroshear {

struct SerialExec {};

// A kernel whose indices are independent (each writes only its own slots and
// reads nothing another index writes) says so with
// `static constexpr bool independent_lanes = true`; launchers then run its
// loop with `omp simd`. IEEE operations are lane-wise, so a vector lane gives
// the bits of the scalar loop (-ffp-contract=off, cmake/Flags.cmake), and
// shares in whole vectors change only which thread owns which index.
// A kernel without the member runs without `omp simd` (an ordinary `&&`
// would still name F::independent_lanes and fail to compile).
template <class F>
constexpr bool independent_lanes_of() {
  if constexpr (requires { F::independent_lanes; }) return F::independent_lanes;
  else return false;
}
template <class F>
constexpr bool independent_lanes_v = independent_lanes_of<F>();

// Host threads: the engine's team (kernels/team.hpp) when it has one,
// otherwise an OpenMP parallel region per launch (the team's comparison in
// bench/, and the offload backend's host list builds).
struct OpenMPExec {
  int threads = 1;
  ThreadTeam* team = nullptr;
};

// Every host-thread launcher below gives each thread its own copy of the
// functor (`const F k = f;` inside the job). A functor reached through the
// caller's reference lives on the master's stack: the loop body reloads its
// pointers after every store it cannot prove apart from them, so one thread
// reads the other's stack lines while that one writes beside them, and the
// two threads' shares of a loop take unequal times (docs/performance.md,
// "Each thread copies the kernel functors").

namespace detail {

// job(t, nth) on every thread of ex, t = 0 the caller; sync(ex, t) inside a
// job waits for all of them. Launchers give thread t a static share of each
// loop and combine only maxima, so no result depends on who runs what.
template <class Job>
inline void on_threads(const OpenMPExec& ex, const Job& job) {
  if (ex.team) {
    ex.team->run(job);
  } else if (ex.threads <= 1) {
    job(0, 1);
  } else {
#pragma omp parallel num_threads(ex.threads)
    job(omp_get_thread_num(), omp_get_num_threads());
  }
}

inline void sync(const OpenMPExec& ex, int t) {
  if (ex.team) {
    ex.team->barrier(t);
  } else {
#pragma omp barrier
  }
}

// The max over threads of job(t, nth) (>= 0 each).
template <class Job>
inline double max_on_threads(const OpenMPExec& ex, const Job& job) {
  if (ex.team) {
    ThreadTeam& team = *ex.team;
    team.run([&](int t, int nth) { team.partial(t) = job(t, nth); });
    double m = 0;
    for (int t = 0; t < team.size(); ++t) m = std::max(m, team.partial(t));
    return m;
  }
  if (ex.threads <= 1) return job(0, 1);
  double m = 0;
#pragma omp parallel num_threads(ex.threads) reduction(max : m)
  m = std::max(m, job(omp_get_thread_num(), omp_get_num_threads()));
  return m;
}

// Thread t's contiguous share of [0, n), in whole units of `grain` (the
// last share takes the remainder).
struct Share {
  int begin, end;
};
inline Share share(int n, int t, int nth, int grain = 1) {
  const long units = (static_cast<long>(n) + grain - 1) / grain;
  const int b = static_cast<int>(units * t / nth) * grain;
  const int e = static_cast<int>(units * (t + 1) / nth) * grain;
  return {std::min(b, n), std::min(e, n)};
}

}  // namespace detail

template <class F>
inline void parallel_for(SerialExec, int n, const F& f) {
  for (int i = 0; i < n; ++i) f(i);
}

template <class F>
inline void parallel_for(OpenMPExec ex, int n, const F& f) {
  detail::on_threads(ex, [&](int t, int nth) {
    const F k = f;
    const detail::Share s = detail::share(n, t, nth);
    for (int i = s.begin; i < s.end; ++i) k(i);
  });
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
  return detail::max_on_threads(ex, [&](int t, int nth) {
    const F k = f;
    const detail::Share s = detail::share(n, t, nth);
    double m = 0;
    for (int i = s.begin; i < s.end; ++i) m = std::max(m, k(i));
    return m;
  });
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
// declares independent lanes, serially over [i0, i1) (a thread's share).
// A first-loop kernel with packs (`pack(q)`: indices [q, q + F::kPackLanes)
// at once, kernels/forces.hpp) runs them over whole packs and its scalar body
// over the rest, after its `prologue` (the records its packs read) over
// every particle. Several bands run packs on a team where the kernel says
// they pay there (the prologue by shares, then a barrier); in an OpenMP
// region per launch that barrier costs more
// than the packs gain at N ~ 10^3 (docs/performance.md, "The pair kernel by
// packs"), so they run the scalar body under `omp simd`, the same bits.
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
    for (; q + F::kPackLanes <= i1; q += F::kPackLanes) f.pack(q);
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

// Thread t's share of a first loop over [0, n), in whole vectors when its
// lanes are independent.
template <class F>
inline void shared_loop(int n, int t, int nth, const F& f) {
  const Share s = share(n, t, nth, independent_lanes_v<F> ? kLanes : 1);
  serial_loop(s.begin, s.end, f);
}

// Thread t's share of a second loop over [0, n), by blocks when f runs by
// blocks; its max as serial_max.
template <class F>
inline double shared_max(int n, int t, int nth, const F& f) {
  const Share s = share(n, t, nth, Blocked<F> ? kBlock : 1);
  return serial_max(s.begin, s.end, f);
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
  detail::on_threads(ex, [&](int t, int nth) {
    const F1 k1 = f1;
    const F2 k2 = f2;
    detail::shared_loop(n1, t, nth, k1);
    detail::sync(ex, t);
    const detail::Share s = detail::share(n2, t, nth);
    for (int i = s.begin; i < s.end; ++i) k2(i);
  });
}

// As parallel_for_then, returning the max over k of f2(k) (>= 0).
template <class F1, class F2>
inline double parallel_for_then_max(SerialExec, int n1, const F1& f1, int n2, const F2& f2) {
  detail::serial_loop(0, n1, f1);
  return detail::serial_max(0, n2, f2);
}

template <class F1, class F2>
inline double parallel_for_then_max(OpenMPExec ex, int n1, const F1& f1, int n2, const F2& f2) {
  return detail::max_on_threads(ex, [&](int t, int nth) {
    const F1 k1 = f1;
    const F2 k2 = f2;
    detail::shared_loop(n1, t, nth, k1);
    detail::sync(ex, t);
    return detail::shared_max(n2, t, nth, k2);
  });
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
  // Chunks of whole packs, or the packs would run only in a band's last run.
  if constexpr (Packs && Packed<F1>) static_assert(kPairChunk % F1::kPackLanes == 0);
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
  // bands' pair loops read. A team runs the pair packs where the kernel
  // says they pay there (kPacksOnBands), their records written by all
  // threads first (a barrier: cheap on a team, not in a region per launch).
  const bool interleave = b.ready && !barrier;
  bool packs = false;
  if constexpr (detail::Packed<F1>) packs = ex.team != nullptr && F1::kPacksOnBands;
  const int n = b.particles[b.count];
  return detail::max_on_threads(ex, [&f1, &f2, bands = b, ex, interleave, packs, barrier, n](int t, int nth) {
    // Copies on this thread's stack: read through the caller's frame, the
    // loops would reload them from lines the caller writes beside them.
    const F1 k1 = f1;
    const F2 k2 = f2;
    const Bands b = bands;
    double m = 0;
    if constexpr (detail::Packed<F1>) {
      if (packs) {
        const detail::Share s = detail::share(n, t, nth);
        detail::prologue_loop(s.begin, s.end, k1);
        detail::sync(ex, t);
      }
    }
    // One band per thread; a team smaller than asked takes several each.
    if (interleave) {
      for (int band = t; band < b.count; band += nth)
        m = std::max(m, packs ? detail::interleaved<true>(b, band, k1, k2) : detail::interleaved(b, band, k1, k2));
    } else {
      for (int band = t; band < b.count; band += nth) {
        if (packs) detail::serial_loop<true>(b.pairs[band], b.pairs[band + 1], k1);
        else detail::serial_loop(b.pairs[band], b.pairs[band + 1], k1);
      }
      if (barrier) detail::sync(ex, t);
      for (int band = t; band < b.count; band += nth)
        m = std::max(m, detail::serial_max(b.particles[band], b.particles[band + 1], k2));
    }
    return m;
  });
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
