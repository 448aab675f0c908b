// The floor: the roofline probe of bench_engine (Roofline/<case>/threads:T).
//
// The best force evaluation known on this machine, run on the engine's own
// state, so that Forces/ and Step/ of the same invocation can be read against
// it (docs/performance.md, "The floor: the roofline probe"). It computes what
// Engine::compute_forces computes (harmonic law: F and tau on every particle,
// Lees-Edwards minimum image, the rods' spine-spine closest points with the
// parallel midpoint, the crossing normal and the r = 0 normals) and, before
// it is timed, checks every particle's F and tau against the engine's to
// 1e-12 relative; a probe that disagrees reports an error, not a time.
//
// Layout (the list is built outside the timing, from the engine's positions):
// - particles in cell order, then renumbered within windows of kWindow so
//   that the 8 rows of a block have similar lengths (sliced ELL); entry k of
//   a block's 8 rows is contiguous, short rows padded with a NaN record that
//   no mask accepts;
// - full list (each pair in both rows, each row's sum stored), or half list
//   (each pair in the row of its lower id; the reactions stored by slot,
//   whole vectors, and summed per particle afterwards, a buffered gather: a
//   scatter lane by lane cost 1.3x the whole evaluation): bench_engine runs
//   both;
// - j read from packed records, (x, y, R, id) for disks and (x, y, ux, uy, A,
//   R, id, -) for rods, their positions and orientations copied from the
//   structure-of-arrays state inside every timed evaluation (the sizes and
//   ids, which a step does not change, once): one 256- or 512-bit load per j
//   and an in-register transpose, SIMD over the 8 rows of a block (AVX-512;
//   elsewhere a scalar loop over the same layout, the same operations per
//   lane);
// - minimum image by compares (one image each way for wrapped positions);
// - one sqrt and one division per pair, side by side (1/(d r^2) gives 1/d and
//   1/r); the rare cases (crossing or near-parallel spines, r = 0) behind a
//   branch taken when any lane needs them;
// - two threads: one parallel region for the whole benchmark, the blocks
//   split statically by entries, each thread packing its own copy of the
//   records (no barrier between packing and pairs); a spin barrier before
//   and after each evaluation (and the half list's between pairs and
//   gather), or libomp's barriers (/omp_barrier) to show what they cost.
// A full-list pair is evaluated from both sides, so the sums agree with the
// engine's canonical-order ones to rounding, not bitwise.
#pragma once

#include <benchmark/benchmark.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <limits>
#include <new>
#include <numeric>
#include <string>
#include <vector>

#include "bench/roofline_simd.hpp"
#include "host/engine/engine.hpp"

namespace spheroshear::roofline {

inline constexpr int kLanes = 8;     // rows per block
inline constexpr int kWindow = 256;  // rows renumbered by length within windows of this many (cell order)
inline constexpr double kTolerance = 1e-12;
inline constexpr double kTinyR2 = 1e-200;  // below: r = 0 or 1/(d r^2) near overflow, the exact path

template <class T>
struct Aligned {
  using value_type = T;
  Aligned() = default;
  template <class U>
  Aligned(const Aligned<U>&) {}
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64))); }
  void deallocate(T* p, std::size_t) { ::operator delete(p, std::align_val_t(64)); }
  template <class U>
  bool operator==(const Aligned<U>&) const { return true; }
};
using Doubles = std::vector<double, Aligned<double>>;

struct Box {
  double lx, ly, inv_lx, inv_ly, offset;
};

// The engine's minimum image for wrapped positions (kernels/box.hpp
// LeesEdwardsBox::min_image_wrapped), on the probe's box.
template <class V>
inline void min_image(const Box& b, V& dx, V& dy) {
  LeesEdwardsBox e;
  e.lx = b.lx;
  e.ly = b.ly;
  e.offset = b.offset;
  e.min_image_wrapped(dx, dy);
}

template <class V>
inline V clamp_abs(V v, V a) { return vmin(vmax(v, -a), a); }

