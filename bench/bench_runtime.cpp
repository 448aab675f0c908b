// The cost of the OpenMP runtime's synchronisation on 2 threads: what each
// parallel region (fork + join) and each barrier of a time step costs
// (kernels/launch.hpp; docs/performance.md, "LLVM libomp instead of
// libgomp"), beside the same for the engine's thread team
// (kernels/team.hpp: Team*, which do not depend on the runtime). Built twice when the project links LLVM's libomp
// (cmake/OpenMPRuntime.cmake): bench_runtime with the project's runtime and
// bench_runtime_gomp with the compiler's libgomp, so the two run side by
// side:
//
//   build/bench/bench_runtime --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//   build/bench/bench_runtime_gomp --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <omp.h>

#include <algorithm>

#include "kernels/team.hpp"

namespace {

// An empty region of 2 threads.
void ForkJoin(benchmark::State& st) {
  for (auto _ : st) {
#pragma omp parallel num_threads(2)
    { benchmark::ClobberMemory(); }
  }
}
BENCHMARK(ForkJoin)->UseRealTime();

// 1000 barriers inside one region (so the one fork + join is negligible);
// `per_barrier` is the time of one.
void Barriers(benchmark::State& st) {
  constexpr int kCount = 1000;
  for (auto _ : st) {
#pragma omp parallel num_threads(2)
    {
      for (int r = 0; r < kCount; ++r) {
#pragma omp barrier
      }
    }
  }
  st.counters["per_barrier"] = benchmark::Counter(static_cast<double>(st.iterations()) * kCount,
                                                  benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(Barriers)->UseRealTime();

// A region of two static loops with a max reduction: the shape of one Heun
// stage before the bands (the pair loop, then the particle loop).
void TwoLoopsMax(benchmark::State& st) {
  double m = 0;
  for (auto _ : st) {
#pragma omp parallel num_threads(2)
    {
#pragma omp for schedule(static)
      for (int i = 0; i < 2; ++i) benchmark::DoNotOptimize(i);
#pragma omp for schedule(static) reduction(max : m)
      for (int i = 0; i < 2; ++i) m = std::max(m, static_cast<double>(i));
    }
  }
  benchmark::DoNotOptimize(m);
}
BENCHMARK(TwoLoopsMax)->UseRealTime();

// The team's release and join of an empty job, its barrier (1000 in one
// job), and a job of one barrier and a max over the members: one stage.
void TeamRun(benchmark::State& st) {
  spheroshear::ThreadTeam team(2);
  for (auto _ : st) team.run([](int, int) { benchmark::ClobberMemory(); });
}
BENCHMARK(TeamRun)->UseRealTime();

void TeamBarriers(benchmark::State& st) {
  constexpr int kCount = 1000;
  spheroshear::ThreadTeam team(2);
  for (auto _ : st)
    team.run([&](int t, int) {
      for (int r = 0; r < kCount; ++r) team.barrier(t);
    });
  st.counters["per_barrier"] = benchmark::Counter(static_cast<double>(st.iterations()) * kCount,
                                                  benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(TeamBarriers)->UseRealTime();

void TeamStage(benchmark::State& st) {
  spheroshear::ThreadTeam team(2);
  double m = 0;
  for (auto _ : st) {
    team.run([&](int t, int) {
      team.barrier(t);
      team.partial(t) = t;
    });
    m = std::max(team.partial(0), team.partial(1));
  }
  benchmark::DoNotOptimize(m);
}
BENCHMARK(TeamStage)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
