// Engine implementation: array ownership, the launch sequence of one step,
// neighbor-list management and the compile-time choice of kernels.
#include "host/engine/engine.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include "host/base/cell_bins.hpp"
#include "host/engine/device_array.hpp"
#include "kernels/forces.hpp"
#include "kernels/integrate.hpp"
#include "kernels/launch.hpp"
#include "kernels/launch_kokkos.hpp"
#include "kernels/launch_offload.hpp"
#include "kernels/neighbor.hpp"

namespace spheroshear {

struct KernelTable;

// The host's copy of a per-particle measure array (MeasureSums<HostArray>).
template <class T>
using HostArray = std::vector<T>;

struct Engine::Data {
  EngineParams p;
  ParticleState s;
  std::int64_t step = 0;
  // Scratch of the time loop, allocated once.
  std::vector<double> xp, yp, uxp, uyp, k1x, k1y, k1w, fx, fy, tau;
  // Neighbor list (fixed-width rows) and cells.
  std::vector<int> nl_count, nl_list;
  int stride = 16;
  // Cell of each particle, and the particles grouped by cell (by id within
  // a cell): the list build's bins, and the spatial sort's between builds.
  std::vector<int> cell;
  CellBins bins;
  // Pair buffer, rebuilt with the list: half list, slot map, per-pair results.
  std::vector<int> pair_lo, pair_hi, pair_start, slot;
  std::vector<double> pair_alo, pair_ahi, pair_d, pair_inv_d;  // sizes per pair (PairView)
  // Bands of the OpenMP backend (kernels/launch.hpp Bands): per-thread
  // particle ranges and their pairs; one band, and no `band` array, for every
  // other launcher and for one thread.
  std::vector<int> band, band_pairs{0, 0}, band_particles{0, 0};
  std::vector<double> pf_fx, pf_fy, pf_tau;
  // A sample's per-pair values (kernels/forces.hpp MeasurePairKernel): one
  // entry per pair and the entry of the NaN slot's pair.
  MeasureSums<HostArray> pair_measures;
  // Crossing evaluations per pair since the last fold, and which copy of a
  // pair counts (kernels/forces.hpp PairForceView).
  std::vector<int> pair_crossings;  // PairForceView: 2 x count + tally bit
  std::vector<int> pair_uncounted;  // the same for evaluations that count nothing: never read
  // Rebuild-test value m of the state at step disp_step, measured by the loop
  // that produced that state, so the check at the start of the next step costs
  // no pass of its own. Invalid once the list or the state changes otherwise.
  double disp_m = 0;
  std::int64_t disp_step = 0;
  bool disp_valid = false;
  CellGrid grid{};
  NeighborReference ref;
  bool rebuild_pending = true;
  std::int64_t rebuild_count = 0;
  std::int64_t crossing_base = 0;
  std::int64_t force_evals = 0;
  // Adaptive Heun-Euler (Method::Adaptive): time, landed tick, controller and
  // the copy of S(t) a rejected attempt restores; stage_dt is the step the
  // kernels use (p.dt for the fixed methods).
  bool adaptive = false;
  double t = 0;
  std::int64_t tick = 0;
  double h = 0.02;
  std::int64_t rejected = 0, dt_min_accepts = 0;
  double stage_dt = 0.02;
  std::vector<double> bx, by, bux, buy, btheta, err;
  double reach = 0;      // max centre-to-centre list range: max(2A + 2R) + skin
  double range = 0;      // max centre-to-centre contact range
  double radius0 = 0.5, half_length0 = 0, inv_inertia0 = 0;
  const KernelTable* k = nullptr;
  // Spatial sorting: the arrays above hold the particles in cell order,
  // re-sorted at the list rebuilds that start a step (sort_by_cell), so that
  // neighbours are near in memory and each thread's share of the particles
  // is a band of the box. id[k] is the particle (scene order) at index k,
  // at[i] the index of particle i. Kernels order every pair by id, so no
  // result depends on the storage order.
  std::vector<int> id, at;
  // What the public accessors return, in particle order: copies refreshed
  // when `version` (bumped by anything that changes the state or the forces)
  // has moved; after mutable_state() `pub` holds the caller's edits until
  // take_edits() stores them back.
  std::int64_t version = 0;
  mutable ParticleState pub;
  mutable std::int64_t pub_version = -1;
  mutable std::vector<double> pub_fx, pub_fy, pub_tau;
  mutable std::int64_t pub_forces_version = -1;
  bool pub_edit = false;

  // Index-order copy <-> particle-order copy of one array.
  template <class V>
  void to_particle_order(const V& a, V& out) const {
    out.resize(a.size());
    for (std::size_t k = 0; k < a.size(); ++k) out[id[k]] = a[k];
  }
  template <class V>
  void to_index_order(const V& a, V& out) const {
    out.resize(a.size());
    for (std::size_t k = 0; k < out.size(); ++k) out[k] = a[id[k]];
  }
  void publish_state() const {
    if (pub_edit || pub_version == version) return;
    ParticleState::each_array([&](const char*, auto& stored, auto& out) { to_particle_order(stored, out); }, s, pub);
    pub_version = version;
  }
  void publish_forces() const {
    if (pub_forces_version == version) return;
    to_particle_order(fx, pub_fx);
    to_particle_order(fy, pub_fy);
    to_particle_order(tau, pub_tau);
    pub_forces_version = version;
  }
  // Stores edits made through mutable_state() (the list stays valid: the
  // caller requests a rebuild if it moved particles far).
  void take_edits() {
    if (!pub_edit) return;
    ParticleState::each_array([&](const char*, auto& stored, auto& in) { to_index_order(in, stored); }, s, pub);
    pub_edit = false;
    ++version;
    pub_version = version;
    disp_valid = false;
  }
  // Offload backend only (null otherwise): the device copies of the arrays
  // above. The device holds the newest values between calls; host_stale
  // names the groups (kOnDevice*) kernels have written there since the host
  // copy was last refreshed, device_stale says the host arrays changed
  // (construction, list build, mutable_state) and go up before the next
  // kernel. See "Offload: who owns what" in docs/ARCHITECTURE.md.
  std::unique_ptr<DeviceMirror> dev;
  unsigned host_stale = 0;
  bool device_stale = false;

