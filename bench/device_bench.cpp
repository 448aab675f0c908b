// Step throughput of one backend at large N, or of a batch of small
// replicas: the timing half of scripts/device-check, one table row per call.
//
//   device_bench [--backend B] [--n N] [--steps S] [--threads T]
//                [--replicas R] [--prepare-steps P] [--header]
//
// The state is that of bench_engine (alpha = 4, packing 0.905, bidisperse,
// harmonic, Heun, dt 0.02) with a shorter preparation, so that N = 10^6 fits
// a few minutes: random placement (setup_simulation), P steps at shear rate
// 1e-2 on the measured backend (the list is rebuilt every ~100 steps there),
// then the timed run at 1e-5 after 20 untimed steps (warm-up: the GPU
// driver compiles the PTX at the first launch). Replicas (R > 1) are R
// independent engines of N particles each (seeds 11, 12, ...), stepped by T
// host threads, each engine on one thread of its own: for offload R engines
// sharing the device, for openmp the one-replica-per-core use of a CPU.
// Rebuilds are host work for every backend (docs/ARCHITECTURE.md), counted
// in the row; wall time is the timed steps' only.
//
// Columns (us_per_step: wall time of one step of every replica):
//          backend n replicas threads steps wall_s us_per_step
//          particle_steps_per_s rebuilds prepare_s
#include <omp.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/engine/engine.hpp"
#include "host/scene/scene.hpp"
#include "host/setup/simulation.hpp"

namespace {

using namespace spheroshear;
using Clock = std::chrono::steady_clock;

struct Options {
  Backend backend = Backend::Offload;
  int n = 10000;
  int steps = 200;
  int threads = 0;  // 0: all cores
  int replicas = 1;
  int prepare_steps = 1000;
  bool header = false;
};

Backend parse_backend(const std::string& s) {
  if (const auto b = backend_from_name(s)) return *b;
  throw std::invalid_argument("--backend " + s + ": serial, openmp, kokkos or offload");
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    if (a == "--backend") o.backend = parse_backend(value());
    else if (a == "--n") o.n = std::stoi(value());
    else if (a == "--steps") o.steps = std::stoi(value());
    else if (a == "--threads") o.threads = std::stoi(value());
    else if (a == "--replicas") o.replicas = std::stoi(value());
    else if (a == "--prepare-steps") o.prepare_steps = std::stoi(value());
    else if (a == "--header") o.header = true;
    else throw std::invalid_argument("unknown option " + a);
  }
  if (o.threads <= 0) o.threads = omp_get_num_procs();
  if (o.n < 1 || o.steps < 1 || o.replicas < 1 || o.prepare_steps < 0)
    throw std::invalid_argument("need --n, --steps, --replicas >= 1 and --prepare-steps >= 0");
  return o;
}

// Placement and pre-shear of one system; returns the engine at the
// measurement rate. `threads` are the engine's (offload: its list builds).
Engine prepared_engine(const Options& o, int seed, int threads) {
  Scene scene;
  scene.system.n = o.n;
  scene.system.packing_fraction = 0.905;
  scene.system.asphericity = 4.0;
  scene.system.dispersity = Dispersity::Bidisperse;
  scene.system.seed = seed;
  scene.physics.contact = ContactLaw::Harmonic;
  scene.physics.shear_rate = 1e-2;
  scene.integrator.dt = 0.02;
  SimulationSetup setup = setup_simulation(scene, threads);
  setup.params.backend = o.backend;
  setup.params.threads = threads;
  Engine pre(setup.params, setup.state);
  pre.steps(o.prepare_steps);
  EngineParams p = setup.params;
  p.gamma0 = pre.gamma();
  p.shear_rate = 1e-5;
  Engine e(p, pre.state());
  e.steps(20);
  return e;
}

// Runs f(r) for r < count on `threads` host threads; the first exception
// (an engine's start-up check, say) is rethrown here, not in the region.
template <class F>
void for_replicas(int count, int threads, const F& f) {
  std::exception_ptr error;
#pragma omp parallel for num_threads(threads) schedule(static, 1)
  for (int r = 0; r < count; ++r) {
    try {
      f(r);
    } catch (...) {
#pragma omp critical(device_bench_error)
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);
}

int run(const Options& o) {
  // clang 14's host-offload runtime runs only part of a `target teams
  // distribute` loop met inside an active host parallel region (one share
  // per host thread) unless nested levels are allowed; the start-up check
  // reports it ("round trip wrong"). GPUs are not affected; this makes the
  // replica batch right on host offload too.
  if (o.replicas > 1) omp_set_max_active_levels(2);
  const auto t0 = Clock::now();
  std::vector<std::unique_ptr<Engine>> engines(o.replicas);
  if (o.replicas == 1) {
    engines[0] = std::make_unique<Engine>(prepared_engine(o, 11, o.threads));
  } else {
    for_replicas(o.replicas, o.threads,
                 [&](int r) { engines[r] = std::make_unique<Engine>(prepared_engine(o, 11 + r, 1)); });
  }
  const double prepare_s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::int64_t rebuilds0 = 0;
  for (const auto& e : engines) rebuilds0 += e->rebuilds();

  const auto t1 = Clock::now();
  if (o.replicas == 1) {
    engines[0]->steps(o.steps);
  } else {
    for_replicas(o.replicas, o.threads, [&](int r) { engines[r]->steps(o.steps); });
  }
  // The timed run ends when its last state is on the host (offload: one copy).
  double checksum = 0;
  for (const auto& e : engines) checksum += e->state().x[0];
  const double wall = std::chrono::duration<double>(Clock::now() - t1).count();
  std::int64_t rebuilds = -rebuilds0;
  for (const auto& e : engines) rebuilds += e->rebuilds();

  if (o.header)
    std::printf("%-8s %8s %8s %7s %6s %8s %11s %20s %8s %9s\n", "backend", "n", "replicas", "threads",
                "steps", "wall_s", "us_per_step", "particle_steps_per_s", "rebuilds", "prepare_s");
  const double particle_steps = static_cast<double>(o.n) * o.replicas * o.steps;
  std::printf("%-8s %8d %8d %7d %6d %8.3f %11.1f %20.4g %8lld %9.1f\n", to_string(o.backend), o.n,
              o.replicas, o.threads, o.steps, wall, 1e6 * wall / o.steps, particle_steps / wall,
              static_cast<long long>(rebuilds), prepare_s);
  if (!(checksum == checksum)) {
    std::fprintf(stderr, "device_bench: non-finite state\n");
    return 3;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse(argc, argv));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "device_bench: %s\n", e.what());
    return 2;
  }
}
