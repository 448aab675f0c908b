// Contact forces and torques, and the sampled measurements built on them.
//
// Pair buffer plus fixed-order gather (docs/ARCHITECTURE.md, "Determinism"):
// (a) each listed pair is evaluated once, in canonical order (lower particle
// id as "i"), into its own slot; (b) each particle sums its slots in its
// full-list row order, the higher id negating the force, so F_ji = -F_ij
// bitwise. No kernel writes another
// index's data (no atomics, GPU-friendly) and the sums are bitwise identical
// for any number of threads.
//
//   F_i   = sum_j F_ij                          (seed eq. for F_i^el)
//   tau_i = sum_j s_ij x F_ij                   (seed eq. for tau_i^el)
// Work per pair: one spine_closest (four clamped projections, ~60 flops),
// one sqrt and one division; memory: 6 doubles of j gathered.
#pragma once

#include <type_traits>

#include "kernels/box.hpp"
#include "kernels/neighbor.hpp"
#include "kernels/simd.hpp"
#include "kernels/views.hpp"

// The hot loop bodies must have the contact law inlined: once several stages
// launch the same pair kernel, g++ 12 keeps spine_closest and rod_contact out
// of line (a call, a 48-byte struct through memory and lost overlap between
// pairs). flatten inlines the whole call tree
// of one body; other compilers ignore it. always_inline puts that body in
// the launcher's loop, which `omp simd` needs to vectorise it.
#if defined(__GNUC__) && !defined(__CUDACC__)
#define SPH_FLATTEN [[gnu::flatten, gnu::always_inline]]
#else
#define SPH_FLATTEN
#endif

