// The run loop's schedule: everything that happens between chunks of steps
// (samples, frames, online analysis, checkpoints, the stability probe,
// progress, the interrupt poll, user callbacks of the Python module) is a
// Trigger: when it fires, in schedule ticks, and what it does. One loop
// (run_triggers) advances the engine from one firing tick to the next and
// fires the triggers of that tick in their list order, so the CLI and the
// Python module run the same loop with different lists.
//
// The triggers of a tick share a StateCache: the forces, velocities and
// measurement of the current state are computed at most once, whoever asks
// first, and kept until the state changes (a step, or an edit announced by
// invalidate()).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "host/engine/engine.hpp"

namespace spheroshear {

class ThreadTuner;

// The forces, velocities and measurement of the engine's current state, each
// computed once per state. A measurement also leaves the state's forces in
// the engine (Engine::measure evaluates them for the angular velocities), so
// when the loop knows a measurement is due at this tick (expect_measurement)
// a request for forces takes the measurement instead of a second evaluation.
class StateCache {
 public:
  explicit StateCache(Engine& e) : e_(&e) {}
  Engine& engine() { return *e_; }
  void rebind(Engine& e) {
    e_ = &e;
    invalidate();
  }

  const Measurement& measurement();
  // The forces and torques of the current state are in e.forces_x(),
  // forces_y(), torques() after this.
  void forces();
  struct Velocities {
    std::vector<double> vx, vy, w;
  };
  const Velocities& velocities();
  // A trigger of this tick will take the measurement.
  void expect_measurement() {
    refresh();  // of this state, not the last one asked about
    expect_ = true;
  }
  // The state changed other than by stepping (positions or angles set).
  void invalidate() { ++edits_; }
  // Force evaluations this cache asked of the engine so far (a measurement
  // counts one): the test that no state is evaluated twice reads it.
  std::int64_t evaluations() const { return evaluations_; }

 private:
  struct Key {
    std::int64_t step = -1, tick = -1, edits = -1;
    bool operator==(const Key&) const = default;
  };
  Key key() const { return {e_->step_count(), e_->tick(), edits_}; }
  void refresh();  // forgets what belongs to another state

  Engine* e_;
  std::int64_t edits_ = 0, evaluations_ = 0;
  Key at_;
  bool expect_ = false, have_forces_ = false, have_measurement_ = false, have_velocities_ = false;
  Measurement m_;
  Velocities v_;
};

// Why a run stopped before its last tick: exit code (host/base/errors.hpp),
// the status run.json records and the message for the user.
struct Stop {
  int code = 0;
  std::string status = "done";
  std::string message;
};

// What a trigger is given when it fires.
struct Tick {
  StateCache& cache;
  std::int64_t tick;  // schedule tick (Engine::tick)
  bool start;         // the first tick of a new run directory, before any step
  bool last;          // the run's last tick
  bool done;          // the at_done round after it
  Engine& engine() { return cache.engine(); }
};

struct Trigger {
  std::string name;
  // Fires at the ticks that are multiples of `every` (0: at none).
  std::int64_t every = 0;
  // At the start tick of a new run directory: OnPeriod if that tick is a
  // multiple of `every`, Always whatever it is.
  enum class Start { No, OnPeriod, Always } at_start = Start::No;
  bool at_last = false;     // at the run's last tick, whatever `every`
  bool each_chunk = false;  // at the end of every chunk (polls: progress, signals)
  bool at_done = false;     // once more after the last tick, when the run was not stopped
  bool measures = false;    // takes the measurement (its forces come with it)
  // What it does; a Stop ends the run after this trigger (later triggers of
  // this tick do not fire). An exception ends it too and passes through.
  std::function<std::optional<Stop>(Tick&)> fire;
};

// Steps between polls when nothing fires sooner: signals, progress.
inline constexpr std::int64_t kChunkSteps = 2000;

// Advances the engine to tick `last`, from chunk end to chunk end: a chunk
// ends at the next tick where a periodic trigger fires, at `last`, at
// kChunkSteps, and where the tuner (may be null) caps it; the tuner sets each
// chunk's thread count and times it. `start`: fire the at_start triggers
// first (a new run directory). The adaptive method lands exactly on each
// chunk end, so a trigger's period is part of its trajectory (not of the
// fixed methods', which take whole steps).
Stop run_triggers(StateCache& cache, const std::vector<Trigger>& triggers, std::int64_t last, bool start,
                  ThreadTuner* tuner);

}  // namespace spheroshear
