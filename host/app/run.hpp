// The run driver: a simulation on the trigger loop (host/app/triggers.hpp)
// and every file of a run directory, the CLI's `run` and `resume` and the
// Python module's Simulation alike:
//   scene.toml       resolved scene with all defaults
//   timeseries.csv   one row per sample (flushed as written)
//   trajectory.gsd   HOOMD-schema frames (when output.trajectory_every_strain > 0)
//   checkpoint.bin   written atomically on the checkpoint schedule, at the end
//                    and on SIGINT/SIGTERM (then exit 130)
//   summary.json     steady-state means and standard errors after discard_strain
//   run.json         version, commit, threads, wall time, steps per second
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "host/app/triggers.hpp"
#include "host/engine/engine.hpp"
#include "host/scene/scene.hpp"

namespace spheroshear {

// Thread count for n particles when none is given and none is tuned: one
// below 1024 particles, where a second thread's fork-join and barrier cost
// more than it saves (docs/performance.md), else every core.
int auto_threads(std::int64_t n);

struct RunOptions {
  std::string out_dir;
  int threads = 1;  // < 0: tuned by measurement up to all cores where tunes_threads, else auto_threads(n)
  // threads > 1 is the most the tuner may pick (the CLI's --threads), not a
  // fixed count (the CLI's --fixed-threads, the Python module's fixed_threads=).
  bool threads_at_most = false;
  Backend backend = default_backend();
  bool force = false;     // allow writing into a directory that holds a run
  bool quiet = false;     // no progress lines
  std::optional<double> strain;  // resume only: the new total strain (run.strain)
  std::string command_line;
};

// Whether a run with these options picks its thread count by measurement
// (host/app/tuning.hpp), with the OpenMP backend: without a count where
// auto_threads(n) > 1 (at least 1024 particles on more than one core), up to
// all cores; with threads_at_most, up to `threads` where that is above 1.
bool tunes_threads(const RunOptions& opt, std::int64_t n);

class ThreadTuner;
struct Checkpoint;
struct SystemLayout;

// Progress of a run at a chunk end, for whoever shows it.
struct ProgressInfo {
  std::int64_t step = 0;
  double strain = 0;
  double fraction = 0;          // of the run's ticks, from its first
  double steps_per_second = 0;  // since this advance() started
  double eta_seconds = 0;
  bool last = false;            // the closing report of an advance()
};

// A simulation on the trigger loop, with or without a run directory: the
// CLI's `run` and `resume` and the Python module's Simulation are this class.
// With a directory it writes the files listed above, with the same triggers
// in the same order whoever drives it, so the bytes are the same.
class Run {
 public:
  // The initial state of a scene (setup_simulation); options.threads < 0
  // picks the count as the CLI does (tunes_threads, auto_threads).
  Run(const Scene& scene, const RunOptions& options);
  // The run in `dir` from its checkpoint (or the previous one, with the
  // CLI's warning), the timeseries and trajectory cut back to it;
  // options.strain raises the total as `resume --strain` does. A run that
  // finished at that total is loaded but not cut: finished() says so.
  static std::unique_ptr<Run> resume(const std::string& dir, const RunOptions& options);
  ~Run();
  Run(const Run&) = delete;
  Run& operator=(const Run&) = delete;

  // Starts a new run directory at the current state (as `run --out` does at
  // step 0; refuses a directory that holds a run unless force).
  void open_dir(const std::string& dir, bool force);
  const std::string& dir() const;  // "" without one
  bool finished() const;           // resumed from a run done at its total strain
  // Sets the total strain the next advance() runs to. With a directory, as
  // `resume --strain` (validated, not below the strain reached, written to
  // scene.toml and a checkpoint); without one any strain not below the
  // current one.
  void set_total_strain(double strain);

  // Runs to the scene's total strain on the trigger loop. With a directory,
  // writes summary.json (when done) and an entry of run.json, as the CLI;
  // a finished() run (its total not raised since) is left as it is.
  // Throws what the CLI maps to exit codes; an exception thrown by a trigger
  // passes through (the files stay those of the last checkpoint).
  Stop advance();
  // After a Stop or at the end: the CLI's closing line and exit code.
  int report(const Stop& s) const;

  // User triggers, fired after the run's own at each tick (callbacks).
  void add_trigger(Trigger t);
  void clear_triggers();
  // What the loop polls at each chunk end: true stops the run as SIGINT does
  // (checkpoint, status "interrupted", exit code 130). Default: the signal flag.
  void set_interrupt(std::function<bool()> poll);
  // What shows progress (default: the CLI's lines on stderr unless quiet).
  void set_progress(std::function<void(const ProgressInfo&)> show);

  Engine& engine();
  StateCache& cache();
  const Scene& scene() const;
  const SystemLayout& layout() const;
  double strain_per_tick() const;
  // One timeseries row of the current state, kColumns' order.
  std::vector<double> sample_row();

  struct Impl;

 private:
  explicit Run(std::unique_ptr<Impl> d);
  std::unique_ptr<Impl> d_;
};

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