namespace spheroshear {

SPH_DECLARE_TARGET

// Evaluates pair (lo, hi), id[lo] < id[hi], with d = r_lo - r_hi, of spine
// half-lengths a_lo, a_hi and reach `range` (R_lo + R_hi and its inverse).
// Returns false when the two are not in contact. The precision of the
// geometry and the law is that of c (Real, deduced): the separation is always
// formed in double (positions are O(L): a difference of float positions would
// carry an error of ~L eps_f ~ 2e-6), then it, u_i, u_j, A and the reach are
// rounded to Real. For double the casts are identities, so the double path is
// unchanged.
template <class T, class Real>
SPH_FN bool pair_contact_sized(const ParticleView& p, const LeesEdwardsBox& box, int lo, int hi,
                               double a_lo, double a_hi, ContactRangeT<double> range, double& dx,
                               double& dy, PairContactT<Real>& c) {
  dx = p.x[lo] - p.x[hi];
  dy = p.y[lo] - p.y[hi];
  box.min_image<T::sheared>(dx, dy);
  const Real rdx = static_cast<Real>(dx), rdy = static_cast<Real>(dy);
  const ContactRangeT<Real> rr{static_cast<Real>(range.d), static_cast<Real>(range.inv_d)};
  if constexpr (T::rods) {
    return rod_contact<typename T::Law, Real>(rdx, rdy, static_cast<Real>(p.ux[lo]), static_cast<Real>(p.uy[lo]),
                                              static_cast<Real>(a_lo), static_cast<Real>(p.ux[hi]),
                                              static_cast<Real>(p.uy[hi]), static_cast<Real>(a_hi), rr, c);
  } else {
    (void)a_lo;
    (void)a_hi;
    return disk_contact<typename T::Law, Real>(rdx, rdy, rr, c);
  }
}

// The same with the sizes read from the particle arrays.
template <class T, class Real>
SPH_FN bool pair_contact(const ParticleView& p, const LeesEdwardsBox& box, int lo, int hi,
                         double& dx, double& dy, PairContactT<Real>& c) {
  return pair_contact_sized<T>(p, box, lo, hi, T::rods ? p.A<T>(lo) : 0.0, T::rods ? p.A<T>(hi) : 0.0,
                               contact_range(p.R<T>(lo), p.R<T>(hi)), dx, dy, c);
}

// Pair q of the pair buffer (kernels/neighbor.hpp PairView), in the canonical
// order the buffer stores (lo the lower id). Bidisperse sizes and reaches come
// from the buffer's own arrays, read in order, instead of four gathers from
// the particle arrays and a division per pair; they are the bits
// pair_contact would compute.
template <class T, class Real>
SPH_FN bool buffer_pair_contact(const ParticleView& p, const PairView& pairs, const LeesEdwardsBox& box,
                                int q, double& dx, double& dy, PairContactT<Real>& c) {
  if constexpr (T::mono) {
    return pair_contact<T>(p, box, pairs.lo[q], pairs.hi[q], dx, dy, c);
  } else {
    return pair_contact_sized<T>(p, box, pairs.lo[q], pairs.hi[q], T::rods ? pairs.a_lo[q] : 0.0,
                                 T::rods ? pairs.a_hi[q] : 0.0, {pairs.d[q], pairs.inv_d[q]}, dx, dy, c);
  }
}

// Row i of the list: its entries are [base, base + count) of the list and of
// the slot map (kernels/neighbor.hpp PairFillKernel). The gathers of the
// forces and of the measurements walk rows this way, in row order.
struct RowRange {
  long base;
  int count;
};
SPH_FN RowRange row_range(const NeighborView& nl, int i) { return {static_cast<long>(i) * nl.stride, nl.count[i]}; }

// Per-pair results, two slots per pair: [2 q] is lo's share, [2 q + 1] hi's
// (force -F, stored negated so the gather is a plain sum); zero for a listed
// pair not in contact, so every slot is written each evaluation. A slot
// 2 q + (i is hi) indexes i's force and torque directly.
//
// Crossing events (r = 0) are counted per pair, not gathered: crossings[q]
// adds 2 at each evaluation with r = 0, and its bit 0 (the tally, set by
// PairFillKernel) says whether the pair's count enters the total: 1 for every
// pair but the copy of a pair listed in two bands that its hi particle's band
// holds, so each crossing pair counts once per evaluation for any band count.
// One int per pair, read and written: a separate tally array would be one
// more stream read at every evaluation. An evaluation outside
// the time loop counts into a scratch array that nobody reads, so the kernel
// tests no flag. The host folds the counters into its total (the counts of
// those with bit 0 set) at every sample and before each list build, keeping
// the tallies.
struct PairForceView {
  double* fx;        // 2 per pair
  double* fy;        // 2 per pair
  double* tau;       // 2 per pair
  int* crossings;    // per pair: 2 x crossing evaluations since the last fold, + tally bit
};

// (a) One evaluation per listed pair, in canonical order, in the precision
// T::Real: double, or float for physics.precision = "mixed" (the pair's
// geometry and law in float, its results widened to double in the slots;
// the gather, the integrator and the measurements stay double).
template <class T>
struct PairForceKernel {
  using Real = typename T::Real;
  ParticleView p;
  PairView pairs;
  PairForceView out;
  LeesEdwardsBox box;
  // The records of the state that `pack` reads, (x, y, ux, uy) per particle,
  // written by `prologue` (CPU launchers; unused elsewhere).
  double* rec = nullptr;

  // Pairs are independent (slot q is written by q alone), so launchers run
  // this loop with `omp simd` (kernels/launch.hpp); the body is straight-line
  // (selects only), which lets g++ if-convert and vectorise it. Each lane does
  // the scalar operations, so results do not depend on the vector width.
  static constexpr bool independent_lanes = true;

