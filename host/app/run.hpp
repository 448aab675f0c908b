// The run driver: owns the time loop around the engine, the sampling
// schedule and every file of a run directory:
//   scene.toml       resolved scene with all defaults
//   timeseries.csv   one row per sample (flushed as written)
//   trajectory.gsd   HOOMD-schema frames (when output.trajectory_every_strain > 0)
//   checkpoint.bin   written atomically on the checkpoint schedule, at the end
//                    and on SIGINT/SIGTERM (then exit 130)
//   summary.json     steady-state means and standard errors after discard_strain
//   run.json         version, commit, threads, wall time, steps per second
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "host/engine/engine.hpp"
#include "host/scene/scene.hpp"

namespace spheroshear {

// Thread count for n particles when none is given and none is tuned: one
// below 1024 particles, where a second thread's fork-join and barrier cost
// more than it saves (docs/performance.md), else every core.
int auto_threads(std::int64_t n);

struct RunOptions {
  std::string out_dir;
  int threads = 1;  // < 0: tuned by measurement where tunes_threads, else auto_threads(n)
  Backend backend = default_backend();
  bool force = false;     // allow writing into a directory that holds a run
  bool quiet = false;     // no progress lines
  std::optional<double> strain;  // resume only: the new total strain (run.strain)
  std::string command_line;
};

// Whether a run with these options picks its thread count by measurement
// (host/app/tuning.hpp): no --threads given, the OpenMP backend, more than one
// core, and at least 1024 particles.
bool tunes_threads(const RunOptions& opt, std::int64_t n);

// Runs a scene into a new run directory. Returns the exit code; throws only
// what the command line maps to exit codes (host/base/errors.hpp).
int run_scene(const Scene& scene, const RunOptions& options);

// Continues the run in `dir` from its checkpoint to the scene's total strain,
// or to options.strain when given: the scene's run.strain is raised in
// scene.toml and in every checkpoint from here on, and the outputs are those
// of a run asked for that strain from the start (a lower strain than the
// checkpoint has reached is refused: it would drop computed samples).
int resume_run(const std::string& dir, const RunOptions& options);


}  // namespace spheroshear
