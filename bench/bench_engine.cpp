// Engine throughput: force evaluation (Engine::compute_forces) and whole time
// steps (Engine::step) at steady-state sheared configurations.
//
// Every configuration is prepared once per process (static cache): random
// placement (setup_simulation, as the product does it), pre-shear at a large
// rate to a sheared steady state, then a short relaxation at the measurement
// rate. Timings then run at the paper's kind of rate (shear_rate 1e-5,
// dt 0.02, Heun) unless the case says otherwise. Rates are wall-clock
// (UseRealTime): OpenMP workers are not the benchmark thread, so CPU time
// would hide them.
//
// Sets (benchmark names):
//   Forces/<case>/threads:T   one force evaluation (list already valid)
//   Step/<case>/threads:T     one Heun step (list checks and rebuilds included)
//   Effects/<variant>         one step, one thread: what each effect costs
//   Skin/skin=S/threads:T     a fixed 20000-step run, so rebuilds are amortised
//   Precision/{Forces,Step}/{double,mixed}/<case>/threads:{1,2}
//                             physics.precision on the alpha = 4 and 0.01 rods and disks (same state)
//   Scaling/n=N/sort=S/threads:T
//                             one Heun step of the alpha = 4 state tiled k x k
//                             (N = 1024 k^2, up to 1,048,576), scene order
//                             shuffled as a random placement leaves it;
//                             sort=0 keeps that order (no spatial sorting)
//   ScalingDisks/n=N/sort=1/threads:T
//                             the same for the disk state (alpha = 0,
//                             packing 0.85) at N = 16,384 and 1,048,576
//   ScalingForces/{rods,mono,disks}/n=N/threads:1, ScalingRoofline/.../threads:1/half
//                             one force evaluation of those tiled states
//                             (sorted) and the floor probe on them, N = 16,384
//                             and 1,048,576
//   Roofline/<case>/threads:T[/half][/omp_barrier]
//                             the floor: the best known force evaluation of the
//                             same state (bench/roofline.hpp), checked against
//                             Forces' before it is timed
//   Smoke/...                 N = 256, prepared in well under a second (ctest)
// docs/performance.md has the commands and the measured numbers.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <tuple>

#include "bench/roofline.hpp"
#include "host/engine/engine.hpp"
#include "host/scene/scene.hpp"
#include "host/setup/simulation.hpp"

#ifndef SPHEROSHEAR_GIT_COMMIT
#define SPHEROSHEAR_GIT_COMMIT "unknown"
#endif

namespace {

using namespace spheroshear;

struct Case {
  int n = 1024;
  double alpha = 4.0;
  double packing = 0.905;
  bool bidisperse = true;
  ContactLaw law = ContactLaw::Harmonic;
  bool sheared = true;        // measurement: shear_rate 1e-5, else 0
  double skin = 0.3;
  double preshear_strain = 2.0;  // at shear_rate 1e-2
  Precision precision = Precision::Double;  // measurement only (same prepared state)