  SPH_FLATTEN SPH_FN void operator()(int q) const {
    double dx, dy;
    PairContactT<Real> c;
    const bool touching = buffer_pair_contact<T>(p, pairs, box, q, dx, dy, c);
    // hi's share is -v, bitwise what the gather's former x + (-1) * v added;
    // in mixed precision v is the float result widened exactly, then negated.
    const double fx = touching ? static_cast<double>(c.fx) : 0.0;
    const double fy = touching ? static_cast<double>(c.fy) : 0.0;
    out.fx[2 * q] = fx;
    out.fx[2 * q + 1] = -fx;
    out.fy[2 * q] = fy;
    out.fy[2 * q + 1] = -fy;
    if constexpr (T::rods) {
      out.tau[2 * q] = touching ? static_cast<double>(c.tau_i) : 0.0;
      out.tau[2 * q + 1] = touching ? static_cast<double>(c.tau_j) : 0.0;
    }
    // c.branch is kBranchCrossing exactly when r = 0. Testing r, as a Real
    // select, keeps the branch code and bool selects out of this loop: g++ 12
    // does not vectorise a select between two comparison results. The 2 is
    // applied after the conversion: with the select giving 0 or 2 directly,
    // g++ 12 does not vectorise the rods' loop (checked with objdump).
    out.crossings[q] += static_cast<int>(touching ? (c.r > 0 ? Real(0) : Real(1)) : Real(0)) * 2;
  }

#if !defined(SPHEROSHEAR_OFFLOAD)
  // The CPU launchers' packs (kernels/launch.hpp serial_loop): pairs [q, q +
  // kPackLanes) at once, 8 in double and 16 in mixed precision, the contact
  // as the scalar body's operations lane by lane (kernels/simd.hpp), so the
  // slots hold the same bits. lo's and hi's positions and orientations come
  // from records of the state, 4 doubles per particle that `prologue`
  // copies before any pair: one vector load per lane and a transpose,
  // instead of a load and an insert per lane and field (8 fields for rods).
  // The separation is formed in double and rounded to Real, as the scalar
  // body does; the slots are stored interleaved, whole vectors of doubles.
  // Rods only: disks read 2 fields per particle, which the scalar body's
  // loads and inserts bring in faster than a records pass and its
  // transposes (docs/performance.md, "The pair kernel by packs").
  static constexpr bool kPacked = T::rods;
  using Pack = PackOf<Real>;
  static constexpr int kPackLanes = kLanes * Pack::halves;
  // Several bands on a team: the packs need the records written by every
  // thread first (a prologue and a barrier per evaluation). Packs of 16
  // floats gain more than that costs; packs of 8 doubles gain less, so
  // double runs the scalar body there (docs/performance.md, "Packs at
  // several bands").
  static constexpr bool kPacksOnBands = Pack::halves > 1;
  // Inlined, so its loop vectorises: out of line it was a call per particle.
  SPH_FLATTEN void prologue(int i) const
    requires kPacked
  {
    rec[4 * i] = p.x[i];
    rec[4 * i + 1] = p.y[i];
    rec[4 * i + 2] = p.ux[i];
    rec[4 * i + 3] = p.uy[i];
  }
  void pack(int q) const
    requires kPacked
  {
    using P = typename Pack::type;
    constexpr int H = Pack::halves;
    Vd8 dx[H], dy[H], uxl[H], uyl[H], uxh[H], uyh[H], alo[H], ahi[H], d[H], inv_d[H];
    for (int h = 0; h < H; ++h) {
      const int qh = q + kLanes * h;
      Vd8 xl, yl, xh, yh;
      load_records4(rec, pairs.lo + qh, xl, yl, uxl[h], uyl[h]);
      load_records4(rec, pairs.hi + qh, xh, yh, uxh[h], uyh[h]);
      dx[h] = xl - xh;
      dy[h] = yl - yh;
      box.min_image<T::sheared>(dx[h], dy[h]);
      if constexpr (!T::mono) {
        d[h] = Vd8::load(pairs.d + qh);
        inv_d[h] = Vd8::load(pairs.inv_d + qh);
        alo[h] = Vd8::load(pairs.a_lo + qh);
        ahi[h] = Vd8::load(pairs.a_hi + qh);
      }
    }
    ContactRangeT<P> range;
    P a_lo, a_hi;
    if constexpr (T::mono) {
      const ContactRangeT<double> r0 = contact_range(p.radius0, p.radius0);
      range = {P(static_cast<Real>(r0.d)), P(static_cast<Real>(r0.inv_d))};
      a_lo = a_hi = P(static_cast<Real>(p.half_length0));
    } else {
      range = {Pack::from(d), Pack::from(inv_d)};
      a_lo = Pack::from(alo);
      a_hi = Pack::from(ahi);
    }
    PairContactT<P> c;
    const auto touching = rod_contact<typename T::Law, P>(Pack::from(dx), Pack::from(dy), Pack::from(uxl),
                                                          Pack::from(uyl), a_lo, Pack::from(uxh),
                                                          Pack::from(uyh), a_hi, range, c);
    const P fx = select(touching, c.fx, P(0)), fy = select(touching, c.fy, P(0));
    const P ti = select(touching, c.tau_i, P(0)), tj = select(touching, c.tau_j, P(0));
    for (int h = 0; h < H; ++h) {
      const int qh = q + kLanes * h;
      const Vd8 fxh = Pack::part(fx, h), fyh = Pack::part(fy, h);
      store_interleaved(out.fx + 2 * qh, fxh, -fxh);
      store_interleaved(out.fy + 2 * qh, fyh, -fyh);
      store_interleaved(out.tau + 2 * qh, Pack::part(ti, h), Pack::part(tj, h));
    }
    // Crossings are rare: counted lane by lane when any lane has one.
    const auto cross = touching & !(c.r > P(0));
    if (any(cross))
      for (int l = 0; l < kPackLanes; ++l)
        if (lane(cross, l)) out.crossings[q + l] += 2;
  }
#endif
};

// (b) Particle i sums its slots in its row order: the same order and values
// as an owner-computes loop over the full list, so the sums do not depend on
// the thread count. Branch-free and sign-free: the slot names i's own share
// (hi's is stored negated), so an entry is one index load and two (disks) or
// three loads and adds.
template <class T>
struct GatherKernel {
  NeighborView nl;
  const int* slot;
  PairForceView pf;  // read only here
  ForceView out;