// Chord w = p_i - p_j between the closest points of spines i and j (d = c_i -
// c_j) and their parameters s, t: the rules of kernels/geometry.hpp
// (crossing, then parallel overlap midpoint, then the best of the four
// endpoint projections, ties to the first), the first two only when a lane
// needs them.
template <class V>
inline void spine_chord(V dx, V dy, V uix, V uiy, V ai, V ujx, V ujy, V aj, V& s, V& t, V& wx, V& wy) {
  const V uxu = uix * ujy - uiy * ujx;
  const V cj_d = ujx * dy - ujy * dx;
  const V ci_d = uix * dy - uiy * dx;
  const V abs_uxu = vabs(uxu);
  const V uiuj = uix * ujx + uiy * ujy;
  const V d_ui = dx * uix + dy * uiy;
  const V d_uj = dx * ujx + dy * ujy;
  const V s0 = -ai, t0 = clamp_abs(d_uj + s0 * uiuj, aj);
  const V s1 = ai, t1 = clamp_abs(d_uj + s1 * uiuj, aj);
  const V t2 = -aj, s2 = clamp_abs(t2 * uiuj - d_ui, ai);
  const V t3 = aj, s3 = clamp_abs(t3 * uiuj - d_ui, ai);
  const V w0x = dx + s0 * uix - t0 * ujx, w0y = dy + s0 * uiy - t0 * ujy;
  const V w1x = dx + s1 * uix - t1 * ujx, w1y = dy + s1 * uiy - t1 * ujy;
  const V w2x = dx + s2 * uix - t2 * ujx, w2y = dy + s2 * uiy - t2 * ujy;
  const V w3x = dx + s3 * uix - t3 * ujx, w3y = dy + s3 * uiy - t3 * ujy;
  const V r0 = w0x * w0x + w0y * w0y, r1 = w1x * w1x + w1y * w1y;
  const V r2 = w2x * w2x + w2y * w2y, r3 = w3x * w3x + w3y * w3y;
  const auto b1 = r1 < r0;
  V se = select(b1, s1, s0), te = select(b1, t1, t0), re = select(b1, r1, r0);
  const auto b2 = r2 < re;
  se = select(b2, s2, se);
  te = select(b2, t2, te);
  re = select(b2, r2, re);
  const auto b3 = r3 < re;
  se = select(b3, s3, se);
  te = select(b3, t3, te);
  const auto crossing = (vabs(cj_d) < ai * abs_uxu) & (vabs(ci_d) < aj * abs_uxu);
  const auto near = abs_uxu <= V(1e-12);  // kernels/geometry.hpp kParallelTolerance
  const bool rare = any(crossing | near);
  if (rare) {
    const V half = aj * vabs(uiuj);
    const V lo_a = -d_ui - half, hi_a = -d_ui + half;
    const V lo = select(lo_a > -ai, lo_a, -ai), hi = select(hi_a < ai, hi_a, ai);
    const auto parallel = near & (lo <= hi);
    const V s_par = V(0.5) * (lo + hi);
    const V t_par = clamp_abs(d_uj + s_par * uiuj, aj);
    const V s_cross = cj_d / uxu;
    const V t_cross = d_uj + s_cross * uiuj;
    se = select(crossing, s_cross, select(parallel, s_par, se));
    te = select(crossing, t_cross, select(parallel, t_par, te));
  }
  s = se;
  t = te;
  wx = dx + se * uix - te * ujx;
  wy = dy + se * uiy - te * ujy;
  if (rare) {
    wx = select(crossing, V(0), wx);
    wy = select(crossing, V(0), wy);
  }
}

// The harmonic force of disk j on disk i, zero where they do not touch
// (reach = R_i + R_j): |F| = (1 - r/d)/d along d/r; for coincident centres
// the engine's (1, 0) on the lower id, (-1, 0) on the other. For r^2 tiny
// or 0 (never in a bench state) a branch any lane may take.
template <class V>
inline void disk_pair(V dx, V dy, V reach, V idi, V idj, V& fx, V& fy) {
  const V r2 = dx * dx + dy * dy;
  const auto touching = r2 < reach * reach;
  const V r = vsqrt(r2);
  const V q = V(1) / (reach * r2);  // beside the sqrt: 1/d = r^2 q, 1/r = d r q
  const V inv = r * q;
  V inv_d = r2 * q, nx = dx * (reach * inv), ny = dy * (reach * inv);
  const auto tiny = r2 < V(kTinyR2);
  if (any(touching & tiny)) {  // 1/(d r^2) would overflow: divide by r
    const auto zero = r2 == V(0);
    inv_d = select(tiny, V(1) / reach, inv_d);
    nx = select(zero, select(idi < idj, V(1), V(-1)), select(tiny, dx / r, nx));
    ny = select(zero, V(0), select(tiny, dy / r, ny));
  }
  const V fmag = (V(1) - r * inv_d) * inv_d;
  fx = select(touching, fmag * nx, V(0));
  fy = select(touching, fmag * ny, V(0));
}

