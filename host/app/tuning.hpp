// Thread-count tuning by measurement (`run`/`resume` without --threads).
//
// Every OpenMP thread count gives the same trajectory bit for bit (tests:
// BandsOfAnyCountAgreeBitwise, SetThreadsMidRunKeepsTheTrajectory), so the
// count may follow whatever runs fastest now. On a machine whose cores are
// shared (a cloud VM), whether two threads at N ~ 10^3 beat one changes from
// one minute to the next (docs/performance.md, "Thread count tuned by
// measurement"), so no fixed rule is right for long: the tuner measures.
//
// Warm-up: the first chunk (kWarmupSteps, holding the run's first list
// build) runs the most threads and is no trial. Then trials: rounds of one
// trial per candidate, each ~trial_seconds of stepping (one or more chunks),
// the candidates in a rotated order each round. After `rounds` rounds it
// keeps the candidate of the lowest median seconds per step (ties: fewer
// threads), runs it for retune_seconds of stepping, then trials again. The wall time
// spent in the other candidates' trials bounds the cost: at most
// (rounds * trial_seconds) * (slowdown - 1) per retune period.
//
// The tuner is pure logic: the time loop (host/app/run.cpp) asks which count and
// how many steps the next chunk may take, times the chunk and records it.
#pragma once

#include <cstdint>
#include <map>
#include <vector>

namespace spheroshear {

struct ThreadTuning {
  std::vector<int> candidates;  // distinct, >= 1
  double trial_seconds = 0.1;   // stepping time of one trial (one or more chunks)
  int rounds = 3;               // trials per candidate and trial phase
  double retune_seconds = 30;   // stepping time between trial phases
};

// The candidates for `cores` cores, ascending: 1, ..., cores/4, cores/2, cores.
std::vector<int> thread_candidates(int cores);

class ThreadTuner {
 public:
  explicit ThreadTuner(ThreadTuning t);

  // The thread count the next chunk runs with.
  int threads() const;
  // The most steps the next chunk may take: the warm-up takes kWarmupSteps,
  // a trial ~trial_seconds of this count's latest step time, and a run of
  // the chosen count lasts until the retune period is up.
  std::int64_t max_steps() const;
  // A chunk of `steps` steps at threads() took `seconds` of wall time. The
  // first chunk is a warm-up (it holds the run's first list build and cold
  // caches): it sets the step time and counts, but is no trial.
  void record(std::int64_t steps, double seconds);

  // Whether the next chunk is part of a trial phase (the warm-up included).
  bool trialling() const { return trial_ >= 0; }
  // For run.json: candidates, phases run, steps at each count, and the last
  // trial phase's median microseconds per step of each candidate.
  struct Report {
    std::vector<int> candidates;
    int trial_phases = 0;
    std::map<int, std::int64_t> steps;
    std::map<int, double> last_us_per_step;
    int chosen = 1;
  };
  Report report() const;

  static constexpr std::int64_t kWarmupSteps = 20;

 private:
  int candidate_at(int k) const;  // the k-th trial chunk's candidate
  void finish_trials();

  ThreadTuning t_;
  int chosen_;
  bool warm_ = false;  // the warm-up chunk has run
  int trial_ = 0;      // index of the next trial chunk of this phase; -1 while running chosen_
  double since_ = 0;   // stepping seconds since the last trial phase
  std::int64_t trial_steps_ = 0;  // of the trial under way
  double trial_seconds_ = 0;
  std::map<int, double> step_seconds_;  // latest seconds per step of each count
  double last_step_seconds_ = 0;        // and of any count
  int phases_ = 0;
  std::vector<std::vector<double>> samples_;  // per candidate: seconds per step this phase
  std::map<int, std::int64_t> steps_;
  std::map<int, double> last_us_;
};

}  // namespace spheroshear