  SPH_FN void operator()(int i) const {
    double fx = 0, fy = 0, tau = 0;
    const RowRange row = row_range(nl, i);
    for (int k = 0; k < row.count; ++k) {
      const int sl = slot[row.base + k];
      fx += pf.fx[sl];
      fy += pf.fy[sl];
      if constexpr (T::rods) tau += pf.tau[sl];
    }
    out.fx[i] = fx;
    out.fy[i] = fy;
    if constexpr (T::rods) out.tau[i] = tau;
  }
};

// Per-particle halves of the pair sums that a sample needs, each field once.
// The host adds them in particle-id order, so the totals do not depend on the
// thread count.
//   energy  U = sum_pairs U_ij                      (each particle holds half)
//   virial  W_ab = sum_pairs d_a F_b, d = r_i - r_j (Lees-Edwards image), F on i (half)
//   contacts, big-small contacts, parallel-branch contacts (whole at both
//   partners: an integer field counts each pair twice)
// Of<T> is what holds a T: a pointer (MeasureView: per-pair values, per-particle
// sums), a host vector, a kernel's accumulator, or a total
// (host/engine/engine.hpp Measurement). The host (Engine::measure, the offload
// buffers and download) loops over `each` and names no field; a new sum is its
// field and its line in `each` here, its value in MeasurePairKernel::values
// below, and its line in store_measures and MeasureGatherKernel's sums (field
// by field there).
template <template <class> class Of>
struct MeasureSums {
  Of<double> energy{};
  Of<double> wxx{}, wxy{}, wyx{}, wyy{};
  Of<int> contacts{}, contacts_bs{}, parallel_contacts{};

