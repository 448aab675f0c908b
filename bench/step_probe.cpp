// A deterministic companion to bench_engine for profiling and bitwise checks.
//
//   step_probe save FILE [disks]    prepare the bench's alpha = 4, packing 0.905,
//                                   N = 1024 state (same recipe as bench_engine;
//                                   `disks`: alpha = 0, packing 0.85) and write
//                                   it to FILE
//   step_probe run FILE STEPS [THREADS [OPTION...]]
//                                   load FILE, 50 warm-up steps, then STEPS Heun
//                                   steps between callgrind start/stop markers
//                                   (no effect outside valgrind); prints a hash of
//                                   x, y, theta, the rebuild count, the wall time
//                                   and the minimum main-thread CPU time per step
//                                   over batches of 100 steps (1 thread: robust to
//                                   other processes on the machine); options:
//                                   `nosort` keeps the particles in scene order,
//                                   `mixed` runs physics.precision = "mixed"
//                                   (`double`, the default, the double kernel),
//                                   `euler` Euler steps instead of Heun,
//                                   `regions` an OpenMP region per launch
//                                   instead of the thread team
//   step_probe sharing FILE [THREADS]
//                                   the cache lines that each stage's loops read
//                                   after another thread wrote them (a model
//                                   of the static schedules: particle arrays
//                                   written by the particle loop, read by the
//                                   pair loop; pair slots the other way), for
//                                   scene-order and cell-order storage under
//                                   the unbanded schedules, and for the bands
//                                   the OpenMP backend uses (cell order)
//
// Under `valgrind --tool=callgrind --instr-atstart=no` the instruction counts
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