  LeesEdwardsBox box_at(std::int64_t step_) const {
    return LeesEdwardsBox::make(p.lx, p.ly, gamma_at(step_));
  }
  double strain_at(std::int64_t step_) const {
    return static_cast<double>(step_) * p.shear_rate * p.dt;
  }
  // Number of resets gamma -> gamma - Lx/Ly applied at a given strain.
  double wraps_of(double strain) const {
    const double h = 0.5 * p.lx / p.ly;
    return std::ceil((p.gamma0 + strain - h) / (2 * h));
  }
  double gamma_of(double strain) const {
    const double h = 0.5 * p.lx / p.ly;
    return p.gamma0 + strain - 2 * h * wraps_of(strain);
  }
  double wraps_at(std::int64_t step_) const { return wraps_of(strain_at(step_)); }
  double gamma_at(std::int64_t step_) const { return gamma_of(strain_at(step_)); }
  LeesEdwardsBox box_of(double strain) const { return LeesEdwardsBox::make(p.lx, p.ly, gamma_of(strain)); }
  // The strain of the current state and of the list's build: from the step
  // count (fixed methods) or from the time (adaptive).
  double strain_now() const { return adaptive ? p.shear_rate * t : strain_at(step); }
  double ref_strain() const { return adaptive ? p.shear_rate * ref.time : strain_at(ref.step); }
  LeesEdwardsBox box_now() const { return box_of(strain_now()); }

  ParticleView view(const double* x, const double* y, const double* ux, const double* uy) const {
    ParticleView v;
    v.x = x;
    v.y = y;
    v.ux = ux;
    v.uy = uy;
    v.radius = s.radius.data();
    v.half_length = s.half_length.data();
    v.type_id = s.type_id.data();
    v.id = id.data();
    v.radius0 = radius0;
    v.half_length0 = half_length0;
    v.n = s.size();
    return v;
  }
  ParticleView current_view() const {
    return view(s.x.data(), s.y.data(), s.ux.data(), s.uy.data());
  }
  ParticleView predicted_view() const { return view(xp.data(), yp.data(), uxp.data(), uyp.data()); }
  NeighborView neighbor_view() const { return {nl_count.data(), nl_list.data(), stride}; }
  // Strain since the list was built, at a given step.
  double dstrain_at(std::int64_t step_) const { return strain_at(step_) - strain_at(ref.step); }
  double dstrain_of(double strain) const { return strain - ref_strain(); }
  MotionParams motion() const {
    return {p.shear_rate, p.dI_over_I, inv_inertia0, stage_dt};
  }
};

namespace {

// Offload backend: the arrays kernels write on the device, by group (bits of
// Data::host_stale). The host reads one only after sync_host() of its group.
enum : unsigned {
  kOnDeviceState = 1,      // x, y, ux, uy, theta: every stage, the orientation resync
  kOnDeviceForces = 2,     // fx, fy, tau: every force evaluation
  kOnDeviceCrossings = 4,  // per-pair crossing counters: the time-loop stages
  kOnDeviceScratch = 8,    // predicted state, k1, the adaptive copy of S(t)
  kOnDeviceAll = 15,
};

template <class F>
void for_each_device_written(Engine::Data& d, unsigned groups, F&& f) {
  if (groups & kOnDeviceState)
    for (auto* v : {&d.s.x, &d.s.y, &d.s.ux, &d.s.uy, &d.s.theta}) f(*v);
  if (groups & kOnDeviceForces)
    for (auto* v : {&d.fx, &d.fy, &d.tau}) f(*v);
  if (groups & kOnDeviceCrossings) f(d.pair_crossings);
  if (groups & kOnDeviceScratch)
    for (auto* v : {&d.xp, &d.yp, &d.uxp, &d.uyp, &d.k1x, &d.k1y, &d.k1w, &d.bx, &d.by, &d.bux,
                    &d.buy, &d.btheta})
      f(*v);
}

// Arrays only the host writes (shape, storage order, the list, its
// reference, the pair buffer with its NaN slot): uploaded, never downloaded.
template <class F>
void for_each_host_written(Engine::Data& d, F&& f) {
  for (auto* v : {&d.s.radius, &d.s.half_length, &d.s.inv_inertia, &d.ref.x, &d.ref.y, &d.ref.ux,
                  &d.ref.uy, &d.pf_fx, &d.pf_fy, &d.pf_tau, &d.pair_alo, &d.pair_ahi, &d.pair_d,
                  &d.pair_inv_d})
    f(*v);
  for (auto* v : {&d.s.type_id, &d.id, &d.nl_count, &d.nl_list, &d.slot, &d.pair_lo, &d.pair_hi,
                  &d.pair_uncounted})
    f(*v);
}

// The per-pair crossing counters (host copy, current) into the total; they
// only ever enter as a total. The tally bits stay.
void fold_crossings(Engine::Data& d) {
  for (int& c : d.pair_crossings) {
    if (c & 1) d.crossing_base += c >> 1;
    c &= 1;
  }
}

// Device -> host for the groups asked for that kernels have written: the only
// downloads (sampling, output, checkpoints, and the host's list build).
void sync_host(Engine::Data& d, unsigned groups) {
  const unsigned g = d.host_stale & groups;
  if (!d.dev || !g) return;
  for_each_device_written(d, g, [&](auto& v) { d.dev->download(v); });
  d.host_stale &= ~g;
}

// The host is about to change arrays (a list build, mutable_state): it first
// gets every group back, and everything goes up before the next kernel.
void host_edits(Engine::Data& d) {
  if (!d.dev) return;
  sync_host(d, kOnDeviceAll);
  d.device_stale = true;
}

// Host -> device after host_edits(): every array, since a build may resize
// or reorder any of them (spatial sorting does, at the rebuilds that start a
// step). The adaptive error is written by a kernel before any read, so it is
// only sized.
void sync_device(Engine::Data& d) {
  if (!d.dev || !d.device_stale) return;
  if (d.host_stale) throw std::logic_error("offload: host and device copies both changed");
  for_each_device_written(d, kOnDeviceAll, [&](auto& v) { d.dev->upload(v); });
  for_each_host_written(d, [&](auto& v) { d.dev->upload(v); });
  d.dev->resize(d.err);
  d.device_stale = false;
}

}  // namespace

// The kernels of one ModelTraits x launcher, behind plain function pointers
// chosen once at construction: no branch on the scene in the time loop.
// A stage is one parallel region of two loops: (a) every listed pair, then
// (b) every particle: gather its forces, advance it, and return the
// rebuild-test term of its new state (the launcher takes the max).
struct KernelTable {
  // Forces of a state into fx, fy, tau; crossings not counted.
  void (*forces)(Engine::Data&, const ParticleView&, const LeesEdwardsBox&);
  void (*build)(Engine::Data&, const ParticleView&, const LeesEdwardsBox&);
  double (*displacement)(Engine::Data&, const ParticleView&, const LeesEdwardsBox&, double);
  // Forces at S(t) (box_now) -> k1, S*; returns m of S* (box_next, dstrain).
  double (*predict_stage)(Engine::Data&, const LeesEdwardsBox& box_now,
                          const LeesEdwardsBox& box_next, double dstrain);
  // Forces at S* -> S(t + dt), wrapped; returns m of S(t + dt). With
  // with_error, also the per-particle local error estimate into Data::err.
  double (*correct_stage)(Engine::Data&, const LeesEdwardsBox& box_next, double dstrain,
                          bool with_error);
  // Forces at S(t) -> S(t + dt) in place, wrapped; returns m of S(t + dt).
  double (*euler_stage)(Engine::Data&, const LeesEdwardsBox& box_now,
                        const LeesEdwardsBox& box_next, double dstrain);
  void (*measure)(Engine::Data&, const MeasureView&);
  // u = (cos theta, sin theta) of the current state (the periodic resync).
  void (*resync)(Engine::Data&);
  // max_i of the adaptive error estimate Data::err, +inf for a NaN.
  double (*error_max)(Engine::Data&);
  // Lays the bands and the pair buffer out again from the current rows, for
  // the current thread count (host launchers; Engine::set_threads).
  void (*relayout)(Engine::Data&);
  // Velocities of the current state and forces, in index order, on the host
  // (Engine::velocities: the stages' own velocity(), kernels/integrate.hpp).
  void (*velocities)(const Engine::Data&, double* vx, double* vy, double* w);
};

namespace {

#if defined(SPHEROSHEAR_OFFLOAD)
template <class Exec>
constexpr bool on_device_v = std::is_same_v<Exec, OffloadExec>;
#else
template <class Exec>
constexpr bool on_device_v = false;
#endif

template <class T, class Exec>
struct Kernels {
  // Offload: kernels get device addresses (P), each launch first uploads
  // what the host changed (sync_device) and records what it wrote
  // (wrote); on the other launchers these are the host arrays and no-ops.
  static constexpr bool kDevice = on_device_v<Exec>;