// The same for rods, with the torques on i and j about their centres.
// Spines at r = 0 take the engine's normal: +-perp(u) of the lower id's
// spine, towards that particle, seen from i.
template <class V>
inline void rod_pair(V dx, V dy, V uix, V uiy, V ai, V ri, V idi, V ujx, V ujy, V aj, V rj, V idj, V& fx,
                     V& fy, V& tau_i, V& tau_j) {
  V s, t, wx, wy;
  spine_chord(dx, dy, uix, uiy, ai, ujx, ujy, aj, s, t, wx, wy);
  const V reach = ri + rj;
  const V r2 = wx * wx + wy * wy;
  const auto touching = r2 < reach * reach;
  const V r = vsqrt(r2);
  const V q = V(1) / (reach * r2);
  const V inv = r * q;
  V inv_d = r2 * q, nx = wx * (reach * inv), ny = wy * (reach * inv);
  const auto tiny = r2 < V(kTinyR2);
  if (any(touching & tiny)) {  // 1/(d r^2) would overflow: divide by r
    const auto zero = r2 == V(0);
    const auto ilo = idi < idj;
    const V px = select(ilo, -uiy, -ujy), py = select(ilo, uix, ujx);
    const V cx = select(ilo, dx, -dx), cy = select(ilo, dy, -dy);  // c_lo - c_hi
    const V sign = select(px * cx + py * cy >= V(0), V(1), V(-1));
    const V si = select(ilo, sign, -sign);
    nx = select(zero, si * px, select(tiny, wx / r, nx));
    ny = select(zero, si * py, select(tiny, wy / r, ny));
    inv_d = select(tiny, V(1) / reach, inv_d);
  }
  const V fmag = (V(1) - r * inv_d) * inv_d;
  fx = select(touching, fmag * nx, V(0));
  fy = select(touching, fmag * ny, V(0));
  tau_i = select(touching, fmag * s * (uix * ny - uiy * nx), V(0));
  tau_j = select(touching, -fmag * t * (ujx * ny - ujy * nx), V(0));
}

