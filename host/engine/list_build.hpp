// The list build, on the launcher `ex`: the particles binned by cell
// (host/base/cell_bins.hpp, by id within a cell), the fixed-width rows of
// kernels/neighbor.hpp NeighborBuildKernel, and from the rows the bands and
// the pair buffer the force and measure kernels walk. Templates of the scene's
// ModelTraits and the launcher, instantiated by host/engine/engine.cpp.
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>
#include <utility>

#include "host/engine/engine_data.hpp"
#include "kernels/contact.hpp"
#include "kernels/launch.hpp"
#include "kernels/launch_kokkos.hpp"
#include "kernels/launch_offload.hpp"
#include "kernels/neighbor.hpp"

namespace spheroshear::engine_detail {

// Bands and the pair buffer, from the rows: the pairs, their slots and
// their per-pair sizes. The rows (and so every pair value and every row
// sum) do not depend on nbands; only which band stores and evaluates which
// pair does, so laying them out again never changes a result.
template <class Exec>
void layout_pairs(Engine::Data& d, Exec ex, int nbands) {
  const int n = static_cast<int>(d.nl_count.size());
  // Bands: contiguous runs of whole kBlock blocks, one per thread.
  const int blocks = (n + kBlock - 1) / kBlock;
  nbands = std::max(1, std::min(nbands, blocks));
  d.band_particles.resize(nbands + 1);
  for (int t = 0; t <= nbands; ++t)
    d.band_particles[t] = std::min(n, kBlock * static_cast<int>(static_cast<long>(t) * blocks / nbands));
  d.band.clear();
  if (nbands > 1) {
    d.band.resize(n);
    for (int t = 0; t < nbands; ++t)
      std::fill(d.band.begin() + d.band_particles[t], d.band.begin() + d.band_particles[t + 1], t);
  }
  const int* band = nbands > 1 ? d.band.data() : nullptr;
  // Pair buffer: count -> scan -> fill.
  d.pair_start.assign(n + 1, 0);
  parallel_for(ex, n, UpperCountKernel{d.neighbor_view(), band, d.pair_start.data() + 1});
  for (int i = 0; i < n; ++i) d.pair_start[i + 1] += d.pair_start[i];
  const std::size_t np = static_cast<std::size_t>(d.pair_start[n]);
  d.pair_lo.resize(np);
  d.pair_hi.resize(np);
  d.slot.resize(d.nl_list.size());
  // Two slots per pair plus the NaN slot of PairFillKernel (never written
  // by the pair kernel, which runs over the np pairs).
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (auto* a : {&d.pf_fx, &d.pf_fy, &d.pf_tau}) {
    a->resize(2 * np + 2);
    (*a)[2 * np] = (*a)[2 * np + 1] = nan;
  }
  fold_crossings(d);  // the counters of the old pairs (host copies: device_build synced them)
  d.pair_crossings.resize(np);  // PairFillKernel sets each to its tally bit
  d.pair_uncounted.assign(np, 0);
  parallel_for(ex, n,
               PairFillKernel{d.neighbor_view(), d.id.data(), band, d.pair_start.data(), d.pair_lo.data(),
                              d.pair_hi.data(), d.pair_crossings.data(), d.slot.data(), static_cast<int>(2 * np)});
  d.band_pairs.resize(nbands + 1);
  for (int t = 0; t <= nbands; ++t) d.band_pairs[t] = d.pair_start[d.band_particles[t]];
  d.rec.resize(4 * static_cast<std::size_t>(n));  // the pair packs' records (PairForceKernel::prologue)
  // Sizes per pair (PairView), when particles differ in size.
  if (!d.p.mono) {
    d.pair_alo.resize(np);
    d.pair_ahi.resize(np);
    d.pair_d.resize(np);
    d.pair_inv_d.resize(np);
    for (std::size_t q = 0; q < np; ++q) {
      d.pair_alo[q] = d.s.half_length[d.pair_lo[q]];
      d.pair_ahi[q] = d.s.half_length[d.pair_hi[q]];
      const ContactRangeT<double> r = contact_range(d.s.radius[d.pair_lo[q]], d.s.radius[d.pair_hi[q]]);
      d.pair_d[q] = r.d;
      d.pair_inv_d[q] = r.inv_d;
    }
  }
}

template <class T, class Exec>
void build_list(Engine::Data& d, Exec ex, const ParticleView& v, const LeesEdwardsBox& box, int nbands) {
  const int n = v.n;
  // Bin, stable in particle id, so the list order is a function of the
  // configuration alone.
  d.cell.resize(n);
  if (!d.grid.all_pairs) {
    BinKernel bin{v.x, v.y, d.grid, box, d.cell.data()};
    parallel_for(ex, n, bin);
    // Visited by id: rows independent of storage order.
    d.bins.fill(d.grid.ncx * d.grid.ncy, n, [&](int j) {
      const int i = d.at[j];
      return std::pair{i, d.cell[i]};
    });
  } else {
    d.bins.fill(0, 0, [](int) { return std::pair{0, 0}; });
  }
  // Fill fixed-width rows; grow and retry on overflow, never drop a pair.
  d.nl_count.resize(n);
  for (;;) {
    d.nl_list.resize(static_cast<std::size_t>(n) * d.stride);
    NeighborBuildKernel<T> k{v,        d.grid,   d.bins.start.data(), d.bins.items.data(),
                             box,      d.p.skin, d.nl_count.data(),   d.nl_list.data(),
                             d.stride};
    parallel_for(ex, n, k);
    int need = 0;
    for (int i = 0; i < n; ++i) need = std::max(need, d.nl_count[i]);
    if (need <= d.stride) break;
    d.stride = need + need / 4 + 4;
  }
  layout_pairs(d, ex, nbands);
}

}  // namespace spheroshear::engine_detail
