// The host's management of the neighbor list: when it is rebuilt (the
// rebuild test at the start of a step, a pending rebuild after a strain wrap
// or an edit), the spatial sort of the particle storage at the rebuilds that
// start a step, the reference a checkpoint saves and restores, and the
// accessors of the list. The build itself is host/engine/list_build.hpp.
#include <algorithm>
#include <cmath>
#include <type_traits>
#include <utility>
#include <vector>

#include "host/engine/engine_data.hpp"

namespace spheroshear {

using namespace engine_detail;

namespace {

// Spatial sorting: reorders every array that lives across steps into cell
// order (row-major cells, by id within a cell) of the configuration (x, y),
// given in index order. Cells are the list's, so each thread's contiguous
// share of indices is a band of rows of the box: only the particles at the
// band edges are read by the other thread (`step_probe sharing` counts them).
// Skipped with the all-pairs search (a few cells: nothing to gain), so there
// the storage order stays the scene order.
void sort_by_cell(Engine::Data& d, const double* x, const double* y, const LeesEdwardsBox& box) {
  const int n = d.s.size();
  if (!d.p.spatial_sort || d.grid.all_pairs || n < 2) return;
  host_edits(d);  // offload: every array down first; all go up before the next kernel
  d.cell.resize(n);
  const BinKernel bin{x, y, d.grid, box, d.cell.data()};
  for (int i = 0; i < n; ++i) bin(i);
  // By id within a cell; the list build that follows refills the bins.
  d.bins.fill(d.grid.ncx * d.grid.ncy, n, [&](int j) {
    const int i = d.at[j];
    return std::pair{i, d.cell[i]};
  });
  const std::vector<int>& order = d.bins.items;
  bool same = true;
  for (int k = 0; k < n && same; ++k) same = order[k] == k;
  if (same) return;
  std::vector<double> tmp(n);
  std::vector<int> itmp(n);
  auto permute = [&](auto& a) {
    auto& t = [&]() -> auto& {
      if constexpr (std::is_same_v<std::decay_t<decltype(a)>, std::vector<int>>) return itmp;
      else return tmp;
    }();
    for (int k = 0; k < n; ++k) t[k] = a[order[k]];
    std::copy(t.begin(), t.end(), a.begin());  // in place: views keep their pointers
  };
  EngineArrays::each_array(d, [&](const char*, auto& a, ArrayRole r) {
    if (r.sorted) permute(a);
  });
  for (int k = 0; k < n; ++k) d.at[d.id[k]] = k;
  d.disp_valid = false;
}

}  // namespace

namespace engine_detail {

// Builds the list from v at the strain of build_step (fixed methods) or of
// build_time (adaptive). With `sort` (a build before the step's first
// stage, v the current state) the particles are first sorted by cell.
void build_at(Engine::Data& d, const ParticleView& v, std::int64_t build_step, double build_time, bool sort) {
  const LeesEdwardsBox box =
      d.adaptive ? d.box_of(d.p.shear_rate * build_time) : d.box_at(build_step);
  if (sort) sort_by_cell(d, d.s.x.data(), d.s.y.data(), box);
  d.k->build(d, v, box);
  d.ref.time = build_time;
  d.ref.x.assign(v.x, v.x + v.n);
  d.ref.y.assign(v.y, v.y + v.n);
  d.ref.ux.assign(v.ux, v.ux + v.n);
  d.ref.uy.assign(v.uy, v.uy + v.n);
  d.ref.step = build_step;
  d.ref.valid = true;
  d.rebuild_pending = false;
  d.disp_valid = false;
  ++d.rebuild_count;
}

// The rebuild test (kernels/neighbor.hpp) from q = max_i of the kernels'
// squared bound on (na_i + A_i |du_i|): one square root per test, not 2N.
bool exceeds_skin(const Engine::Data& d, double q, double dstrain) {
  const double m = std::sqrt(q);
  return 2 * m + std::fabs(dstrain) * (d.range + 2 * m) >= d.p.skin || !(m == m);
}

void remember_displacement(Engine::Data& d, double m, std::int64_t at_step) {
  d.disp_m = m;
  d.disp_step = at_step;
  d.disp_valid = true;
}

// The list check at the start of a step (Engine::prepare, and the adaptive
// step's attempts): rebuilds from the current state when a rebuild is pending
// or the displacement bound since the build reaches the skin. The bound of
// the state the last stage produced is reused (remember_displacement).
void prepare_list(Engine::Data& d) {
  bool rebuild = d.rebuild_pending || !d.ref.valid;
  if (!rebuild) {
    const double dstrain = d.adaptive ? d.dstrain_of(d.strain_now()) : d.dstrain_at(d.step);
    const double m = d.disp_valid && d.disp_step == d.step
                         ? d.disp_m
                         : d.k->displacement(d, d.current_view(), d.box_now(), dstrain);
    rebuild = exceeds_skin(d, m, dstrain);
  }
  if (rebuild) build_at(d, d.current_view(), d.step, d.t, true);
}

}  // namespace engine_detail

void Engine::prepare() {
  Data& d = *d_;
  d.take_edits();
  if (d.s.size() == 0) return;
  prepare_list(d);
}

void Engine::restore_reference(const NeighborReference& ref) {
  Data& d = *d_;
  d.take_edits();
  if (!ref.valid || ref.x.size() != static_cast<std::size_t>(d.s.size())) {
    request_rebuild();
    return;
  }
  // ref is in particle order: sort by its cells, then build from it in the
  // new index order.
  std::vector<double> rx, ry, rux, ruy;
  d.to_index_order(ref.x, rx);
  d.to_index_order(ref.y, ry);
  sort_by_cell(d, rx.data(), ry.data(),
               d.adaptive ? d.box_of(d.p.shear_rate * ref.time) : d.box_at(ref.step));
  d.to_index_order(ref.x, rx);
  d.to_index_order(ref.y, ry);
  d.to_index_order(ref.ux, rux);
  d.to_index_order(ref.uy, ruy);
  const ParticleView v = d.view(rx.data(), ry.data(), rux.data(), ruy.data());
  const std::int64_t saved = d.rebuild_count;
  build_at(d, v, ref.step, ref.time);
  d.rebuild_count = saved;
  d.rebuild_pending = ref.pending;
}

void Engine::request_rebuild() { d_->rebuild_pending = true; }

NeighborReference Engine::reference() const {
  const Data& d = *d_;
  NeighborReference r = d.ref;
  if (r.valid && r.x.size() == d.id.size()) {  // to particle order
    d.to_particle_order(d.ref.x, r.x);
    d.to_particle_order(d.ref.y, r.y);
    d.to_particle_order(d.ref.ux, r.ux);
    d.to_particle_order(d.ref.uy, r.uy);
  }
  r.pending = d.rebuild_pending;
  return r;
}
std::vector<int> Engine::neighbors(int i) const {
  const Data& d = *d_;
  const int k = d.at[i];
  const int* row = d.nl_list.data() + static_cast<std::size_t>(k) * d.stride;
  std::vector<int> out(row, row + d.nl_count[k]);
  for (int& j : out) j = d.id[j];
  return out;
}

const std::vector<int>& Engine::storage_order() const { return d_->id; }

std::int64_t Engine::list_pairs() const {
  std::int64_t m = 0;
  for (int c : d_->nl_count) m += c;
  return m / 2;
}

}  // namespace spheroshear
