// A deterministic companion to bench_engine for profiling and bitwise checks.
//
//   step_probe save FILE            prepare the bench's alpha = 4, packing 0.905,
//                                   N = 1024 state (same recipe as bench_engine)
//                                   and write it to FILE
//   step_probe run FILE STEPS [THREADS [PRECISION]]
//                                   load FILE, 50 warm-up steps, then STEPS Heun
//                                   steps between callgrind start/stop markers
//                                   (no effect outside valgrind); prints a hash of
//                                   x, y, theta, the rebuild count, the wall time
//                                   and the minimum main-thread CPU time per step
//                                   over batches of 100 steps (1 thread: robust to
//                                   other processes on the machine); PRECISION
//                                   double (default) or mixed (physics.precision)
//
// Under `valgrind --tool=callgrind --collect-atstart=no` the instruction counts
// of the timed steps are exact and repeatable (docs/performance.md), which the
// wall clock of this shared VM is not; the hash tells whether a change kept the
// trajectory bit for bit. The preparation is done natively once, because it
// takes ~20000 steps.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#else
#define CALLGRIND_START_INSTRUMENTATION
#define CALLGRIND_STOP_INSTRUMENTATION
#endif

#include "host/engine.hpp"
#include "host/scene.hpp"
#include "host/simulation.hpp"

namespace {

using namespace spheroshear;

template <class V>
void put(std::ofstream& f, const std::vector<V>& v) {
  const std::uint64_t n = v.size();
  f.write(reinterpret_cast<const char*>(&n), sizeof n);
  f.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(n * sizeof(V)));
}

template <class V>
void get(std::ifstream& f, std::vector<V>& v) {
  std::uint64_t n = 0;
  f.read(reinterpret_cast<char*>(&n), sizeof n);
  v.resize(n);
  f.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(V)));
}

// The bench's recipe (bench_engine.cpp, "prepared"): random placement, seed
// 11, pre-shear at 1e-2 to strain 2, then 4000 steps at 1e-3, 1e-4, 1e-5.
int save(const char* path) {
  Scene scene;
  scene.system.n = 1024;
  scene.system.packing_fraction = 0.905;
  scene.system.asphericity = 4.0;
  scene.system.dispersity = Dispersity::Bidisperse;
  scene.system.seed = 11;
  scene.physics.contact = ContactLaw::Harmonic;
  scene.physics.shear_rate = 1e-2;
  scene.integrator.dt = 0.02;
  SimulationSetup setup = setup_simulation(scene, 1);
  Engine pre(setup.params, setup.state);
  pre.steps(static_cast<std::int64_t>(2.0 / (1e-2 * 0.02)));
  EngineParams p = setup.params;
  p.gamma0 = pre.gamma();
  ParticleState s = pre.state();
  for (double rate : {1e-3, 1e-4, 1e-5}) {
    p.shear_rate = rate;
    Engine relax(p, s);
    relax.steps(4000);
    p.gamma0 = relax.gamma();
    s = relax.state();
  }
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(&p), sizeof p);  // trivially copyable
  for (auto* v : {&s.x, &s.y, &s.theta, &s.ux, &s.uy, &s.radius, &s.half_length, &s.inv_inertia})
    put(f, *v);
  put(f, s.type_id);
  return f ? 0 : 1;
}

int run(const char* path, std::int64_t steps, int threads, Precision precision) {
  std::ifstream f(path, std::ios::binary);
  EngineParams p;
  f.read(reinterpret_cast<char*>(&p), sizeof p);
  ParticleState s;
  for (auto* v : {&s.x, &s.y, &s.theta, &s.ux, &s.uy, &s.radius, &s.half_length, &s.inv_inertia})
    get(f, *v);
  get(f, s.type_id);
  if (!f) {
    std::fprintf(stderr, "cannot read %s\n", path);
    return 1;
  }
  p.threads = threads;
  p.precision = precision;
  p.backend = threads == 0 ? Backend::Serial : Backend::OpenMP;
  Engine e(p, s);
  e.steps(50);
  const std::int64_t r0 = e.rebuilds();
  const auto t0 = std::chrono::steady_clock::now();
  double min_cpu = 1e300;
  CALLGRIND_START_INSTRUMENTATION;
  for (std::int64_t done = 0; done < steps;) {
    const std::int64_t batch = std::min<std::int64_t>(100, steps - done);
    timespec a, b;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    e.steps(batch);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    const double cpu = (b.tv_sec - a.tv_sec) + 1e-9 * static_cast<double>(b.tv_nsec - a.tv_nsec);
    min_cpu = std::min(min_cpu, cpu / static_cast<double>(batch));
    done += batch;
  }
  CALLGRIND_STOP_INSTRUMENTATION;
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a over the bytes
  for (const auto* v : {&e.state().x, &e.state().y, &e.state().theta}) {
    const auto* b = reinterpret_cast<const unsigned char*>(v->data());
    for (std::size_t k = 0; k < v->size() * sizeof(double); ++k) h = (h ^ b[k]) * 1099511628211ull;
  }
  std::printf("hash %016llx rebuilds %lld pairs %lld crossings %lld us_per_step %.2f"
              " min_cpu_us_per_step %.2f\n",
              static_cast<unsigned long long>(h), static_cast<long long>(e.rebuilds() - r0),
              static_cast<long long>(e.list_pairs()), static_cast<long long>(e.crossing_events()),
              1e6 * secs / static_cast<double>(steps), 1e6 * min_cpu);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 3 && std::strcmp(argv[1], "save") == 0) return save(argv[2]);
  const bool mixed = argc >= 6 && std::strcmp(argv[5], "mixed") == 0;
  if (argc >= 4 && std::strcmp(argv[1], "run") == 0 && (argc < 6 || mixed || std::strcmp(argv[5], "double") == 0))
    return run(argv[2], std::atoll(argv[3]), argc >= 5 ? std::atoi(argv[4]) : 1,
               mixed ? Precision::Mixed : Precision::Double);
  std::fprintf(stderr, "usage: step_probe save FILE | run FILE STEPS [THREADS [double|mixed]]\n");
  return 2;
}