#include "host/engine/engine.hpp"
#include "host/scene/scene.hpp"
#include "host/setup/simulation.hpp"
#include "kernels/launch.hpp"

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
int save(const char* path, bool disks) {
  Scene scene;
  scene.system.n = 1024;
  scene.system.packing_fraction = disks ? 0.85 : 0.905;
  scene.system.asphericity = disks ? 0.0 : 4.0;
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

bool load(const char* path, EngineParams& p, ParticleState& s) {
  std::ifstream f(path, std::ios::binary);
  f.read(reinterpret_cast<char*>(&p), sizeof p);
  for (auto* v : {&s.x, &s.y, &s.theta, &s.ux, &s.uy, &s.radius, &s.half_length, &s.inv_inertia})
    get(f, *v);
  get(f, s.type_id);
  if (!f) std::fprintf(stderr, "cannot read %s (saved by another build? run `save` again)\n", path);
  return static_cast<bool>(f);
}

int run(const char* path, std::int64_t steps, int threads, bool sort, Precision precision, bool euler,
        bool team) {
  EngineParams p;
  ParticleState s;
  if (!load(path, p, s)) return 1;
  p.threads = threads;
  p.precision = precision;
  p.backend = threads == 0 ? Backend::Serial : Backend::OpenMP;
  p.spatial_sort = sort;
  p.thread_team = team;  // a choice of this run, not of the saved state
  if (euler) p.method = Method::Euler;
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

// Thread whose static share of a loop of n iterations holds index k (the
// host launchers' shares, kernels/launch.hpp detail::share).
int owner(long k, long n, int threads) {
  for (int t = 0; t < threads; ++t)
    if (k < detail::share(static_cast<int>(n), t, threads).end) return t;
  return threads - 1;
}

// Lines (64 bytes) of an array of `per_line` elements per line that thread
// t reads and that hold an element written by another thread.
struct LineCount {
  std::vector<std::vector<int>> written;  // per line: bit mask of writer threads
  long count(const std::vector<std::vector<long>>& reads, int threads) const {
    long c = 0;
    for (int t = 0; t < threads; ++t) {
      std::vector<long> lines = reads[t];
      std::sort(lines.begin(), lines.end());
      lines.erase(std::unique(lines.begin(), lines.end()), lines.end());
      for (long l : lines)
        for (int u = 0; u < threads; ++u) c += u != t && written[l][u] ? 1 : 0;
    }
    return c;
  }
};

int sharing(const char* path, int threads) {
  EngineParams p;
  ParticleState s;
  if (!load(path, p, s)) return 1;
  p.threads = 1;
  p.backend = Backend::OpenMP;
  for (bool sort : {false, true}) {
    p.spatial_sort = sort;
    Engine e(p, s);
    e.steps(1);  // the first step's build sorts
    const std::vector<int>& order = e.storage_order();
    const int n = static_cast<int>(order.size());
    std::vector<int> at(n);
    for (int k = 0; k < n; ++k) at[order[k]] = k;
    // The half list as the engine builds it: each pair at its particle of
    // lower index, in index order; slot 2 q for lo (lower id), 2 q + 1 for hi.
    std::vector<int> lo, hi;
    std::vector<std::vector<long>> slots(n);  // per index: its slots in row order
    std::vector<std::vector<int>> rows(n);
    for (int k = 0; k < n; ++k)
      for (int j : e.neighbors(order[k])) rows[k].push_back(at[j]);
    std::vector<long> first(n + 1, 0);
    for (int k = 0; k < n; ++k) {
      first[k + 1] = first[k];
      for (int j : rows[k])
        if (j > k) {
          lo.push_back(order[k] < order[j] ? k : j);
          hi.push_back(order[k] < order[j] ? j : k);
          ++first[k + 1];
        }
    }
    for (int k = 0; k < n; ++k) {
      long q = first[k];
      for (int j : rows[k]) {
        const int side = order[k] < order[j] ? 0 : 1;
        if (j > k) {
          slots[k].push_back(2 * q++ + side);
        } else {
          long qj = first[j];
          for (int l : rows[j]) {
            if (l == k) break;
            qj += l > j;
          }
          slots[k].push_back(2 * qj + side);
        }
      }
    }
    const long np = static_cast<long>(lo.size());
    // Particle arrays (8 doubles a line), written by the particle loop.
    LineCount part{std::vector<std::vector<int>>((n + 7) / 8, std::vector<int>(threads, 0))};
    for (int k = 0; k < n; ++k) part.written[k / 8][owner(k, n, threads)] = 1;
    std::vector<std::vector<long>> preads(threads);
    for (long q = 0; q < np; ++q) {
      const int t = owner(q, np, threads);
      preads[t].push_back(lo[q] / 8);
      preads[t].push_back(hi[q] / 8);
    }
    // Pair slots (8 doubles a line), written by the pair loop, read by the gather.
    LineCount pair{std::vector<std::vector<int>>((2 * np + 7) / 8, std::vector<int>(threads, 0))};
    for (long q = 0; q < np; ++q) pair.written[2 * q / 8][owner(q, np, threads)] = 1;
    for (long q = 0; q < np; ++q) pair.written[(2 * q + 1) / 8][owner(q, np, threads)] = 1;
    std::vector<std::vector<long>> greads(threads);
    for (int k = 0; k < n; ++k)
      for (long sl : slots[k]) greads[owner(k, n, threads)].push_back(sl / 8);
    const long pl = part.count(preads, threads), gl = pair.count(greads, threads);
    // Per force evaluation: x, y, ux, uy of the particles; fx, fy, tau of the pairs.
    std::printf("%s: threads %d pairs %ld | pair loop reads %ld particle lines written by another thread"
                " (x4 arrays = %ld) | gather reads %ld slot lines (x3 arrays = %ld) | total %ld lines"
                " per force evaluation\n",
                sort ? "cell order " : "scene order", threads, np, pl, 4 * pl, gl, 3 * gl, 4 * pl + 3 * gl);
    if (!sort) continue;
    // Bands (the engine's OpenMP layout, kernels/launch.hpp): thread t owns
    // whole blocks of kBlock indices and evaluates every pair of its
    // particles, so its gather reads only slots it wrote; the pair loop
    // reads both particles of each of its pairs.
    const int blocks = (n + kBlock - 1) / kBlock;
    auto band_of = [&](int k) {
      int t = 0;
      while (t + 1 < threads && k >= kBlock * static_cast<int>(static_cast<long>(t + 1) * blocks / threads))
        ++t;
      return t;
    };
    LineCount bpart{std::vector<std::vector<int>>((n + 7) / 8, std::vector<int>(threads, 0))};
    for (int k = 0; k < n; ++k) bpart.written[k / 8][band_of(k)] = 1;
    std::vector<std::vector<long>> breads(threads);
    long bpairs = 0;
    for (int k = 0; k < n; ++k)
      for (int j : rows[k])
        if (order[j] > order[k] || band_of(j) != band_of(k)) {
          breads[band_of(k)].push_back(k / 8);
          breads[band_of(k)].push_back(j / 8);
          ++bpairs;
        }
    const long bl = bpart.count(breads, threads);
    std::printf("cell order, bands: threads %d pairs %ld (%ld across bands, listed twice) | pair loop"
                " reads %ld particle lines written by another thread (x4 arrays = %ld) | gather reads"
                " none | total %ld lines per force evaluation\n",
                threads, bpairs, bpairs - np, bl, 4 * bl, 4 * bl);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if ((argc == 3 || (argc == 4 && std::strcmp(argv[3], "disks") == 0)) && std::strcmp(argv[1], "save") == 0)
    return save(argv[2], argc == 4);
  if (argc >= 4 && std::strcmp(argv[1], "run") == 0) {
    bool sort = true, euler = false, team = true, ok = true;
    Precision precision = Precision::Double;
    for (int k = 5; k < argc; ++k) {
      if (std::strcmp(argv[k], "nosort") == 0) sort = false;
      else if (std::strcmp(argv[k], "mixed") == 0) precision = Precision::Mixed;
      else if (std::strcmp(argv[k], "double") == 0) precision = Precision::Double;
      else if (std::strcmp(argv[k], "euler") == 0) euler = true;
      else if (std::strcmp(argv[k], "regions") == 0) team = false;
      else ok = false;
    }
    if (ok)
      return run(argv[2], std::atoll(argv[3]), argc >= 5 ? std::atoi(argv[4]) : 1, sort, precision, euler,
                 team);
  }
  if (argc >= 3 && std::strcmp(argv[1], "sharing") == 0)
    return sharing(argv[2], argc >= 4 ? std::atoi(argv[3]) : 2);
  std::fprintf(stderr,
               "usage: step_probe save FILE [disks] | run FILE STEPS [THREADS [nosort] [double|mixed] [euler] [regions]] | "
               "sharing FILE [THREADS]\n");
  return 2;
}
