// Engine construction and the table of kernels (KernelTable): for each
// scene's ModelTraits and each launcher of the build, the stages, the list
// build and the measurements as the kernels of kernels/ launched on the
// engine's arrays, chosen once at construction (pick_kernels), so the time
// loop has no branch on the scene. This is the engine's one file with target
// regions (cmake/Offload.cmake compiles it for the device). The other parts:
// engine_data.hpp (the arrays), stepping.cpp (one step), neighbor_list.cpp
// and list_build.hpp (the list), engine_state.cpp (accessors and samples),
// device_sync.cpp (the offload copies).
#include "host/engine/engine.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "host/engine/device_array.hpp"
#include "host/engine/engine_data.hpp"
#include "host/engine/list_build.hpp"
#include "kernels/forces.hpp"
#include "kernels/integrate.hpp"
#include "kernels/launch.hpp"
#include "kernels/launch_kokkos.hpp"
#include "kernels/launch_offload.hpp"
#include "kernels/neighbor.hpp"

namespace spheroshear {

using namespace engine_detail;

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
    if constexpr (std::is_same_v<Exec, OpenMPExec>) return OpenMPExec{d.p.threads, d.team.get()};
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
    PairForceKernel<T> k{v, pair_view(d), pair_force_view(d, count_crossings), box};
    if constexpr (!kDevice) k.rec = d.rec.data();
    return k;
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
    build_list<T>(d, exec(d), v, box, band_count(d));
  }

  // Offload: the list is built on the host (rare, ~1 per several hundred
  // steps; its count -> scan -> fill and grow-and-retry steps are host
  // code), from host copies of every array the device wrote, by the host
  // threads; build_at then records the reference on the host, and all goes
  // back up before the next kernel (sync_device).
  static void device_build(Engine::Data& d, const ParticleView& v, const LeesEdwardsBox& box) {
    host_edits(d);
    build_list<T>(d, OpenMPExec{d.p.threads}, v, box, 1);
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

  // The force evaluation's two loops, over the pair buffer and the rows,
  // with a sample's sums in place of forces; out is per particle, on the
  // host. All pairs, then all particles (not by bands): any band layout's
  // pair buffer holds every pair its rows read.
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
      parallel_for_then(exec(d), static_cast<int>(np), pairs, d.s.size(), gather);
      MeasureView::each([&](auto& v, auto* to) {
        buf.download(v);
        std::copy(v.begin(), v.end(), to);
      }, h, out);
    } else {
      MeasureView::each([&](auto& v, auto*& to) { to = v.data(); }, d.pair_measures, pairs.out);
      gather.pairs = pairs.out;
      parallel_for_then(exec(d), static_cast<int>(np), pairs, d.s.size(), gather);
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
      layout_pairs(d, exec(d), band_count(d));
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

}  // namespace

namespace engine_detail {

// The law through the one dispatch of kernels/laws.hpp.
const KernelTable* pick_kernels(const EngineParams& p) {
  return with_contact_law(p.law, [&](auto law) { return pick_shape<decltype(law)>(p); });
}

}  // namespace engine_detail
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
  const bool adaptive = d.p.method == Method::Adaptive;
  EngineArrays::each_array(d, [&](const char*, auto& v, ArrayRole r) {
    if (r.size == ArrayRole::Particle || (adaptive && r.size == ArrayRole::Adaptive)) v.assign(n, 0);
  });
  std::iota(d.id.begin(), d.id.end(), 0);
  d.at = d.id;
  d.stage_dt = d.p.dt;
  if (adaptive) {
    if (!(d.p.tolerance > 0) || !(d.p.dt_min > 0) || !(d.p.dt_min <= d.p.dt_max))
      throw std::invalid_argument("adaptive integrator: need tolerance > 0 and 0 < dt_min <= dt_max");
    d.adaptive = true;
    d.h = std::clamp(d.p.dt, d.p.dt_min, d.p.dt_max);
    d.tick = step;  // a fresh engine starts at tick = step (0); resume sets the state
    d.t = static_cast<double>(step) * d.p.dt;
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
  d.make_team();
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

}  // namespace spheroshear