  static Exec exec(const Engine::Data& d) {
    if constexpr (std::is_same_v<Exec, OpenMPExec>) return OpenMPExec{d.p.threads};
    else if constexpr (kDevice) return Exec{d.dev->device()};
    else return Exec{};
  }

  template <class V>
  static auto* P(const Engine::Data& d, V& v) {
    if constexpr (kDevice) return d.dev->get(v);
    else return v.data();
  }
  static void launching(Engine::Data& d) {
    if constexpr (kDevice) sync_device(d);
  }
  static void wrote(Engine::Data& d, unsigned groups) {
    if constexpr (kDevice) d.host_stale |= groups;
  }

  static ParticleView view(const Engine::Data& d, const double* x, const double* y, const double* ux,
                           const double* uy) {
    ParticleView v = d.view(x, y, ux, uy);
    v.radius = P(d, d.s.radius);
    v.half_length = P(d, d.s.half_length);
    v.type_id = P(d, d.s.type_id);
    v.id = P(d, d.id);
    return v;
  }
  static ParticleView current(const Engine::Data& d) {
    return view(d, P(d, d.s.x), P(d, d.s.y), P(d, d.s.ux), P(d, d.s.uy));
  }
  static ParticleView predicted(const Engine::Data& d) {
    return view(d, P(d, d.xp), P(d, d.yp), P(d, d.uxp), P(d, d.uyp));
  }
  // A view the host made (Data::current_view, predicted_view) as the
  // kernels must see it.
  static ParticleView launch_view(const Engine::Data& d, const ParticleView& v) {
    if constexpr (kDevice) {
      if (v.x == d.s.x.data()) return current(d);
      if (v.x == d.xp.data()) return predicted(d);
      throw std::logic_error("offload: a kernel was given a view of arrays the device does not hold");
    } else {
      return v;
    }
  }
  static NeighborView neighbors(const Engine::Data& d) { return {P(d, d.nl_count), P(d, d.nl_list), d.stride}; }
  static PairView pair_view(const Engine::Data& d) {
    return {P(d, d.pair_lo), P(d, d.pair_hi), static_cast<int>(d.pair_lo.size()),
            P(d, d.pair_alo),   P(d, d.pair_ahi), P(d, d.pair_d),   P(d, d.pair_inv_d)};
  }
  static PairForceView pair_force_view(Engine::Data& d, bool count_crossings) {
    return {P(d, d.pf_fx), P(d, d.pf_fy), P(d, d.pf_tau),
            count_crossings ? P(d, d.pair_crossings) : P(d, d.pair_uncounted)};
  }

  // The time-loop stages count crossing events; an evaluation outside it
  // does not.
  static PairForceKernel<T> pair_kernel(Engine::Data& d, const ParticleView& v, const LeesEdwardsBox& box,
                                        bool count_crossings) {
    return {v, pair_view(d), pair_force_view(d, count_crossings), box};
  }
  static GatherKernel<T> gather_kernel(Engine::Data& d) {
    return {neighbors(d), P(d, d.slot), pair_force_view(d, false), {P(d, d.fx), P(d, d.fy), P(d, d.tau)}};
  }
  static DisplacementKernel<T> displacement_kernel(const Engine::Data& d, const ParticleView& v,
                                                   const LeesEdwardsBox& box, double dstrain) {
    return {v, P(d, d.ref.x), P(d, d.ref.y), P(d, d.ref.ux), P(d, d.ref.uy), box, dstrain};
  }

  static void forces(Engine::Data& d, const ParticleView& v, const LeesEdwardsBox& box) {
    launching(d);
    banded_for_then_max(exec(d), bands(d), pair_kernel(d, launch_view(d, v), box, false), gather_kernel(d),
                        false);
    wrote(d, kOnDeviceForces);
  }

  // One band per OpenMP thread; one for every other launcher.
  static int band_count(const Engine::Data& d) {
    if constexpr (std::is_same_v<Exec, OpenMPExec>) return std::max(1, d.p.threads);
    else return 1;
  }
  // Host launchers interleave each band's pairs and particles (Bands::ready);
  // the pair buffer's pair_start says which pairs a block of rows reads.
  static Bands bands(const Engine::Data& d) {
    return {d.band_pairs.data(), d.band_particles.data(), static_cast<int>(d.band_pairs.size()) - 1,
            kDevice ? nullptr : d.pair_start.data()};
  }