class Probe {
 public:
  // From the engine's state (particle order), box and skin; `threads`
  // splits the blocks. Everything here is outside the timing.
  // half: each pair in the row of its lower id only.
  Probe(const Engine& e, int threads, bool half) : half_(half), threads_(threads) {
    const ParticleState& st = e.state();
    const EngineParams& prm = e.params();
    rods_ = prm.rods;
    n_ = st.size();
    box_ = {prm.lx, prm.ly, 1.0 / prm.lx, 1.0 / prm.ly, prm.shear_rate != 0 ? e.gamma() * prm.ly : 0.0};
    std::vector<std::vector<int>> rows = neighbor_rows(st, prm.skin);
    if (half_)
      for (int i = 0; i < n_; ++i) std::erase_if(rows[i], [i](int j) { return j < i; });
    // Renumber: cell order, then by row length (longest first) within windows.
    std::vector<int> order = cell_order(st, prm.skin);
    for (int w0 = 0; w0 < n_; w0 += kWindow)
      std::stable_sort(order.begin() + w0, order.begin() + std::min(n_, w0 + kWindow),
                       [&](int a, int b) { return rows[a].size() > rows[b].size(); });
    id_ = order;
    std::vector<int> q_of(n_);
    for (int q = 0; q < n_; ++q) q_of[id_[q]] = q;
    blocks_ = (n_ + kLanes - 1) / kLanes;
    npad_ = blocks_ * kLanes;
    start_.assign(blocks_ + 1, 0);
    width_.assign(blocks_, 0);
    for (int b = 0; b < blocks_; ++b) {
      for (int l = 0; l < kLanes; ++l) {
        const int q = b * kLanes + l;
        if (q < n_) width_[b] = std::max<int>(width_[b], static_cast<int>(rows[id_[q]].size()));
      }
      start_[b + 1] = start_[b] + kLanes * width_[b];
    }
    nbr_.assign(start_[blocks_], npad_);  // npad_: the NaN record
    for (int b = 0; b < blocks_; ++b)
      for (int l = 0; l < kLanes && b * kLanes + l < n_; ++l) {
        std::vector<int> row;
        for (int j : rows[id_[b * kLanes + l]]) row.push_back(q_of[j]);
        std::sort(row.begin(), row.end());
        for (std::size_t k = 0; k < row.size(); ++k) nbr_[start_[b] + kLanes * k + l] = row[k];
        pairs_ += static_cast<long>(row.size());
      }
    if (!half_) pairs_ /= 2;
    // Static split of the blocks by entries.
    split_.assign(threads_ + 1, blocks_);
    split_[0] = 0;
    for (int t = 1, b = 0; t < threads_; ++t) {
      const long goal = static_cast<long>(start_[blocks_]) * t / threads_;
      while (b < blocks_ && start_[b] < goal) ++b;
      split_[t] = b;
    }
    // The state in probe order, structure of arrays (what the timing packs).
    for (auto* v : {&x_, &y_, &ux_, &uy_, &a_, &r_, &idd_}) v->assign(n_, 0);
    for (int q = 0; q < n_; ++q) {
      const int i = id_[q];
      x_[q] = st.x[i];
      y_[q] = st.y[i];
      ux_[q] = st.ux[i];
      uy_[q] = st.uy[i];
      a_[q] = rods_ ? st.half_length[i] : 0.0;
      r_[q] = st.radius[i];
      idd_[q] = i;
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    rec_.assign(threads_, Doubles(static_cast<std::size_t>(stride()) * (npad_ + 1), nan));
    for (Doubles& r : rec_) pack(r.data(), true);
    for (auto* v : {&fx_, &fy_, &tau_}) v->assign(npad_ + 1, 0);
    if (half_) {
      // Where each particle is a j: its slots, in slot order (a fixed order).
      for (auto* v : {&slot_x_, &slot_y_, &slot_t_}) v->assign(nbr_.size(), 0);
      rev_start_.assign(n_ + 1, 0);
      for (int j : nbr_)
        if (j < n_) ++rev_start_[j + 1];
      for (int q = 0; q < n_; ++q) rev_start_[q + 1] += rev_start_[q];
      rev_slot_.resize(rev_start_[n_]);
      std::vector<int> fill(rev_start_.begin(), rev_start_.end() - 1);
      for (std::size_t e = 0; e < nbr_.size(); ++e)
        if (nbr_[e] < n_) rev_slot_[fill[nbr_[e]]++] = static_cast<int>(e);
    }
  }

  int n() const { return n_; }
  int threads() const { return threads_; }
  long pairs() const { return pairs_; }
  // Share of the block slots holding a pair (1 = no padding).
  double fill() const { return start_[blocks_] > 0 ? (half_ ? 1.0 : 2.0) * pairs_ / start_[blocks_] : 1.0; }

  // Thread t's part of one evaluation: its records, its blocks; for the half
  // list then, after sync() (a barrier of the team), its particles' gather.
  template <class Sync>
  void evaluate(int t, Sync&& sync) {
    double* rec = rec_[t].data();
    pack(rec, false);
    const int b0 = split_[t], b1 = split_[t + 1];
    if (half_) {
      // The reactions go to their slots (whole vectors), then each particle
      // adds those where it is a j: a buffered gather instead of a scatter.
      rods_ ? rod_blocks<true>(rec, b0, b1) : disk_blocks<true>(rec, b0, b1);
      if (threads_ > 1) sync();
      const int q0 = static_cast<int>(static_cast<long>(n_) * t / threads_);
      const int q1 = static_cast<int>(static_cast<long>(n_) * (t + 1) / threads_);
      for (int q = q0; q < q1; ++q) {
        double sx = 0, sy = 0, st = 0;
        for (int k = rev_start_[q]; k < rev_start_[q + 1]; ++k) {
          const int e = rev_slot_[k];
          sx += slot_x_[e];
          sy += slot_y_[e];
          if (rods_) st += slot_t_[e];
        }
        fx_[q] -= sx;
        fy_[q] -= sy;
        if (rods_) tau_[q] += st;
      }
    } else {
      rods_ ? rod_blocks<false>(rec, b0, b1) : disk_blocks<false>(rec, b0, b1);
    }
  }

  // Largest |dF| / max(1, |F|) against the engine's forces (and torques).
  double deviation(const Engine& e) const {
    double worst = 0;
    auto dev = [&](double got, double want) {
      const double d = std::fabs(got - want) / std::max(1.0, std::fabs(want));
      worst = std::max(worst, d == d ? d : std::numeric_limits<double>::infinity());
    };
    for (int q = 0; q < n_; ++q) {
      const int i = id_[q];
      dev(fx_[q], e.forces_x()[i]);
      dev(fy_[q], e.forces_y()[i]);
      if (rods_) dev(tau_[q], e.torques()[i]);
    }
    return worst;
  }

 private:
  int stride() const { return rods_ ? 8 : 4; }

  // The records from the structure-of-arrays state: what a step changes
  // (positions, orientations) at every evaluation, the sizes and ids once.
  void pack(double* rec, bool constants) const {
    if (rods_) {
      for (int q = 0; q < n_; ++q) {
        double* o = rec + 8 * static_cast<long>(q);
        o[0] = x_[q];
        o[1] = y_[q];
        o[2] = ux_[q];
        o[3] = uy_[q];
        if (constants) {
          o[4] = a_[q];
          o[5] = r_[q];
          o[6] = idd_[q];
          o[7] = 0;
        }
      }
    } else {
      for (int q = 0; q < n_; ++q) {
        double* o = rec + 4 * static_cast<long>(q);
        o[0] = x_[q];
        o[1] = y_[q];
        if (constants) {
          o[2] = r_[q];
          o[3] = idd_[q];
        }
      }
    }
  }

  // Blocks b0 .. b1 of the list. Full: each row's sum is stored. Half (one
  // thread): each pair once, in canonical order (the row of the lower id),
  // its reaction on j stored in its slot for evaluate's gather.
  template <bool Half>
  void disk_blocks(const double* rec, int b0, int b1) {
    for (int b = b0; b < b1; ++b) {
      const int* e = nbr_.data() + start_[b];
#if defined(__AVX512F__)
      int self[kLanes];
      for (int l = 0; l < kLanes; ++l) self[l] = b * kLanes + l;
      V8 xi, yi, ri, idi;
      load4x8(rec, self, xi, yi, ri, idi);
      V8 sx = 0.0, sy = 0.0;
      for (int k = 0; k < width_[b]; ++k) {
        V8 xj, yj, rj, idj, fx, fy;
        const int* idx = e + kLanes * k;
        load4x8(rec, idx, xj, yj, rj, idj);
        V8 dx = xi - xj, dy = yi - yj;
        min_image(box_, dx, dy);
        disk_pair(dx, dy, ri + rj, idi, idj, fx, fy);
        sx = sx + fx;
        sy = sy + fy;
        if constexpr (Half) {
          _mm512_store_pd(slot_x_.data() + start_[b] + kLanes * k, fx.v);
          _mm512_store_pd(slot_y_.data() + start_[b] + kLanes * k, fy.v);
        }
      }
      double* ox = fx_.data() + b * kLanes;
      double* oy = fy_.data() + b * kLanes;
      _mm512_store_pd(ox, sx.v);
      _mm512_store_pd(oy, sy.v);
#else
      for (int l = 0; l < kLanes; ++l) {
        const int i = b * kLanes + l;
        const double* pi = rec + 4 * i;
        double sx = 0, sy = 0;
        for (int k = 0; k < width_[b]; ++k) {
          const int j = e[kLanes * k + l];
          const double* pj = rec + 4 * static_cast<long>(j);
          double dx = pi[0] - pj[0], dy = pi[1] - pj[1], fx, fy;
          min_image(box_, dx, dy);
          disk_pair(dx, dy, pi[2] + pj[2], pi[3], pj[3], fx, fy);
          sx += fx;
          sy += fy;
          if constexpr (Half) {
            slot_x_[start_[b] + kLanes * k + l] = fx;
            slot_y_[start_[b] + kLanes * k + l] = fy;
          }
        }
        fx_[i] = sx;
        fy_[i] = sy;
      }
#endif
    }
  }

  template <bool Half>
  void rod_blocks(const double* rec, int b0, int b1) {
    for (int b = b0; b < b1; ++b) {
      const int* e = nbr_.data() + start_[b];
#if defined(__AVX512F__)
      int self[kLanes];
      for (int l = 0; l < kLanes; ++l) self[l] = b * kLanes + l;
      V8 fi[7];
      load8x8(rec, self, fi);
      V8 sx = 0.0, sy = 0.0, st = 0.0;
      for (int k = 0; k < width_[b]; ++k) {
        V8 fj[7], fx, fy, ti, tj;
        const int* idx = e + kLanes * k;
        load8x8(rec, idx, fj);
        V8 dx = fi[0] - fj[0], dy = fi[1] - fj[1];
        min_image(box_, dx, dy);
        rod_pair(dx, dy, fi[2], fi[3], fi[4], fi[5], fi[6], fj[2], fj[3], fj[4], fj[5], fj[6], fx, fy, ti, tj);
        sx = sx + fx;
        sy = sy + fy;
        st = st + ti;
        if constexpr (Half) {
          _mm512_store_pd(slot_x_.data() + start_[b] + kLanes * k, fx.v);
          _mm512_store_pd(slot_y_.data() + start_[b] + kLanes * k, fy.v);
          _mm512_store_pd(slot_t_.data() + start_[b] + kLanes * k, tj.v);
        }
      }
      double* ox = fx_.data() + b * kLanes;
      double* oy = fy_.data() + b * kLanes;
      double* ot = tau_.data() + b * kLanes;
      _mm512_store_pd(ox, sx.v);
      _mm512_store_pd(oy, sy.v);
      _mm512_store_pd(ot, st.v);
#else
      for (int l = 0; l < kLanes; ++l) {
        const int i = b * kLanes + l;
        const double* pi = rec + 8 * i;
        double sx = 0, sy = 0, st = 0;
        for (int k = 0; k < width_[b]; ++k) {
          const int j = e[kLanes * k + l];
          const double* pj = rec + 8 * static_cast<long>(j);
          double dx = pi[0] - pj[0], dy = pi[1] - pj[1], fx, fy, ti, tj;
          min_image(box_, dx, dy);
          rod_pair(dx, dy, pi[2], pi[3], pi[4], pi[5], pi[6], pj[2], pj[3], pj[4], pj[5], pj[6], fx, fy, ti, tj);
          sx += fx;
          sy += fy;
          st += ti;
          if constexpr (Half) {
            slot_x_[start_[b] + kLanes * k + l] = fx;
            slot_y_[start_[b] + kLanes * k + l] = fy;
            slot_t_[start_[b] + kLanes * k + l] = tj;
          }
        }
        fx_[i] = sx;
        fy_[i] = sy;
        tau_[i] = st;
      }
#endif
    }
  }

  // Whether (lo, hi) belongs in the list: spine-spine (disks: centre)
  // distance below R_lo + R_hi + skin, in the engine's canonical order.
  bool in_range(const ParticleState& s, double skin, int lo, int hi) const {
    double dx = s.x[lo] - s.x[hi], dy = s.y[lo] - s.y[hi];
    min_image(box_, dx, dy);
    const double cut = s.radius[lo] + s.radius[hi] + skin;
    if (!rods_) return dx * dx + dy * dy < cut * cut;
    const double outer = cut + s.half_length[lo] + s.half_length[hi];
    if (dx * dx + dy * dy >= outer * outer) return false;
    double sl, sh, wx, wy;
    spine_chord(dx, dy, s.ux[lo], s.uy[lo], s.half_length[lo], s.ux[hi], s.uy[hi], s.half_length[hi], sl, sh, wx,
                wy);
    return wx * wx + wy * wy < cut * cut;
  }

  // Cells of side >= reach (the longest pair's centre distance in range);
  // with fewer than 3 in a direction, a single cell (all pairs).
  struct Cells {
    int ncx = 1, ncy = 1;
    double reach = 0;
    std::vector<int> cell;  // of each particle
  };
  Cells cells(const ParticleState& s, double skin) const {
    Cells c;
    double amax = 0, rmax = 0;
    for (int i = 0; i < n_; ++i) {
      amax = std::max(amax, rods_ ? s.half_length[i] : 0.0);
      rmax = std::max(rmax, s.radius[i]);
    }
    c.reach = 2 * (amax + rmax) + skin;
    c.ncx = static_cast<int>(box_.lx / c.reach);
    c.ncy = static_cast<int>(box_.ly / c.reach);
    if (c.ncx < 3 || c.ncy < 3) c.ncx = c.ncy = 1;
    c.cell.resize(n_);
    for (int i = 0; i < n_; ++i) {
      auto [cx, cy] = cell_xy(c, s.x[i], s.y[i]);
      c.cell[i] = cy * c.ncx + cx;
    }
    return c;
  }
  std::pair<int, int> cell_xy(const Cells& c, double x, double y) const {
    const double k = std::floor(y * box_.inv_ly);
    y -= k * box_.ly;
    x -= k * box_.offset;
    x -= box_.lx * std::floor(x * box_.inv_lx);
    auto coord = [](double v, double w, int nc) { return std::clamp(static_cast<int>(v / w * nc), 0, nc - 1); };
    return {coord(x, box_.lx, c.ncx), coord(y, box_.ly, c.ncy)};
  }

  std::vector<int> cell_order(const ParticleState& s, double skin) const {
    const Cells c = cells(s, skin);
    std::vector<int> order(n_);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return c.cell[a] < c.cell[b]; });
    return order;
  }

  // Full rows by particle id: for each i the cells of rows cy-1..cy+1 within
  // reach in x (across y = 0 or Ly, centred on x_i -+ the offset).
  std::vector<std::vector<int>> neighbor_rows(const ParticleState& s, double skin) const {
    const Cells c = cells(s, skin);
    std::vector<std::vector<int>> in_cell(c.ncx * c.ncy), rows(n_);
    for (int i = 0; i < n_; ++i) in_cell[c.cell[i]].push_back(i);
    auto consider = [&](int i, int j) {
      if (j != i && in_range(s, skin, std::min(i, j), std::max(i, j))) rows[i].push_back(j);
    };
    const double wx = box_.lx / c.ncx;
    for (int i = 0; i < n_; ++i) {
      if (c.ncx == 1) {
        for (int j = 0; j < n_; ++j) consider(i, j);
        continue;
      }
      const int cx0 = c.cell[i] % c.ncx, cy0 = c.cell[i] / c.ncx;
      const double xi = (cx0 + 0.5) * wx;  // a window of the cell's neighbours in x
      for (int dr = -1; dr <= 1; ++dr) {
        int row = cy0 + dr;
        double xc = xi;
        if (row < 0) {
          row += c.ncy;
          xc += box_.offset;
        } else if (row >= c.ncy) {
          row -= c.ncy;
          xc -= box_.offset;
        }
        const int lo = static_cast<int>(std::floor((xc - 0.5 * wx - c.reach) / wx));
        const int hi = static_cast<int>(std::floor((xc + 0.5 * wx + c.reach) / wx));
        for (int cc = lo; cc <= std::min(hi, lo + c.ncx - 1); ++cc) {
          const int cx = ((cc % c.ncx) + c.ncx) % c.ncx;
          for (int j : in_cell[row * c.ncx + cx]) consider(i, j);
        }
      }
    }
    return rows;
  }

  bool rods_ = false, half_ = false;
  int threads_ = 1, n_ = 0, npad_ = 0, blocks_ = 0;
  long pairs_ = 0;
  Box box_{};
  std::vector<int> id_;             // particle id of each probe index
  std::vector<int> start_, width_;  // block b: entries start_[b] .. start_[b+1], width_[b] per row
  std::vector<int> nbr_;            // entry k of row l of block b at start_[b] + 8 k + l
  std::vector<int> split_;          // thread t: blocks split_[t] .. split_[t+1]
  std::vector<double> x_, y_, ux_, uy_, a_, r_, idd_;
  std::vector<Doubles> rec_;        // packed records, one copy per thread, npad_ + 1 (NaN beyond n_)
  Doubles fx_, fy_, tau_;
  Doubles slot_x_, slot_y_, slot_t_;  // half list: each entry's force on i and torque on j
  std::vector<int> rev_start_, rev_slot_;  // half list: particle q is the j of slots rev_slot_[rev_start_[q]..]
};

