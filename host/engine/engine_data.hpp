// The engine's internals, shared by its files (host/engine/README.md): the
// arrays and bookkeeping of one Engine (Engine::Data), the table of kernels
// chosen at construction (KernelTable), and the steps that more than one
// file of the engine calls. Nothing outside host/engine includes this.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "host/base/cell_bins.hpp"
#include "host/engine/device_array.hpp"
#include "host/engine/engine.hpp"
#include "kernels/forces.hpp"
#include "kernels/integrate.hpp"
#include "kernels/neighbor.hpp"
#include "kernels/team.hpp"

namespace spheroshear {

struct KernelTable;

// The host's copy of a per-particle measure array (MeasureSums<HostArray>).
template <class T>
using HostArray = std::vector<T>;

namespace engine_detail {

// Offload backend: the arrays kernels write on the device, by group (bits of
// Data::host_stale). The host reads one only after sync_host() of its group.
enum : unsigned {
  kOnDeviceState = 1,      // x, y, ux, uy, theta: every stage, the orientation resync
  kOnDeviceForces = 2,     // fx, fy, tau: every force evaluation
  kOnDeviceCrossings = 4,  // per-pair crossing counters: the time-loop stages
  kOnDeviceScratch = 8,    // predicted state, k1, the adaptive copy of S(t)
  kOnDeviceAll = 15,
  kHostWritten = 16,       // only the host writes it: uploaded, never downloaded
  kDeviceSized = 32,       // a kernel writes it before any read: only sized on the device
  kHostOnly = 64,          // never on the device
};

// What the places that treat arrays alike do with one engine array: the
// spatial sort (permute it with the particles or not), the offload copies
// (its group above) and the sizing at construction (who sizes it).
struct ArrayRole {
  bool sorted;      // permuted by the spatial sort (host/engine/neighbor_list.cpp)
  unsigned device;  // kOnDevice* group, kHostWritten, kDeviceSized or kHostOnly
  enum Size {
    State,     // the ParticleState: sized by the state; saved and restored by checkpoints
    Particle,  // n entries from construction
    Adaptive,  // n entries from construction, adaptive method only
    Build,     // sized by the list build (per particle, per pair or per band)
  } size;
};

}  // namespace engine_detail

// Every array of an engine (host/engine/README.md): the state and what the
// time loop, the list and the pair buffer keep beside it. Their roles are
// declared once, in each_array below, which the sort, the offload copies
// and the construction loop over; the size check after it fails to compile
// when an array is added here and not there.
struct EngineArrays {
  ParticleState s;
  // Forces of the last evaluation; scratch of the time loop, allocated once.
  std::vector<double> fx, fy, tau;
  std::vector<double> xp, yp, uxp, uyp, k1x, k1y, k1w;
  // Adaptive Heun-Euler: the copy of S(t) a rejected attempt restores, and
  // the error per particle.
  std::vector<double> bx, by, bux, buy, btheta, err;
  // Neighbor list (fixed-width rows) and cells.
  std::vector<int> nl_count, nl_list;
  // Cell of each particle (the list build's bins, and the spatial sort's
  // between builds).
  std::vector<int> cell;
  // Spatial sorting: the arrays hold the particles in cell order, re-sorted
  // at the list rebuilds that start a step (sort_by_cell), so that
  // neighbours are near in memory and each thread's share of the particles
  // is a band of the box. id[k] is the particle (scene order) at index k,
  // at[i] the index of particle i. Kernels order every pair by id, so no
  // result depends on the storage order.
  std::vector<int> id, at;
  // The list's reference state (positions and orientations at its build).
  NeighborReference ref;
  // Pair buffer, rebuilt with the list: half list, slot map, per-pair results.
  std::vector<int> pair_lo, pair_hi, pair_start, slot;
  std::vector<double> pair_alo, pair_ahi, pair_d, pair_inv_d;  // sizes per pair (PairView)
  // Bands of the OpenMP backend (kernels/launch.hpp Bands): per-thread
  // particle ranges and their pairs; one band, and no `band` array, for every
  // other launcher and for one thread.
  std::vector<int> band, band_pairs{0, 0}, band_particles{0, 0};
  std::vector<double> pf_fx, pf_fy, pf_tau;
  // The records of the state that the CPU's pair packs read, written at the
  // start of each evaluation (kernels/forces.hpp PairForceKernel::prologue).
  std::vector<double> rec;
  // Crossing evaluations per pair since the last fold, and which copy of a
  // pair counts (kernels/forces.hpp PairForceView).
  std::vector<int> pair_crossings;  // PairForceView: 2 x count + tally bit
  std::vector<int> pair_uncounted;  // the same for evaluations that count nothing: never read