  static void build(Engine::Data& d, const ParticleView& v, const LeesEdwardsBox& box) {
    build_list(d, v, box, band_count(d));
  }

  static void build_list(Engine::Data& d, const ParticleView& v, const LeesEdwardsBox& box, int nbands) {
    const int n = v.n;
    // Bin (counting sort, stable in particle index, so the list order is a
    // function of the configuration alone).
    d.cell.resize(n);
    if (!d.grid.all_pairs) {
      BinKernel bin{v.x, v.y, d.grid, box, d.cell.data()};
      parallel_for(exec(d), n, bin);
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
      parallel_for(exec(d), n, k);
      int need = 0;
      for (int i = 0; i < n; ++i) need = std::max(need, d.nl_count[i]);
      if (need <= d.stride) break;
      d.stride = need + need / 4 + 4;
    }
    layout_pairs(d, nbands);
  }

  // Bands and the pair buffer, from the rows: the pairs, their slots and
  // their per-pair sizes. The rows (and so every pair value and every row
  // sum) do not depend on nbands; only which band stores and evaluates which
  // pair does, so laying them out again never changes a result.
  static void layout_pairs(Engine::Data& d, int nbands) {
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
    parallel_for(exec(d), n, UpperCountKernel{d.neighbor_view(), band, d.pair_start.data() + 1});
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
    parallel_for(exec(d), n,
                 PairFillKernel{d.neighbor_view(), d.id.data(), band, d.pair_start.data(), d.pair_lo.data(),
                                d.pair_hi.data(), d.pair_crossings.data(), d.slot.data(), static_cast<int>(2 * np)});
    d.band_pairs.resize(nbands + 1);
    for (int t = 0; t <= nbands; ++t) d.band_pairs[t] = d.pair_start[d.band_particles[t]];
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

  // Offload: the list is built on the host (rare, ~1 per several hundred
  // steps; its count -> scan -> fill and grow-and-retry steps are host
  // code), from host copies of every array the device wrote, by the host
  // threads; build_at then records the reference on the host, and all goes
  // back up before the next kernel (sync_device).
  static void device_build(Engine::Data& d, const ParticleView& v, const LeesEdwardsBox& box) {
    host_edits(d);
    Kernels<T, OpenMPExec>::build_list(d, v, box, 1);
  }

  static double displacement(Engine::Data& d, const ParticleView& v, const LeesEdwardsBox& box,
                             double dstrain) {
    launching(d);
    return parallel_max(exec(d), v.n, displacement_kernel(d, launch_view(d, v), box, dstrain));
  }

  static double predict_stage(Engine::Data& d, const LeesEdwardsBox& box_now,
                              const LeesEdwardsBox& box_next, double dstrain) {
    launching(d);
    PredictKernel<T> predict{d.motion(),
                             P(d, d.s.inv_inertia),
                             P(d, d.s.x),
                             P(d, d.s.y),
                             P(d, d.s.ux),
                             P(d, d.s.uy),
                             P(d, d.fx),
                             P(d, d.fy),
                             P(d, d.tau),
                             {P(d, d.xp), P(d, d.yp), P(d, d.uxp), P(d, d.uyp), nullptr},
                             P(d, d.k1x),
                             P(d, d.k1y),
                             P(d, d.k1w)};
    using F = Fused<GatherKernel<T>, PredictKernel<T>, DisplacementKernel<T>>;
    const F f{gather_kernel(d), predict, displacement_kernel(d, predicted(d), box_next, dstrain)};
    const double m = banded_for_then_max(exec(d), bands(d), pair_kernel(d, current(d), box_now, true), f, false);
    wrote(d, kOnDeviceForces | kOnDeviceCrossings | kOnDeviceScratch);
    return m;
  }

  static double correct_stage(Engine::Data& d, const LeesEdwardsBox& box_next, double dstrain,
                              bool with_error) {
    launching(d);
    CorrectKernel<T> correct{
        d.motion(),  P(d, d.s.inv_inertia), P(d, d.xp),  P(d, d.yp),
        P(d, d.uxp), P(d, d.uyp),           P(d, d.fx),  P(d, d.fy),
        P(d, d.tau), P(d, d.k1x),           P(d, d.k1y), P(d, d.k1w),
        {P(d, d.s.x), P(d, d.s.y), P(d, d.s.ux), P(d, d.s.uy), P(d, d.s.theta)},
        box_next,
        with_error ? P(d, d.err) : nullptr,
        P(d, d.s.radius),
        P(d, d.s.half_length)};
    using F = Fused<GatherKernel<T>, CorrectKernel<T>, DisplacementKernel<T>>;
    const F f{gather_kernel(d), correct, displacement_kernel(d, current(d), box_next, dstrain)};
    const double m = banded_for_then_max(exec(d), bands(d), pair_kernel(d, predicted(d), box_next, true), f, false);
    wrote(d, kOnDeviceState | kOnDeviceForces | kOnDeviceCrossings);
    return m;
  }

  // The pair loop reads S(t) before the particle loop overwrites it (the
  // barrier between the two loops with several bands; with one, each block
  // advances only after every pair that reads it: kernels/launch.hpp
  // Bands), so Euler can advance in place.
  static double euler_stage(Engine::Data& d, const LeesEdwardsBox& box_now,
                            const LeesEdwardsBox& box_next, double dstrain) {
    launching(d);
    EulerKernel<T> euler{d.motion(),
                         P(d, d.s.inv_inertia),
                         P(d, d.fx),
                         P(d, d.fy),
                         P(d, d.tau),
                         {P(d, d.s.x), P(d, d.s.y), P(d, d.s.ux), P(d, d.s.uy), P(d, d.s.theta)},
                         box_next};
    using F = Fused<GatherKernel<T>, EulerKernel<T>, DisplacementKernel<T>>;
    const F f{gather_kernel(d), euler, displacement_kernel(d, current(d), box_next, dstrain)};
    const double m = banded_for_then_max(exec(d), bands(d), pair_kernel(d, current(d), box_now, true), f, true);
    wrote(d, kOnDeviceState | kOnDeviceForces | kOnDeviceCrossings);
    return m;
  }

  // The pair kernel's two loops, over the pair buffer and the rows, with a
  // sample's sums in place of forces; out is per particle, on the host.
  static void measure(Engine::Data& d, const MeasureView& out) {
    launching(d);
    const std::size_t np = d.pair_lo.size();
    MeasureView::each([&](auto& v) {
      using V = typename std::decay_t<decltype(v)>::value_type;
      v.resize(np + 1);
      v[np] = std::is_integral_v<V> ? V(0) : std::numeric_limits<V>::quiet_NaN();
    }, d.pair_measures);
    MeasurePairKernel<T> pairs{current(d), pair_view(d), {}, d.box_now()};
    MeasureGatherKernel gather{neighbors(d), P(d, d.slot), {}, out};
    if constexpr (kDevice) {
      // Device buffers for both, the per-pair ones with their NaN entry;
      // the per-particle halves come back: a sample's copy.
      const int n = d.s.size();
      MeasureSums<HostArray> h;
      DeviceMirror buf(d.dev->device());
      MeasureView::each([&](const auto& v, auto*& dev) {
        buf.upload(v);
        dev = buf.get(v);
      }, d.pair_measures, pairs.out);
      MeasureView::each([&](auto& v, auto*& dev) {
        v.resize(n);
        buf.resize(v);
        dev = buf.get(v);
      }, h, gather.out);
      gather.pairs = pairs.out;
      banded_for_then_max(exec(d), bands(d), pairs, gather, false);
      MeasureView::each([&](auto& v, auto* to) {
        buf.download(v);
        std::copy(v.begin(), v.end(), to);
      }, h, out);
    } else {
      MeasureView::each([&](auto& v, auto*& to) { to = v.data(); }, d.pair_measures, pairs.out);
      gather.pairs = pairs.out;
      banded_for_then_max(exec(d), bands(d), pairs, gather, false);
    }
  }

  // Host launchers run these two serially, as the host loops they replaced did.
  static void resync(Engine::Data& d) {
    launching(d);
    const OrientationKernel k{P(d, d.s.theta), P(d, d.s.ux), P(d, d.s.uy)};
    if constexpr (kDevice) parallel_for(exec(d), d.s.size(), k);
    else parallel_for(SerialExec{}, d.s.size(), k);
    wrote(d, kOnDeviceState);
  }

  static double error_max(Engine::Data& d) {
    launching(d);
    const ErrorBoundKernel k{P(d, d.err)};
    if constexpr (kDevice) return parallel_max(exec(d), d.s.size(), k);
    else return parallel_max(SerialExec{}, d.s.size(), k);
  }

  static void relayout(Engine::Data& d) {
    if constexpr (kDevice) {
      throw std::logic_error("relayout: a device backend keeps one band");
    } else {
      if (d.pair_start.empty()) return;  // no list yet: the first build lays it out
      layout_pairs(d, band_count(d));
    }
  }

  // Serial on the host arrays: a sample's pass, after Engine::velocities has
  // brought the state and forces back from a device.
  static void velocities(const Engine::Data& d, double* vx, double* vy, double* w) {
    const MotionParams mp = d.motion();
    for (int i = 0; i < d.s.size(); ++i)
      velocity<T>(mp, d.s.inv_inertia.data(), i, d.s.y[i], d.s.ux[i], d.s.uy[i], d.fx[i], d.fy[i],
                  T::rods ? d.tau[i] : 0.0, vx[i], vy[i], w[i]);
  }

  static constexpr auto build_entry() {
    if constexpr (kDevice) return &device_build;
    else return &build;
  }

  // The list build, the displacement test, the measurements and the two
  // per-particle loops do not depend on the pair kernel's precision: a mixed
  // table shares the double ones.
  using D = Kernels<typename T::Double, Exec>;
  static constexpr KernelTable table{&forces,        D::build_entry(), &D::displacement, &predict_stage,
                                     &correct_stage, &euler_stage,     &D::measure,      &D::resync,
                                     &D::error_max,  &D::relayout,     &D::velocities};
};

template <class Law, bool Rods, bool Sheared, bool Mono, class Real>
const KernelTable* pick_exec(const EngineParams& p) {
  using T = ModelTraits<Law, Rods, Sheared, Mono, Real>;
  if (p.threads == 0 || p.backend == Backend::Serial) return &Kernels<T, SerialExec>::table;
#if defined(SPHEROSHEAR_KOKKOS)
  if (p.backend == Backend::Kokkos) return &Kernels<T, KokkosExec>::table;
#endif
#if defined(SPHEROSHEAR_OFFLOAD)
  if (p.backend == Backend::Offload) return &Kernels<T, OffloadExec>::table;
#endif
  return &Kernels<T, OpenMPExec>::table;
}

// Mixed precision: the pair kernel's geometry and contact law in float. No
// default branch (-Werror=switch): a new precision must say its type here.
template <class Law, bool Rods, bool Sheared, bool Mono>
const KernelTable* pick_precision(const EngineParams& p) {
  switch (p.precision) {
    case Precision::Double: return pick_exec<Law, Rods, Sheared, Mono, double>(p);
    case Precision::Mixed: return pick_exec<Law, Rods, Sheared, Mono, float>(p);
  }
  throw std::invalid_argument("not a precision");
}

template <class Law, bool Rods, bool Sheared>
const KernelTable* pick_mono(const EngineParams& p) {
  return p.mono ? pick_precision<Law, Rods, Sheared, true>(p)
                : pick_precision<Law, Rods, Sheared, false>(p);
}

template <class Law, bool Rods>
const KernelTable* pick_shear(const EngineParams& p) {
  return p.shear_rate != 0 ? pick_mono<Law, Rods, true>(p) : pick_mono<Law, Rods, false>(p);
}

template <class Law>
const KernelTable* pick_shape(const EngineParams& p) {
  return p.rods ? pick_shear<Law, true>(p) : pick_shear<Law, false>(p);
}

// The law through the one dispatch of kernels/laws.hpp.
const KernelTable* pick_kernels(const EngineParams& p) {
  return with_contact_law(p.law, [&](auto law) { return pick_shape<decltype(law)>(p); });
}

}  // namespace

std::optional<Backend> backend_from_name(std::string_view name) {
  for (const Backend b : {Backend::Serial, Backend::OpenMP, Backend::Kokkos, Backend::Offload})
    if (name == to_string(b)) return b;
  return std::nullopt;
}

Backend default_backend() {
  const char* env = std::getenv("SPHEROSHEAR_BACKEND");
  return env ? backend_from_name(env).value_or(Backend::OpenMP) : Backend::OpenMP;
}

bool backend_available(Backend b) {
#if !defined(SPHEROSHEAR_KOKKOS)
  if (b == Backend::Kokkos) return false;
#endif
#if !defined(SPHEROSHEAR_OFFLOAD)
  if (b == Backend::Offload) return false;
#endif
  (void)b;
  return true;
}

const char* to_string(Backend b) {
  switch (b) {
    case Backend::Serial: return "serial";
    case Backend::Kokkos: return "kokkos";
    case Backend::Offload: return "offload";
    default: return "openmp";
  }
}

double minimum_box_side(const ParticleState& s, double skin) {
  double amax = 0, rmax = 0;
  for (int i = 0; i < s.size(); ++i) {
    amax = std::max(amax, s.half_length[i]);
    rmax = std::max(rmax, s.radius[i]);
  }
  return 2 * (2 * amax + 2 * rmax + skin);
}

Engine::Engine(const EngineParams& params, ParticleState state, std::int64_t step)
    : d_(std::make_unique<Data>()) {
  Data& d = *d_;
  d.p = params;
  d.s = std::move(state);
  d.step = step;
  const int n = d.s.size();
  if (n > 0) {
    d.radius0 = d.s.radius[0];
    d.half_length0 = d.s.half_length[0];
    d.inv_inertia0 = d.s.inv_inertia[0];
  }
  double amax = 0, rmax = 0;
  for (int i = 0; i < n; ++i) {
    amax = std::max(amax, d.s.half_length[i]);
    rmax = std::max(rmax, d.s.radius[i]);
  }
  d.range = 2 * amax + 2 * rmax;
  d.reach = d.range + d.p.skin;
  if (n > 0 && std::min(d.p.lx, d.p.ly) < 2 * d.reach)
    throw std::invalid_argument("box side below twice the neighbor reach");
  const int ncx = static_cast<int>(d.p.lx / d.reach), ncy = static_cast<int>(d.p.ly / d.reach);
  d.grid.all_pairs = ncx < 3 || ncy < 3;
  d.grid.ncx = std::max(ncx, 1);
  d.grid.ncy = std::max(ncy, 1);
  d.grid.inv_wx = d.grid.ncx / d.p.lx;
  d.grid.inv_wy = d.grid.ncy / d.p.ly;
  d.grid.reach = d.reach;
  for (auto* v : {&d.xp, &d.yp, &d.uxp, &d.uyp, &d.k1x, &d.k1y, &d.k1w, &d.fx, &d.fy, &d.tau})
    v->assign(n, 0.0);
  d.id.resize(n);
  std::iota(d.id.begin(), d.id.end(), 0);
  d.at = d.id;
  d.stage_dt = d.p.dt;
  if (d.p.method == Method::Adaptive) {
    if (!(d.p.tolerance > 0) || !(d.p.dt_min > 0) || !(d.p.dt_min <= d.p.dt_max))
      throw std::invalid_argument("adaptive integrator: need tolerance > 0 and 0 < dt_min <= dt_max");
    d.adaptive = true;
    d.h = std::clamp(d.p.dt, d.p.dt_min, d.p.dt_max);
    d.tick = step;  // a fresh engine starts at tick = step (0); resume sets the state
    d.t = static_cast<double>(step) * d.p.dt;
    for (auto* v : {&d.bx, &d.by, &d.bux, &d.buy, &d.btheta, &d.err}) v->assign(n, 0.0);
  }
  // Rods need u; disks keep u = (1, 0) so the arrays are always valid.
  d.s.ux.resize(n);
  d.s.uy.resize(n);
  for (int i = 0; i < n; ++i) {
    d.s.ux[i] = std::cos(d.s.theta[i]);
    d.s.uy[i] = std::sin(d.s.theta[i]);
  }
  if (!backend_available(d.p.backend))
    throw std::invalid_argument(std::string("backend ") + to_string(d.p.backend) +
                                " is not in this build (configure with -DSPHEROSHEAR_ENABLE_" +
                                (d.p.backend == Backend::Offload ? "OFFLOAD" : "KOKKOS") + "=ON)");
#if defined(SPHEROSHEAR_KOKKOS)
  // Kokkos is initialised once per process, by the first engine that needs it.
  if (d.p.backend == Backend::Kokkos && d.p.threads != 0 && !Kokkos::is_initialized()) {
    Kokkos::initialize();
    std::atexit([] { Kokkos::finalize(); });
  }
#endif
  d.k = pick_kernels(d.p);
  if (d.p.backend == Backend::Offload && d.p.threads != 0) {
    // The start-up check (once per process) throws when offloading is
    // mandatory and no device works; otherwise its device holds the arrays,
    // uploaded before the first kernel.
    d.dev = std::make_unique<DeviceMirror>(offload_self_check().device);
    d.device_stale = true;
  }
}

Engine::~Engine() = default;
Engine::Engine(Engine&&) noexcept = default;
Engine& Engine::operator=(Engine&&) noexcept = default;

namespace {

// u and theta share every increment but round differently; resetting u from
// theta every kResyncEvery steps (by step count, so restarts and sampling do
// not change the schedule) bounds their drift to ~sqrt(1024) roundings.
constexpr std::int64_t kResyncEvery = 1024;

void resync_orientation(Engine::Data& d) {
  d.k->resync(d);
  d.disp_valid = false;
}

// The adaptive step's copy of S(t), and its restore after a rejection: on
// the device for the offload backend (device to device, no host copy).
void save_state(Engine::Data& d) {
  if (d.dev) {
    sync_device(d);
    d.dev->copy(d.bx, d.s.x);
    d.dev->copy(d.by, d.s.y);
    d.dev->copy(d.bux, d.s.ux);
    d.dev->copy(d.buy, d.s.uy);
    d.dev->copy(d.btheta, d.s.theta);
    d.host_stale |= kOnDeviceScratch;
    return;
  }
  d.bx = d.s.x;
  d.by = d.s.y;
  d.bux = d.s.ux;
  d.buy = d.s.uy;
  d.btheta = d.s.theta;
}

void restore_state(Engine::Data& d) {
  if (d.dev) {
    sync_device(d);
    d.dev->copy(d.s.x, d.bx);
    d.dev->copy(d.s.y, d.by);
    d.dev->copy(d.s.ux, d.bux);
    d.dev->copy(d.s.uy, d.buy);
    d.dev->copy(d.s.theta, d.btheta);
    d.host_stale |= kOnDeviceState;
    return;
  }
  d.s.x = d.bx;
  d.s.y = d.by;
  d.s.ux = d.bux;
  d.s.uy = d.buy;
  d.s.theta = d.btheta;
}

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
  ParticleState::each_array([&](const char*, auto& a) { permute(a); }, d.s);
  for (auto* a : {&d.fx, &d.fy, &d.tau}) permute(*a);
  permute(d.id);
  for (int k = 0; k < n; ++k) d.at[d.id[k]] = k;
  d.disp_valid = false;
}

// Builds the list from v at the strain of build_step (fixed methods) or of
// build_time (adaptive). With `sort` (a build before the step's first
// stage, v the current state) the particles are first sorted by cell.
void build_at(Engine::Data& d, const ParticleView& v, std::int64_t build_step, double build_time = 0,
              bool sort = false) {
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

}  // namespace

// The adaptive Heun-Euler scheme (Method::Adaptive). One call makes one
// accepted step from t towards t_target, never past it, and returns whether
// it landed on t_target (the time is then t_target exactly, not a sum).
//   attempt with h = min(proposal, t_target - t) (h = half the remainder when
//   the proposal would leave a sliver under half a step): the Heun predictor
//   and corrector as in step(), the corrector also writing the local error
//   estimate err_i = (h/2)|k2 - k1| (kernels/integrate.hpp);
//   E = max_i err_i / tolerance (host, index order: thread-count independent);
//   E <= 1 (or h = dt_min): accept; else restore S(t) and retry;
//   next h = h clamp(0.9 E^-1/2, 0.2, 2) (no growth right after a rejection),
//   within [dt_min, dt_max]; a step clipped to land keeps the earlier
//   proposal, so the schedule does not throttle the step size.
// The strain is shear_rate * t, advanced only by accepted steps.
static bool adaptive_step(Engine::Data& d, double t_target) {
  const int n = d.s.size();
  const double kSafety = 0.9, kShrink = 0.2, kGrow = 2.0;
  bool rejected_here = false;
  for (;;) {
    const double remaining = t_target - d.t;
    double h = d.h;
    bool land = false;
    if (h >= remaining) {
      h = remaining;
      land = true;
    } else if (h > 0.5 * remaining) {
      h = 0.5 * remaining;
    }
    const double t_next = land ? t_target : d.t + h;
    if (n == 0) {
      d.t = t_next;
      ++d.step;
      return land;
    }
    if (d.p.rods && d.step % kResyncEvery == 0) resync_orientation(d);
    prepare_list(d);
    save_state(d);
    const double strain_next = d.p.shear_rate * t_next;
    const LeesEdwardsBox box_now = d.box_now();
    const LeesEdwardsBox box_next = d.box_of(strain_next);
    d.stage_dt = h;
    double m = d.k->predict_stage(d, box_now, box_next, d.dstrain_of(strain_next));
    if (exceeds_skin(d, m, d.dstrain_of(strain_next))) build_at(d, d.predicted_view(), d.step + 1, t_next);
    m = d.k->correct_stage(d, box_next, d.dstrain_of(strain_next), true);
    d.force_evals += 2;
    // A NaN estimate counts as +inf (ErrorBoundKernel): E = inf, a rejection.
    const double E = d.k->error_max(d) / d.p.tolerance;
    const bool at_floor = h <= d.p.dt_min;
    if (E <= 1 || at_floor) {
      if (!(E <= 1)) ++d.dt_min_accepts;
      double fac = E > 0 ? std::clamp(kSafety / std::sqrt(E), kShrink, kGrow) : kGrow;
      if (rejected_here) fac = std::min(fac, 1.0);
      const double proposal = std::clamp(h * fac, d.p.dt_min, d.p.dt_max);
      const bool clipped = h < d.h;
      d.h = clipped && !rejected_here ? std::max(proposal, d.h) : proposal;
      remember_displacement(d, m, d.step + 1);
      if (d.wraps_of(strain_next) != d.wraps_of(d.strain_now())) d.rebuild_pending = true;
      d.t = t_next;
      ++d.step;
      d.stage_dt = d.p.dt;
      return land;
    }
    // Rejected: S(t) back, a smaller step.
    restore_state(d);
    d.disp_valid = false;
    ++d.rejected;
    rejected_here = true;
    const double fac = std::isfinite(E) ? std::clamp(kSafety / std::sqrt(E), kShrink, 1.0) : kShrink;
    d.h = std::clamp(h * fac, d.p.dt_min, d.p.dt_max);
  }
}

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

namespace {

// A fixed step (Euler, Heun): the list at S(t), then `stages` (the force
// evaluations of the method, returning m of S(t + dt)), then the step count
// and a pending rebuild when gamma wraps.
template <class Stages>
void fixed_step(Engine::Data& d, Stages&& stages) {
  if (d.s.size() == 0) {
    ++d.step;
    return;
  }
  if (d.p.rods && d.step % kResyncEvery == 0) resync_orientation(d);
  prepare_list(d);
  const std::int64_t next = d.step + 1;
  const double m = stages(d.box_at(d.step), d.box_at(next), next);
  remember_displacement(d, m, next);
  if (d.wraps_at(next) != d.wraps_at(d.step)) d.rebuild_pending = true;
  ++d.step;
}

// One step of each method (Engine::step, through with_method).
void step_with(Engine::Data& d, EulerMethod) {
  fixed_step(d, [&](const LeesEdwardsBox& box_now, const LeesEdwardsBox& box_next, std::int64_t next) {
    const double m = d.k->euler_stage(d, box_now, box_next, d.dstrain_at(next));
    d.force_evals += 1;
    return m;
  });
}

void step_with(Engine::Data& d, HeunMethod) {
  fixed_step(d, [&](const LeesEdwardsBox& box_now, const LeesEdwardsBox& box_next, std::int64_t next) {
    double m = d.k->predict_stage(d, box_now, box_next, d.dstrain_at(next));
    if (exceeds_skin(d, m, d.dstrain_at(next))) build_at(d, d.predicted_view(), next);
    m = d.k->correct_stage(d, box_next, d.dstrain_at(next), false);
    d.force_evals += 2;
    return m;
  });
}

// One accepted step of the controller's size, never past the next tick.
void step_with(Engine::Data& d, AdaptiveMethod) {
  if (adaptive_step(d, static_cast<double>(d.tick + 1) * d.p.dt)) ++d.tick;
}

}  // namespace

void Engine::step() {
  Data& d = *d_;
  d.take_edits();
  ++d.version;
  with_method(d.p.method, [&](auto method) { step_with(d, method); });
}

void Engine::steps(std::int64_t count) {
  for (std::int64_t i = 0; i < count; ++i) step();
}

void Engine::advance_to(std::int64_t target) {
  Data& d = *d_;
  d.take_edits();
  ++d.version;
  if (!d.adaptive) {
    steps(target - d.step);
    return;
  }
  while (d.tick < target) {
    const double t_target = static_cast<double>(target) * d.p.dt;
    if (adaptive_step(d, t_target)) d.tick = target;
  }
}

std::int64_t Engine::tick() const { return d_->adaptive ? d_->tick : d_->step; }

AdaptiveState Engine::adaptive_state() const {
  const Data& d = *d_;
  return {d.t, d.tick, d.h, d.rejected, d.dt_min_accepts};
}

void Engine::set_adaptive_state(const AdaptiveState& a) {
  Data& d = *d_;
  if (!d.adaptive) throw std::invalid_argument("set_adaptive_state: the engine's method is not adaptive");
  d.t = a.time;
  d.tick = a.tick;
  d.h = std::clamp(a.dt, d.p.dt_min, d.p.dt_max);
  d.rejected = a.rejected;
  d.dt_min_accepts = a.dt_min_accepts;
  d.disp_valid = false;
}

std::int64_t Engine::force_evaluations() const { return d_->force_evals; }

void Engine::compute_forces() {
  Data& d = *d_;
  d.take_edits();
  ++d.version;
  if (d.s.size() == 0) return;
  prepare();
  // Outside the time loop: the forces kernel does not count crossing events.
  d.k->forces(d, d.current_view(), d.box_now());
}

Measurement Engine::measure() {
  Data& d = *d_;
  d.take_edits();
  ++d.version;
  Measurement m;
  const int n = d.s.size();
  if (n == 0) return m;
  prepare();
  MeasureSums<HostArray> h;
  MeasureView out;
  MeasureView::each([&](auto& v, auto*& to) {
    v.assign(n, 0);
    to = v.data();
  }, h, out);
  d.k->measure(d, out);
  // Particle order: totals independent of storage order. An integer field
  // counts each pair at both partners.
  MeasureView::each([&](auto& total, const auto& v) {
    for (int j = 0; j < n; ++j) total += v[d.at[j]];
    if constexpr (std::is_integral_v<std::decay_t<decltype(total)>>) total /= 2;
  }, m, h);
  // Fold the per-pair crossing counters into the total so they never
  // overflow (offload: down, folded, the zeros back up: a sample's copy).
  sync_host(d, kOnDeviceCrossings);
  fold_crossings(d);
  if (d.dev) d.dev->upload(d.pair_crossings);
  // Angular velocity of the current state needs its forces (not counted as
  // crossing events).
  d.k->forces(d, d.current_view(), d.box_now());
  std::vector<double> vx, vy, w;
  velocities(vx, vy, w);  // particle order; offload: brings the state and forces to the host
  for (int j = 0; j < n; ++j) {
    const int i = d.at[j];
    m.mean_omega += w[j];
    const double c = d.s.ux[i] * d.s.ux[i] - d.s.uy[i] * d.s.uy[i];
    const double s = 2 * d.s.ux[i] * d.s.uy[i];
    m.mean_cos2 += c;
    m.mean_sin2 += s;
  }
  m.mean_omega /= n;
  m.mean_cos2 /= n;
  m.mean_sin2 /= n;
  return m;
}

void Engine::velocities(std::vector<double>& vx, std::vector<double>& vy,
                        std::vector<double>& w) const {
  sync_host(*d_, kOnDeviceState | kOnDeviceForces);
  d_->take_edits();
  const Data& d = *d_;
  const int n = d.s.size();
  std::vector<double> ix(n), iy(n), iw(n);  // index order
  d.k->velocities(d, ix.data(), iy.data(), iw.data());
  d.to_particle_order(ix, vx);
  d.to_particle_order(iy, vy);
  d.to_particle_order(iw, w);
}

void Engine::request_rebuild() { d_->rebuild_pending = true; }

void Engine::set_threads(int threads) {
  Data& d = *d_;
  if (threads < 1 || d.p.threads < 1 || d.p.backend != Backend::OpenMP)
    throw std::invalid_argument("Engine::set_threads: only between OpenMP thread counts >= 1 (threads " +
                                std::to_string(d.p.threads) + " -> " + std::to_string(threads) + ", backend " +
                                to_string(d.p.backend) + ")");
  if (threads == d.p.threads) return;
  d.p.threads = threads;
  d.k->relayout(d);
}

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
const EngineParams& Engine::params() const { return d_->p; }
const ParticleState& Engine::state() const {
  sync_host(*d_, kOnDeviceState);
  d_->publish_state();
  return d_->pub;
}
ParticleState& Engine::mutable_state() {
  Data& d = *d_;
  host_edits(d);  // offload: everything down; the edits go up before the next kernel
  d.publish_state();
  d.pub_edit = true;  // the caller may move particles: stored back before the next use
  d.disp_valid = false;
  return d.pub;
}
std::int64_t Engine::step_count() const { return d_->step; }
double Engine::strain() const { return d_->strain_now(); }
double Engine::gamma() const { return d_->gamma_of(d_->strain_now()); }
double Engine::gamma_at(std::int64_t s) const { return d_->gamma_at(s); }
double Engine::time() const {
  return d_->adaptive ? d_->t : static_cast<double>(d_->step) * d_->p.dt;
}
std::int64_t Engine::rebuilds() const { return d_->rebuild_count; }
void Engine::set_rebuilds(std::int64_t n) { d_->rebuild_count = n; }

std::int64_t Engine::crossing_events() const {
  sync_host(*d_, kOnDeviceCrossings);
  std::int64_t c = d_->crossing_base;
  for (int v : d_->pair_crossings) c += v & 1 ? v >> 1 : 0;
  return c;
}
void Engine::set_crossing_events(std::int64_t n) {
  sync_host(*d_, kOnDeviceCrossings);
  for (int& v : d_->pair_crossings) v &= 1;  // the tallies stay
  if (d_->dev) d_->dev->upload(d_->pair_crossings);
  d_->crossing_base = n;
}

const std::vector<double>& Engine::forces_x() const {
  sync_host(*d_, kOnDeviceForces);
  d_->publish_forces();
  return d_->pub_fx;
}
const std::vector<double>& Engine::forces_y() const {
  sync_host(*d_, kOnDeviceForces);
  d_->publish_forces();
  return d_->pub_fy;
}
const std::vector<double>& Engine::torques() const {
  sync_host(*d_, kOnDeviceForces);
  d_->publish_forces();
  return d_->pub_tau;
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