enum class Sync { Spin, OmpBarrier };
enum class Layout { Full, Half };

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

// A barrier of n threads that spins (no system call): the last to arrive
// starts the next generation.
class SpinBarrier {
 public:
  explicit SpinBarrier(int n) : n_(n) {}
  void wait() {
    const int gen = gen_.load(std::memory_order_acquire);
    if (arrived_.fetch_add(1, std::memory_order_acq_rel) == n_ - 1) {
      arrived_.store(0, std::memory_order_relaxed);
      gen_.store(gen + 1, std::memory_order_release);
    } else {
      while (gen_.load(std::memory_order_acquire) == gen) cpu_relax();
    }
  }

 private:
  int n_;
  std::atomic<int> arrived_{0}, gen_{0};
};

// The benchmark: e has just run compute_forces() on its state. Checks the
// probe against it (same code path and threads as the timing), then times
// one evaluation per iteration. Two threads: one parallel region; an
// evaluation is a barrier, both threads' parts, a barrier.
inline void run(benchmark::State& st, const Engine& e, int threads, Layout layout, Sync sync_kind) {
  if (e.params().law != ContactLaw::Harmonic) {
    st.SkipWithError("the roofline probe implements the harmonic law only");
    return;
  }
  Probe p(e, threads, layout == Layout::Half);
  double worst = 0;
  std::string error;
  if (threads == 1) {
    auto none = [] {};
    p.evaluate(0, none);
    worst = p.deviation(e);
    if (worst <= kTolerance) {
      for (auto _ : st) {
        p.evaluate(0, none);
        benchmark::ClobberMemory();
      }
    }
  } else {
    SpinBarrier bar(threads);
    std::atomic<bool> stop{false};
    int team = 0;
#pragma omp parallel num_threads(threads)
    {
      const int t = omp_get_thread_num();
#pragma omp single
      team = omp_get_num_threads();
      // (single ends in a barrier: every thread sees the team size)
      if (team == threads) {
        auto sync = [&] {
          if (sync_kind == Sync::Spin) {
            bar.wait();
          } else {
#pragma omp barrier
          }
        };
        auto once = [&] {
          sync();
          if (stop.load(std::memory_order_relaxed)) return false;
          p.evaluate(t, sync);
          sync();
          return true;
        };
        if (t == 0) {
          once();
          worst = p.deviation(e);
          if (worst <= kTolerance) {
            for (auto _ : st) {
              once();
              benchmark::ClobberMemory();
            }
          }
          stop.store(true, std::memory_order_relaxed);
          sync();
        } else {
          while (once()) {
          }
        }
      }
    }
    if (team != threads) error = "the roofline probe got " + std::to_string(team) + " threads, not " + std::to_string(threads);
  }
  if (error.empty() && !(worst <= kTolerance)) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "roofline check failed: |dF| / max(1, |F|) = %.3g against the engine (bound %g)",
                  worst, kTolerance);
    error = buf;
  }
  if (!error.empty()) {
    st.SkipWithError(error.c_str());
    return;
  }
  const double it = static_cast<double>(st.iterations());
  st.counters["time_per_pair"] =
      benchmark::Counter(it * p.pairs(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.counters["pairs_per_particle"] = static_cast<double>(p.pairs()) / p.n();
  st.counters["ell_fill"] = p.fill();
  st.counters["check_dev"] = worst;
}

}  // namespace spheroshear::roofline