  // f(name, array, role) for every array above (a, the arrays of one engine,
  // const or not).
  template <class A, class F>
  static void each_array(A& a, F&& f) {
    using R = engine_detail::ArrayRole;
    using namespace engine_detail;
    ParticleState::each_dynamic([&](const char* n, auto& v) { f(n, v, R{true, kOnDeviceState, R::State}); }, a.s);
    ParticleState::each_constant([&](const char* n, auto& v) { f(n, v, R{true, kHostWritten, R::State}); }, a.s);
    constexpr R forces{true, kOnDeviceForces, R::Particle}, scratch{false, kOnDeviceScratch, R::Particle},
        adaptive{false, kOnDeviceScratch, R::Adaptive}, built{false, kHostWritten, R::Build},
        host{false, kHostOnly, R::Build};
    f("fx", a.fx, forces);
    f("fy", a.fy, forces);
    f("tau", a.tau, forces);
    f("xp", a.xp, scratch);
    f("yp", a.yp, scratch);
    f("uxp", a.uxp, scratch);
    f("uyp", a.uyp, scratch);
    f("k1x", a.k1x, scratch);
    f("k1y", a.k1y, scratch);
    f("k1w", a.k1w, scratch);
    f("bx", a.bx, adaptive);
    f("by", a.by, adaptive);
    f("bux", a.bux, adaptive);
    f("buy", a.buy, adaptive);
    f("btheta", a.btheta, adaptive);
    f("err", a.err, R{false, kDeviceSized, R::Adaptive});
    f("nl_count", a.nl_count, built);
    f("nl_list", a.nl_list, built);
    f("cell", a.cell, host);
    f("id", a.id, R{true, kHostWritten, R::Particle});  // its permutation is the sort
    f("at", a.at, R{false, kHostOnly, R::Particle});     // rebuilt from id after a sort
    f("ref.x", a.ref.x, built);
    f("ref.y", a.ref.y, built);
    f("ref.ux", a.ref.ux, built);
    f("ref.uy", a.ref.uy, built);
    f("pair_lo", a.pair_lo, built);
    f("pair_hi", a.pair_hi, built);
    f("pair_start", a.pair_start, host);
    f("slot", a.slot, built);
    f("pair_alo", a.pair_alo, built);
    f("pair_ahi", a.pair_ahi, built);
    f("pair_d", a.pair_d, built);
    f("pair_inv_d", a.pair_inv_d, built);
    f("band", a.band, host);
    f("band_pairs", a.band_pairs, host);
    f("band_particles", a.band_particles, host);
    f("pf_fx", a.pf_fx, built);
    f("pf_fy", a.pf_fy, built);
    f("pf_tau", a.pf_tau, built);
    f("rec", a.rec, host);
    f("pair_crossings", a.pair_crossings, R{false, kOnDeviceCrossings, R::Build});
    f("pair_uncounted", a.pair_uncounted, built);
  }
  static constexpr int kListed = 9 + 42;  // each_array's lines: ParticleState's and its own
};
// An array declared in EngineArrays (or NeighborReference) and missing from
// each_array fails here: every member is an array but ref's step, time and flags.
static_assert(sizeof(std::vector<int>) == sizeof(std::vector<double>));
static_assert(sizeof(NeighborReference) == 4 * sizeof(std::vector<double>) + 2 * sizeof(std::int64_t) + 8,
              "NeighborReference: a new member must be listed in EngineArrays::each_array");
static_assert(sizeof(EngineArrays) ==
                  EngineArrays::kListed * sizeof(std::vector<double>) + sizeof(NeighborReference) -
                      4 * sizeof(std::vector<double>),
              "EngineArrays::each_array must list every array");

struct Engine::Data : EngineArrays {
  EngineParams p;
  std::int64_t step = 0;
  int stride = 16;  // width of a neighbor-list row
  CellBins bins;
  // A sample's per-pair values (kernels/forces.hpp MeasurePairKernel): one
  // entry per pair and the entry of the NaN slot's pair.
  MeasureSums<HostArray> pair_measures;
  // Rebuild-test value m of the state at step disp_step, measured by the loop
  // that produced that state, so the check at the start of the next step costs
  // no pass of its own. Invalid once the list or the state changes otherwise.
  double disp_m = 0;
  std::int64_t disp_step = 0;
  bool disp_valid = false;
  CellGrid grid{};
  bool rebuild_pending = true;
  std::int64_t rebuild_count = 0;
  std::int64_t crossing_base = 0;
  std::int64_t force_evals = 0;
  // Adaptive Heun-Euler (Method::Adaptive): time, landed tick and controller
  // (the copy of S(t) a rejected attempt restores is in EngineArrays);
  // stage_dt is the step the kernels use (p.dt for the fixed methods).
  bool adaptive = false;
  double t = 0;
  std::int64_t tick = 0;
  double h = 0.02;
  std::int64_t rejected = 0, dt_min_accepts = 0;
  double stage_dt = 0.02;
  double reach = 0;      // max centre-to-centre list range: max(2A + 2R) + skin
  double range = 0;      // max centre-to-centre contact range
  double radius0 = 0.5, half_length0 = 0, inv_inertia0 = 0;
  const KernelTable* k = nullptr;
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
  // The host launchers' threads (OpenMP backend, threads > 1): made at
  // construction and by Engine::set_threads, the caller as thread 0.
  std::unique_ptr<ThreadTeam> team;
  void make_team() {
    team.reset();
    if (p.backend == Backend::OpenMP && p.threads > 1 && p.thread_team) team = std::make_unique<ThreadTeam>(p.threads);
  }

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

namespace engine_detail {

// The offload backend's copies (host/engine/device_sync.cpp, which says what
// each one moves and when); no-ops for the other launchers.
void fold_crossings(Engine::Data& d);
void sync_host(Engine::Data& d, unsigned groups);
void host_edits(Engine::Data& d);
void sync_device(Engine::Data& d);

// The table for the params' scene and launcher (host/engine/engine.cpp).
const KernelTable* pick_kernels(const EngineParams& p);

// When and from what the list is built (host/engine/neighbor_list.cpp): a
// build at a given step's (or time's) strain, the rebuild test, the bound a
// stage measured for the state it produced, and the check that starts a step.
void build_at(Engine::Data& d, const ParticleView& v, std::int64_t build_step, double build_time = 0,
              bool sort = false);
bool exceeds_skin(const Engine::Data& d, double q, double dstrain);
void remember_displacement(Engine::Data& d, double m, std::int64_t at_step);
void prepare_list(Engine::Data& d);

}  // namespace engine_detail
}  // namespace spheroshear
