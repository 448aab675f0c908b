// Thread-count tuning by measurement (`run`/`resume`: up to --threads N, or
// up to all cores without it).
//
// Every OpenMP thread count gives the same trajectory bit for bit (tests:
// BandsOfAnyCountAgreeBitwise, SetThreadsMidRunKeepsTheTrajectory), so the
// count may follow whatever runs fastest now. On a machine whose cores are
// shared (a cloud VM), whether two threads at N ~ 10^3 beat one changes from
// one minute to the next (docs/performance.md, "Thread count tuned by
// measurement"), and a core taken by another process makes two threads many
// times slower than one, so no fixed rule is right for long: the tuner measures.
//
// Warm-up: the first chunk (kWarmupSteps, holding the run's first list
// build) runs the most threads and is no trial. Then a trial phase: rounds of
// one trial per candidate, each ~trial_seconds of stepping (one or more
// chunks), the candidates in a rotated order each round. After `rounds`
// rounds it keeps the candidate of the lowest median seconds per step (ties:
// fewer threads) and runs it. A new trial phase starts
//   - "period": after retune_seconds of stepping at the chosen count (one
//     window later where that window may complete a slowdown), or
//   - "slowdown": at once when `slow_windows` consecutive watch windows (each
//     ~trial_seconds of stepping at the chosen count, one or more chunks)
//     take more than `slowdown` times the chosen count's median of the last
//     trial phase per step. A window, not a chunk, so that short chunks (a
//     sample every few steps) are not judged on a few microseconds; two of
//     them, so that one stall (a list build, a page fault, a preemption)
//     does not cost a trial phase.
// The wall time spent in the other candidates' trials bounds the cost: at
// most (rounds * trial_seconds) * (slowdown - 1) per trial phase.
//
// The tuner is pure logic: the time loop (host/app/triggers.cpp) asks which
// count and how many steps the next chunk may take, times the chunk and
// records it.
#pragma once

#include <cstdint>
#include <deque>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace spheroshear {

// A test hook (docs/operations.md, "Threads"): the environment variable
// SPHEROSHEAR_INJECT_SLOWDOWN changes the measured wall time of a chunk run
// at `threads` threads that ends after step `after_step` and at or before
// step `until_step`, as if that count had slowed down: `factor` multiplies
// it, or `us_per_step` replaces it by steps * us_per_step microseconds (a
// timing that no load of the machine changes, for tests that must not
// flake). Only the tuner's timing sees it, so the trajectory is untouched.
struct SlowdownRule {
  int threads = 0;
  std::int64_t after_step = -1;
  std::int64_t until_step = std::numeric_limits<std::int64_t>::max();
  double factor = 0;       // > 0: multiplies the chunk's seconds
  double us_per_step = 0;  // > 0: replaces them
};
inline constexpr const char* kInjectSlowdownVariable = "SPHEROSHEAR_INJECT_SLOWDOWN";
// Rules separated by ';', each "threads=T,factor=F" or "threads=T,us_per_step=U",
// with optional ",after_step=K" and ",until_step=K"; the rules that match a
// chunk apply in their order. Throws InputError naming the variable and the rule.
std::vector<SlowdownRule> parse_slowdown_rules(const std::string& spec);
// The rules of the environment variable; none when it is unset or empty.
std::vector<SlowdownRule> slowdown_rules_from_env();

struct ThreadTuning {
  std::vector<int> candidates;  // distinct, >= 1
  double trial_seconds = 0.1;   // stepping time of one trial and of one watch window
  int rounds = 3;               // trials per candidate and trial phase
  double retune_seconds = 30;   // stepping time between trial phases
  double slowdown = 2;          // a watch window slower than this times the chosen count's median is slow
  int slow_windows = 2;         // consecutive slow windows that start a trial phase
  int window_chunks = 4;        // a trial or window takes at least this many chunks (sized as below)
  std::vector<SlowdownRule> injected = {};  // the test hook's rules (above)
};

// The candidates for up to `cores` threads, ascending: 1, ..., cores/4, cores/2, cores.
std::vector<int> thread_candidates(int cores);

class ThreadTuner {
 public:
  explicit ThreadTuner(ThreadTuning t);

  // The thread count the next chunk runs with.
  int threads() const;
  // The most steps the next chunk may take: the warm-up takes kWarmupSteps,
  // a chunk of a trial or a watch window at most trial_seconds / window_chunks
  // (at this count's latest step time) and no more than the trial or window
  // lacks, and none past the end of the retune period.
  std::int64_t max_steps() const;
  // A chunk of `steps` steps at threads() took `seconds` of wall time and
  // ended at step `end_step` of the run (< 0: the tuner counts the steps
  // itself, from 0). The first chunk is a warm-up (it holds the run's first
  // list build and cold caches): it sets the step time and counts, but is no
  // trial.
  void record(std::int64_t steps, double seconds, std::int64_t end_step = -1);

  // Whether the next chunk is part of a trial phase (the warm-up included).
  bool trialling() const { return trial_ >= 0; }

  // One trial phase: why and when it started, what led to it, what it chose.
  struct Retune {
    std::int64_t step = 0;            // the run's step when it started
    std::string reason;               // "start" (after the warm-up), "period" or "slowdown"
    int threads_before = 0;           // the count it ran until then
    double stepping_seconds = 0;      // "period": stepping at threads_before since the last phase
    double reference_us_per_step = 0; // "slowdown": threads_before's median of the last phase
    std::vector<double> slow_us_per_step;  // "slowdown": the slow windows
    std::map<int, double> trial_us_per_step;  // this phase's median of each candidate
    std::int64_t decided_step = -1;   // the step where it chose; -1: the run ended during it
    int chosen = -1;                  // the count chosen after it; -1: the run ended during it
  };
  // For run.json: candidates, phases finished, steps at each count, the last
  // finished trial phase's median microseconds per step of each candidate,
  // and every trial phase (the latest kMaxLogged; `retunes_dropped` earlier).
  struct Report {
    std::vector<int> candidates;
    int trial_phases = 0;
    std::map<int, std::int64_t> steps;
    std::map<int, double> last_us_per_step;
    int chosen = 1;
    std::vector<Retune> retunes;
    std::int64_t retunes_dropped = 0;
  };
  Report report() const;

  static constexpr std::int64_t kWarmupSteps = 20;
  static constexpr std::size_t kMaxLogged = 1000;

 private:
  int candidate_at(int k) const;  // the k-th trial chunk's candidate
  bool watching() const;          // running the chosen count, with a median to compare with
  void begin_trials(const char* reason);
  void finish_trials();

  ThreadTuning t_;
  int chosen_;
  bool warm_ = false;  // the warm-up chunk has run
  int trial_ = 0;      // index of the next trial chunk of this phase; -1 while running chosen_
  double since_ = 0;   // stepping seconds since the last trial phase
  std::int64_t step_ = 0;         // the run's step at the end of the last chunk
  std::int64_t window_steps_ = 0;  // of the trial or watch window under way
  double window_seconds_ = 0;
  std::vector<double> slow_us_;   // the consecutive slow windows so far
  std::map<int, double> step_seconds_;  // latest seconds per step of each count
  double last_step_seconds_ = 0;        // and of any count
  int phases_ = 0;
  std::vector<std::vector<double>> samples_;  // per candidate: seconds per step this phase
  std::map<int, std::int64_t> steps_;
  std::map<int, double> last_us_;
  std::deque<Retune> log_;
  std::int64_t dropped_ = 0;
};

}  // namespace spheroshear