  // f(s.field...) for every field above, in that order.
  template <class F, class... S>
  static constexpr void each(F&& f, S&... s) {
    f(s.energy...);
    f(s.wxx...);
    f(s.wxy...);
    f(s.wyx...);
    f(s.wyy...);
    f(s.contacts...);
    f(s.contacts_bs...);
    f(s.parallel_contacts...);
  }
};

template <class T>
using DevicePointer = T*;
using MeasureView = MeasureSums<DevicePointer>;
template <class T>
using MeasureValue = T;

namespace detail {
constexpr int measure_fields() {
  MeasureView v{};
  int k = 0;
  MeasureView::each([&](auto*) { ++k; }, v);
  return k;
}
}  // namespace detail
// A field declared above but missing from `each` (or the reverse) fails here.
static_assert(sizeof(MeasureView) == detail::measure_fields() * sizeof(void*),
              "MeasureSums::each must visit every field once");

// Stores v at index k of every array of `to`, field by field rather than
// through MeasureSums::each: g++ 12's nvptx compiler fails on each's calls
// inlined into a target region.
SPH_FN void store_measures(const MeasureSums<MeasureValue>& v, const MeasureView& to, int k) {
  to.energy[k] = v.energy;
  to.wxx[k] = v.wxx;
  to.wxy[k] = v.wxy;
  to.wyx[k] = v.wyx;
  to.wyy[k] = v.wyy;
  to.contacts[k] = v.contacts;
  to.contacts_bs[k] = v.contacts_bs;
  to.parallel_contacts[k] = v.parallel_contacts;
}

// A sample's two loops over the pair buffer, as a force evaluation's:
// (a) each listed pair once, in canonical order (buffer_pair_contact), its
// share of every sum into per-pair arrays (one entry per pair: both partners
// hold the same half); (b) each particle adds its entries in its row order
// (row_range). Per particle that is the order and the values of a
// loop over its full row that evaluates each neighbour, adding nothing for a
// pair not in contact (a sum that starts at +0 is never -0, so adding +0
// leaves it unchanged), at one evaluation per pair instead of two. Always
// double (T is the double traits), as the integrator.
//
// Entry `pairs` of each per-pair array (the PairFillKernel NaN slot's pair,
// read only by an asymmetric row of a non-finite configuration) holds NaN,
// or 0 for a count: the host sets it, the pair loop never writes it.
template <class T>
struct MeasurePairKernel {
  ParticleView p;
  PairView pairs;
  MeasureView out;  // per pair
  LeesEdwardsBox box;

  // A sample's loop, with an early exit per pair: launched without `omp
  // simd` (kernels/launch.hpp reads this flag from every first-loop kernel).
  static constexpr bool independent_lanes = false;

  SPH_FN MeasureSums<MeasureValue> values(int q) const {
    MeasureSums<MeasureValue> v;
    double dx, dy;
    PairContact c;
    if (!buffer_pair_contact<T>(p, pairs, box, q, dx, dy, c)) return v;
    v.energy = 0.5 * c.energy;
    v.wxx = 0.5 * dx * c.fx;
    v.wxy = 0.5 * dx * c.fy;
    v.wyx = 0.5 * dy * c.fx;
    v.wyy = 0.5 * dy * c.fy;
    v.contacts = 1;
    v.contacts_bs = p.type_id[pairs.lo[q]] != p.type_id[pairs.hi[q]];
    v.parallel_contacts = c.branch == kBranchParallel;
    return v;
  }

  SPH_FN void operator()(int q) const { store_measures(values(q), out, q); }
};

struct MeasureGatherKernel {
  NeighborView nl;
  const int* slot;
  MeasureView pairs;  // MeasurePairKernel's per-pair values, read only here
  MeasureView out;    // per particle

  // Field by field, as store_measures.
  SPH_FN void operator()(int i) const {
    MeasureSums<MeasureValue> s;
    const RowRange row = row_range(nl, i);
    for (int k = 0; k < row.count; ++k) {
      const int q = slot[row.base + k] >> 1;
      s.energy += pairs.energy[q];
      s.wxx += pairs.wxx[q];
      s.wxy += pairs.wxy[q];
      s.wyx += pairs.wyx[q];
      s.wyy += pairs.wyy[q];
      s.contacts += pairs.contacts[q];
      s.contacts_bs += pairs.contacts_bs[q];
      s.parallel_contacts += pairs.parallel_contacts[q];
    }
    store_measures(s, out, i);
  }
};

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