  std::string label() const {
    char buf[160];
    std::snprintf(buf, sizeof buf, "alpha=%g/phi=%g/%s/%s/%s/n=%d", alpha, packing,
                  bidisperse ? "bi" : "mono", law == ContactLaw::Hertz ? "hertz" : "harmonic",
                  sheared ? "sheared" : "unsheared", n);
    return buf;
  }
};

constexpr double kPreshearRate = 1e-2;
constexpr double kMeasureRate = 1e-5;
constexpr double kDt = 0.02;
// After the pre-shear the rate steps down a decade at a time (1e-3, 1e-4,
// 1e-5), kRelaxSteps each, so the measured state has relaxed towards the
// low-rate one: right after a jump from 1e-2 the non-affine motion is large
// and the list is rebuilt every ~100 steps, against one per ~1000 steps once
// relaxed (docs/performance.md, "Preparation").
constexpr int kRelaxSteps = 4000;

struct Prepared {
  EngineParams params;  // shear_rate kMeasureRate, threads 1
  ParticleState state;
  double seconds = 0;   // preparation wall time
};

// The configuration depends on the system and the law, not on the measurement
// (shear on/off, skin, threads), so those share one prepared state.
const Prepared& prepared(const Case& c) {
  using Key = std::tuple<int, double, double, bool, int, double>;
  static std::map<Key, Prepared> cache;
  const Key key{c.n, c.alpha, c.packing, c.bidisperse, static_cast<int>(c.law), c.preshear_strain};
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;

  const auto t0 = std::chrono::steady_clock::now();
  Scene scene;
  scene.system.n = c.n;
  scene.system.packing_fraction = c.packing;
  scene.system.asphericity = c.alpha;
  scene.system.dispersity = c.bidisperse ? Dispersity::Bidisperse : Dispersity::Monodisperse;
  scene.system.seed = 11;
  scene.physics.contact = c.law;
  scene.physics.shear_rate = kPreshearRate;
  scene.integrator.dt = kDt;
  SimulationSetup setup = setup_simulation(scene, 1);
  Engine pre(setup.params, setup.state);
  pre.steps(static_cast<std::int64_t>(c.preshear_strain / (kPreshearRate * kDt)));

  Prepared p;
  p.params = setup.params;
  p.params.gamma0 = pre.gamma();
  p.state = pre.state();
  for (double rate : {1e-3, 1e-4, kMeasureRate}) {
    p.params.shear_rate = rate;
    Engine relax(p.params, p.state);
    relax.steps(c.preshear_strain < 1 ? kRelaxSteps / 10 : kRelaxSteps);
    p.params.gamma0 = relax.gamma();
    p.state = relax.state();
  }
  p.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return cache.emplace(key, std::move(p)).first->second;
}

Engine make_engine(const Case& c, int threads, bool team = true) {
  const Prepared& p = prepared(c);
  EngineParams params = p.params;
  params.shear_rate = c.sheared ? kMeasureRate : 0.0;
  params.skin = c.skin;
  params.law = c.law;
  params.precision = c.precision;
  params.threads = threads;
  params.thread_team = team;
  return Engine(params, p.state);
}

void common_counters(benchmark::State& st, const Case& c, const Engine& e, std::int64_t rebuilds0) {
  st.counters["list_pairs_per_particle"] = static_cast<double>(e.list_pairs()) / c.n;
  st.counters["rebuilds"] = static_cast<double>(e.rebuilds() - rebuilds0);
  st.counters["prepare_s"] = prepared(c).seconds;
}

void bm_forces(benchmark::State& st, Case c, int threads, bool team) {
  Engine e = make_engine(c, threads, team);
  e.prepare();
  for (int k = 0; k < 20; ++k) e.compute_forces();  // warm caches and threads
  const std::int64_t r0 = e.rebuilds();
  for (auto _ : st) {
    e.compute_forces();  // forces_x() would add the copy into particle order
    benchmark::ClobberMemory();
  }
  const double it = static_cast<double>(st.iterations());
  st.counters["evals_per_s"] = benchmark::Counter(it, benchmark::Counter::kIsRate);
  st.counters["particle_evals_per_s"] = benchmark::Counter(it * c.n, benchmark::Counter::kIsRate);
  common_counters(st, c, e, r0);
}

void bm_step(benchmark::State& st, Case c, int threads, int warm_steps, bool team) {
  Engine e = make_engine(c, threads, team);
  e.steps(warm_steps);  // first list build and thread start-up out of the timing
  const std::int64_t r0 = e.rebuilds();
  for (auto _ : st) {
    e.step();
    benchmark::ClobberMemory();
  }
  const double it = static_cast<double>(st.iterations());
  st.counters["steps_per_s"] = benchmark::Counter(it, benchmark::Counter::kIsRate);
  st.counters["particle_steps_per_s"] = benchmark::Counter(it * c.n, benchmark::Counter::kIsRate);
  common_counters(st, c, e, r0);
}

// The roofline probe on the state of Forces/<case>: the engine's forces of
// that state are its check.
void bm_roofline(benchmark::State& st, Case c, int threads, roofline::Layout layout, roofline::Sync sync) {
  Engine e = make_engine(c, threads);
  e.compute_forces();
  roofline::run(st, e, threads, layout, sync);
  common_counters(st, c, e, e.rebuilds());
}

// The prepared N = 1024 state tiled k x k: the same local structure and
// pairs per particle at N = 1024 k^2. Tile (a, b) is shifted by
// a Lx + b gamma Ly in x, so the tiled box is a Lees-Edwards box at the same
// strain. The particles are then put in a seeded random order, as random
// placement leaves them, so sort=0 shows what spatial sorting buys.
struct Tiled {
  EngineParams params;
  ParticleState state;
};

const Tiled& tiled(const Case& base, int k) {
  static std::map<std::tuple<double, bool, int>, Tiled> cache;  // by shape and k
  const std::tuple<double, bool, int> key{base.alpha, base.bidisperse, k};
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  const Prepared& p = prepared(base);
  const ParticleState& s = p.state;
  const int n0 = s.size(), n = n0 * k * k;
  const double lx = p.params.lx, ly = p.params.ly;
  const double gamma = p.params.gamma0;  // in (-Lx/2Ly, Lx/2Ly]: the same for the tiled box
  Tiled t;
  t.params = p.params;
  t.params.lx = k * lx;
  t.params.ly = k * ly;
  t.params.gamma0 = gamma;  // the same strain coordinate: offset gamma * k Ly
  std::vector<int> perm(n);
  for (int i = 0; i < n; ++i) perm[i] = i;
  std::uint64_t r = 88172645463325252ull;  // xorshift64, a fixed shuffle
  for (int i = n - 1; i > 0; --i) {
    r ^= r << 13;
    r ^= r >> 7;
    r ^= r << 17;
    std::swap(perm[i], perm[static_cast<int>(r % static_cast<std::uint64_t>(i + 1))]);
  }
  t.state.resize(n);
  for (int b = 0; b < k; ++b)
    for (int a = 0; a < k; ++a)
      for (int i = 0; i < n0; ++i) {
        const int j = perm[(b * k + a) * n0 + i];
        double x = s.x[i] + a * lx + b * gamma * ly;
        x -= t.params.lx * std::floor(x / t.params.lx);
        t.state.x[j] = x;
        t.state.y[j] = s.y[i] + b * ly;
        t.state.theta[j] = s.theta[i];
        t.state.ux[j] = s.ux[i];
        t.state.uy[j] = s.uy[i];
        t.state.radius[j] = s.radius[i];
        t.state.half_length[j] = s.half_length[i];
        t.state.inv_inertia[j] = s.inv_inertia[i];
        t.state.type_id[j] = s.type_id[i];
      }
  return cache.emplace(key, std::move(t)).first->second;
}

Engine make_tiled_engine(const Case& base, int k, bool sort, int threads) {
  const Tiled& t = tiled(base, k);
  EngineParams params = t.params;
  params.threads = threads;
  params.spatial_sort = sort;
  Engine e(params, t.state);
  e.steps(3);  // the list build (and sort) out of the timing
  return e;
}

void bm_scaling(benchmark::State& st, Case base, int k, bool sort, int threads) {
  Engine e = make_tiled_engine(base, k, sort, threads);
  const std::int64_t r0 = e.rebuilds();
  for (auto _ : st) {
    e.step();
    benchmark::ClobberMemory();
  }
  const double it = static_cast<double>(st.iterations());
  const double n = e.state().size();
  st.counters["steps_per_s"] = benchmark::Counter(it, benchmark::Counter::kIsRate);
  st.counters["particle_steps_per_s"] = benchmark::Counter(it * n, benchmark::Counter::kIsRate);
  st.counters["list_pairs_per_particle"] = static_cast<double>(e.list_pairs()) / n;
  st.counters["rebuilds"] = static_cast<double>(e.rebuilds() - r0);
}

// One force evaluation of the tiled state (sorted), and the floor probe on
// it: where the step's cost per particle grows with N, these say whether
// the force evaluation grows with it, and whether the best known
// evaluation of the same pairs grows alike.
void bm_scaling_forces(benchmark::State& st, Case base, int k, int threads) {
  Engine e = make_tiled_engine(base, k, true, threads);
  e.compute_forces();
  for (auto _ : st) {
    e.compute_forces();
    benchmark::ClobberMemory();
  }
  const double n = e.state().size();
  st.counters["particle_evals_per_s"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * n, benchmark::Counter::kIsRate);
  st.counters["list_pairs_per_particle"] = static_cast<double>(e.list_pairs()) / n;
}

void bm_scaling_roofline(benchmark::State& st, Case base, int k, int threads) {
  Engine e = make_tiled_engine(base, k, true, threads);
  e.compute_forces();
  roofline::run(st, e, threads, roofline::Layout::Half, roofline::Sync::Spin);
}

void register_all() {
  const Case rods{};  // alpha 4, packing 0.905, bidisperse
  Case small_rods = rods;
  small_rods.alpha = 0.01;
  small_rods.packing = 0.845;
  Case disks = rods;
  disks.alpha = 0;
  disks.packing = 0.85;

  for (const Case& c : {rods, small_rods, disks}) {
    for (int threads : {1, 2}) {
      const std::string t = "/threads:" + std::to_string(threads);
      benchmark::RegisterBenchmark(("Forces/" + c.label() + t).c_str(), bm_forces, c, threads, true)
          ->UseRealTime();
      benchmark::RegisterBenchmark(("Step/" + c.label() + t).c_str(), bm_step, c, threads, 50, true)
          ->UseRealTime();
      if (threads > 1) {  // the team's comparison: an OpenMP region per launch
        benchmark::RegisterBenchmark(("Forces/" + c.label() + t + "/regions").c_str(), bm_forces, c, threads,
                                     false)
            ->UseRealTime();
        benchmark::RegisterBenchmark(("Step/" + c.label() + t + "/regions").c_str(), bm_step, c, threads, 50,
                                     false)
            ->UseRealTime();
      }
      benchmark::RegisterBenchmark(("Roofline/" + c.label() + t).c_str(), bm_roofline, c, threads,
                                   roofline::Layout::Full, roofline::Sync::Spin)
          ->UseRealTime();
      benchmark::RegisterBenchmark(("Roofline/" + c.label() + t + "/half").c_str(), bm_roofline, c, threads,
                                   roofline::Layout::Half, roofline::Sync::Spin)
          ->UseRealTime();
      if (threads > 1)
        benchmark::RegisterBenchmark(("Roofline/" + c.label() + t + "/omp_barrier").c_str(), bm_roofline, c,
                                     threads, roofline::Layout::Full, roofline::Sync::OmpBarrier)
            ->UseRealTime();
    }
  }

  // Effects: each variant changes one thing against the alpha = 4 rods.
  Case unsheared = rods;
  unsheared.sheared = false;
  Case hertz = rods;
  hertz.law = ContactLaw::Hertz;
  Case mono = rods;
  mono.bidisperse = false;
  const std::pair<const char*, Case> effects[] = {
      {"rods", rods}, {"disks", disks}, {"unsheared", unsheared}, {"hertz", hertz}, {"mono", mono}};
  for (const auto& [name, c] : effects) {
    benchmark::RegisterBenchmark((std::string("Effects/") + name + "/" + c.label()).c_str(), bm_step,
                                 c, 1, 50, true)
        ->UseRealTime();
  }

  // Precision: the pair kernel in float ("mixed") beside double, same state,
  // registered alternately so both see the same machine; both rod shapes and
  // disks, 1 and 2 threads.
  for (const Case& shape : {rods, small_rods, disks}) {
    for (int threads : {1, 2}) {
      for (const char* set : {"Forces", "Step"}) {
        for (Precision prec : {Precision::Double, Precision::Mixed}) {
          Case c = shape;
          c.precision = prec;
          const std::string name = std::string("Precision/") + set + "/" + to_string(prec) + "/" + c.label() +
                                   "/threads:" + std::to_string(threads);
          if (set[0] == 'F')
            benchmark::RegisterBenchmark(name.c_str(), bm_forces, c, threads, true)->UseRealTime();
          else
            benchmark::RegisterBenchmark(name.c_str(), bm_step, c, threads, 50, true)->UseRealTime();
        }
      }
    }
  }

  // Skin: a fixed run long enough to contain rebuilds at the measurement rate.
  for (double skin : {0.1, 0.15, 0.2, 0.3, 0.4}) {
    for (int threads : {1, 2}) {
      Case c = rods;
      c.skin = skin;
      char name[64];
      std::snprintf(name, sizeof name, "Skin/skin=%g/threads:%d", skin, threads);
      benchmark::RegisterBenchmark(name, bm_step, c, threads, 50, true)
          ->UseRealTime()
          ->Iterations(20000);
    }
  }

  // Scaling: N = 1024 k^2 for k = 1 .. 32 (to 1,048,576), sorted, 1 and 2
  // threads; without sorting at k = 1, 4 and 16.
  for (int k : {1, 2, 4, 8, 16, 32}) {
    for (bool sort : {true, false}) {
      if (!sort && k != 1 && k != 4 && k != 16) continue;
      for (int threads : {1, 2}) {
        char name[96];
        std::snprintf(name, sizeof name, "Scaling/n=%d/sort=%d/threads:%d", 1024 * k * k, sort ? 1 : 0,
                      threads);
        benchmark::RegisterBenchmark(name, bm_scaling, rods, k, sort, threads)->UseRealTime();
      }
    }
  }

  // The same for the disks at 16,384 and 10^6, sorted: fewer arrays per
  // step (no orientation, torque or spine sizes) at the same pairs per
  // particle, to see whether the growth at 10^6 follows the arrays streamed.
  for (int k : {4, 32}) {
    for (int threads : {1, 2}) {
      char name[96];
      std::snprintf(name, sizeof name, "ScalingDisks/n=%d/sort=1/threads:%d", 1024 * k * k, threads);
      benchmark::RegisterBenchmark(name, bm_scaling, disks, k, true, threads)->UseRealTime();
    }
  }

  // The force evaluation alone and its floor at the two sizes of the
  // scaling ratio, one thread (the floor's 2-thread rows need a quiet
  // second vCPU). Monodisperse rods read no per-pair sizes (32 bytes a pair
  // fewer than bidisperse ones): whether the growth follows the bytes.
  Case mono_rods = rods;
  mono_rods.bidisperse = false;
  for (const auto& [shape, c] :
       {std::pair<const char*, Case>{"rods", rods}, {"mono", mono_rods}, {"disks", disks}})
    for (int k : {4, 32}) {
      const std::string tail = std::string("/") + shape + "/n=" + std::to_string(1024 * k * k) + "/threads:1";
      benchmark::RegisterBenchmark(("ScalingForces" + tail).c_str(), bm_scaling_forces, c, k, 1)->UseRealTime();
      benchmark::RegisterBenchmark(("ScalingRoofline" + tail + "/half").c_str(), bm_scaling_roofline, c, k, 1)
          ->UseRealTime();
    }

  // Smoke: small and quick to prepare, for ctest.
  Case smoke = rods;
  smoke.n = 256;
  smoke.preshear_strain = 0.1;
  benchmark::RegisterBenchmark(("Smoke/Step/" + smoke.label() + "/threads:2").c_str(), bm_step, smoke,
                               2, 10, true)
      ->UseRealTime();
  // The probe's check against the engine, rods and disks, both layouts on
  // one and two threads, both synchronisations of two.
  Case smoke_disks = disks;
  smoke_disks.n = 256;
  smoke_disks.preshear_strain = 0.1;
  for (const Case& c : {smoke, smoke_disks})
    for (int threads : {1, 2})
      for (roofline::Layout layout : {roofline::Layout::Full, roofline::Layout::Half})
        for (roofline::Sync sync : {roofline::Sync::Spin, roofline::Sync::OmpBarrier}) {
          if (sync == roofline::Sync::OmpBarrier && threads == 1) continue;
          const std::string name = "Smoke/Roofline/" + c.label() + "/threads:" + std::to_string(threads) +
                                   (layout == roofline::Layout::Half ? "/half" : "") +
                                   (sync == roofline::Sync::OmpBarrier ? "/omp_barrier" : "");
          benchmark::RegisterBenchmark(name.c_str(), bm_roofline, c, threads, layout, sync)->UseRealTime();
        }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::AddCustomContext("spheroshear_commit", SPHEROSHEAR_GIT_COMMIT);
  benchmark::AddCustomContext("preshear",
                              "shear_rate 1e-2 to strain 2, then 4000 steps each at 1e-3, 1e-4, 1e-5");
  benchmark::AddCustomContext("measure", "Heun, dt 0.02, shear_rate 1e-5 (sheared cases)");
  register_all();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
