// The thread tuner's choices from given chunk timings (host/app/tuning.hpp): no
// clock is read here, every timing is made up, so nothing depends on the
// speed of the machine running the test.
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <map>
#include <string>

#include "host/app/tuning.hpp"
#include "host/base/errors.hpp"

namespace spheroshear {
namespace {

// Runs chunks through the tuner: each takes max_steps() steps at a cost of
// us_per_step(threads) microseconds per step. Returns the thread count of
// every chunk.
std::vector<int> drive(ThreadTuner& t, int chunks, const std::function<double(int)>& us_per_step) {
  std::vector<int> used;
  for (int k = 0; k < chunks; ++k) {
    const int th = t.threads();
    const std::int64_t n = t.max_steps();
    used.push_back(th);
    t.record(n, 1e-6 * us_per_step(th) * static_cast<double>(n));
  }
  return used;
}

// A tuning whose trials and windows are one chunk each where the timings
// allow (window_chunks = 1), so that a test reads the phases chunk by chunk.
ThreadTuning whole(std::vector<int> candidates, double trial_seconds, int rounds, double retune_seconds) {
  ThreadTuning t{std::move(candidates), trial_seconds, rounds, retune_seconds};
  t.window_chunks = 1;
  return t;
}

TEST(ThreadTuner, Candidates) {
  EXPECT_EQ(thread_candidates(1), (std::vector<int>{1}));
  EXPECT_EQ(thread_candidates(2), (std::vector<int>{1, 2}));
  EXPECT_EQ(thread_candidates(6), (std::vector<int>{1, 3, 6}));
  EXPECT_EQ(thread_candidates(16), (std::vector<int>{1, 2, 4, 8, 16}));
  EXPECT_THROW(ThreadTuner(ThreadTuning{{}}), std::invalid_argument);
  EXPECT_THROW(ThreadTuner(ThreadTuning{{0, 2}}), std::invalid_argument);
}

// Warm-up at the most threads, then three rounds of one trial per count in
// rotated order (each trial one chunk here: all counts cost the same per
// step), then the count of the lowest median (a tie: the fewer threads).
TEST(ThreadTuner, TrialOrder) {
  ThreadTuner t(whole({1, 2}, 0.1, 3, 30));
  EXPECT_EQ(t.threads(), 2);
  EXPECT_EQ(t.max_steps(), ThreadTuner::kWarmupSteps);
  EXPECT_EQ(drive(t, 7, [](int) { return 20.0; }), (std::vector<int>{2, 1, 2, 2, 1, 1, 2}));
  EXPECT_FALSE(t.trialling());
  EXPECT_EQ(t.threads(), 1);
}

// Trials last ~trial_seconds whatever the step time of the count, so a
// trial may take a second, shorter chunk when its count is slower than the
// step time the first chunk was sized from.
TEST(ThreadTuner, PicksTheFasterCount) {
  for (const bool two_faster : {true, false}) {
    ThreadTuner t(whole({1, 2}, 0.1, 3, 30));
    const auto cost = [&](int th) { return th == 2 ? (two_faster ? 20.0 : 25.0) : 22.0; };
    drive(t, 1, cost);
    int chunks = 0;
    while (t.trialling() && chunks < 100) {
      drive(t, 1, cost);
      ++chunks;
    }
    EXPECT_GE(chunks, 6);
    EXPECT_LE(chunks, 9);
    EXPECT_FALSE(t.trialling());
    EXPECT_EQ(t.threads(), two_faster ? 2 : 1);
    const ThreadTuner::Report r = t.report();
    EXPECT_EQ(r.trial_phases, 1);
    EXPECT_EQ(r.chosen, two_faster ? 2 : 1);
    EXPECT_DOUBLE_EQ(r.last_us_per_step.at(1), 22.0);
    EXPECT_DOUBLE_EQ(r.last_us_per_step.at(2), two_faster ? 20.0 : 25.0);
  }
}

TEST(ThreadTuner, ChunkLengths) {
  ThreadTuner t(whole({1, 2}, 0.1, 3, 0.15));
  t.record(20, 20 * 50e-6);  // warm-up: 50 us per step
  EXPECT_EQ(t.max_steps(), 2000);  // 0.1 s of trial
  for (int k = 0; k < 6; ++k) t.record(t.max_steps(), t.max_steps() * 50e-6);
  EXPECT_FALSE(t.trialling());
  EXPECT_EQ(t.max_steps(), 2000);  // one 0.1 s watch window
  t.record(2000, 0.1);
  EXPECT_EQ(t.max_steps(), 1000);  // the rest of the 0.15 s period
  t.record(400, 0.02);
  EXPECT_EQ(t.max_steps(), 600);   // the rest of the period and of the window
  // A step slower than a whole trial still takes one step per chunk.
  ThreadTuner slow(whole({1, 2}, 0.1, 3, 30));
  slow.record(1, 0.5);
  EXPECT_EQ(slow.max_steps(), 1);
  // One candidate: no windows to watch, chunks as long as the period.
  ThreadTuner one(whole({1}, 0.1, 3, 30));
  one.record(20, 20 * 50e-6);
  EXPECT_EQ(one.max_steps(), 600000);
}

// Chunks cut short (the time loop ends one at every sample) add up to one
// trial of ~trial_seconds.
TEST(ThreadTuner, ShortChunksAddUpToOneTrial) {
  ThreadTuner t(whole({1, 2}, 0.01, 3, 30));
  std::vector<int> used;
  // 1 warm-up chunk, 3 trials of ten 1 ms chunks at 1 thread and 3 of nine
  // 1.2 ms chunks at 2.
  for (int k = 0; k < 58; ++k) {
    EXPECT_TRUE(k == 0 || t.trialling()) << k;
    const std::int64_t n = std::min<std::int64_t>(100, t.max_steps());
    used.push_back(t.threads());
    t.record(n, n * (t.threads() == 1 ? 10e-6 : 12e-6));
  }
  EXPECT_FALSE(t.trialling());
  EXPECT_EQ(t.threads(), 1);
  // Warm-up, then ten 100-step chunks at 1 (1 ms each) make the first trial.
  EXPECT_EQ(std::count(used.begin() + 1, used.begin() + 11, 1), 10);
  EXPECT_EQ(used[11], 2);
  EXPECT_DOUBLE_EQ(t.report().last_us_per_step.at(1), 10.0);
}

// The median of each candidate's trials decides: one outlier does not.
TEST(ThreadTuner, OneSlowTrialDoesNotDecide) {
  ThreadTuner t(whole({1, 2}, 0.1, 3, 30));
  int twos = 0;
  const auto cost = [&](int th) {
    if (th == 1) return 30.0;
    return ++twos == 2 ? 500.0 : 20.0;  // the warm-up is the first 2; then the first trial at 2
  };
  drive(t, 1, cost);
  for (int k = 0; t.trialling() && k < 100; ++k) drive(t, 1, cost);
  EXPECT_FALSE(t.trialling());
  EXPECT_EQ(t.threads(), 2);
  EXPECT_DOUBLE_EQ(t.report().last_us_per_step.at(2), 20.0);
}

// After retune_seconds of stepping it trials again and follows a change too
// small to count as a slowdown.
TEST(ThreadTuner, RetunesWhenTheMachineChanges) {
  ThreadTuner t(whole({1, 2}, 0.1, 3, 30));
  drive(t, 7, [](int th) { return th == 2 ? 10.0 : 15.0; });
  ASSERT_EQ(t.threads(), 2);
  // The second core becomes slower, by less than twice: the run goes on at
  // 2 until the 30 s period ends (300 windows of 0.1 s), then trials and
  // moves to 1.
  const auto slow2 = [](int th) { return th == 2 ? 18.0 : 15.0; };
  const std::vector<int> used = drive(t, 300, slow2);
  EXPECT_EQ(used, std::vector<int>(300, 2));
  EXPECT_TRUE(t.trialling());
  drive(t, 6, slow2);
  EXPECT_FALSE(t.trialling());
  EXPECT_EQ(t.threads(), 1);
  const ThreadTuner::Report r = t.report();
  EXPECT_EQ(r.trial_phases, 2);
  EXPECT_GT(r.steps.at(1), 0);
  EXPECT_GT(r.steps.at(2), 0);
  ASSERT_EQ(r.retunes.size(), 2u);
  EXPECT_EQ(r.retunes[0].reason, "start");
  EXPECT_EQ(r.retunes[0].chosen, 2);
  EXPECT_EQ(r.retunes[1].reason, "period");
  EXPECT_EQ(r.retunes[1].threads_before, 2);
  EXPECT_NEAR(r.retunes[1].stepping_seconds, 30.0, 0.01);
  EXPECT_EQ(r.retunes[1].chosen, 1);
  EXPECT_DOUBLE_EQ(r.retunes[1].trial_us_per_step.at(2), 18.0);
}

// Runs the tuner through its start-up trials to 2 threads at 10 us per step
// (1 thread: 15 us); returns the steps taken.
std::int64_t start_at_two(ThreadTuner& t) {
  std::int64_t steps = 0;
  for (int k = 0; k < 7; ++k) {
    const std::int64_t n = t.max_steps();
    t.record(n, 1e-6 * (t.threads() == 2 ? 10.0 : 15.0) * static_cast<double>(n));
    steps += n;
  }
  return steps;
}

// The chosen count slows down to 4x its trial median: after two slow watch
// windows (0.5 s of stepping, not the 30 s period) a trial phase
// starts, and it moves the run to 1 thread. run.json's record says when,
// why and from which timings.
TEST(ThreadTuner, ASlowdownTrialsAtOnceAndTheChoiceMoves) {
  ThreadTuner t(whole({1, 2}, 0.1, 3, 30));
  std::int64_t steps = start_at_two(t);
  ASSERT_FALSE(t.trialling());
  ASSERT_EQ(t.threads(), 2);
  // Some normal windows first.
  for (int k = 0; k < 20; ++k) {
    const std::int64_t n = t.max_steps();
    t.record(n, 10e-6 * static_cast<double>(n));
    steps += n;
  }
  ASSERT_FALSE(t.trialling());
  const std::int64_t onset = steps;
  const auto cost = [](int th) { return th == 2 ? 40.0 : 15.0; };
  EXPECT_EQ(drive(t, 1, cost), std::vector<int>{2});
  EXPECT_FALSE(t.trialling());  // one slow window is not enough
  EXPECT_EQ(drive(t, 1, cost), std::vector<int>{2});
  EXPECT_TRUE(t.trialling());  // two are
  drive(t, 20, cost);
  EXPECT_FALSE(t.trialling());
  EXPECT_EQ(t.threads(), 1);
  const ThreadTuner::Report r = t.report();
  EXPECT_EQ(r.trial_phases, 2);
  EXPECT_EQ(r.chosen, 1);
  ASSERT_EQ(r.retunes.size(), 2u);
  const ThreadTuner::Retune& s = r.retunes[1];
  EXPECT_EQ(s.reason, "slowdown");
  EXPECT_EQ(s.threads_before, 2);
  // Two windows of 0.1 s: one sized at 10 us per step (0.4 s at 40), one at 40.
  EXPECT_EQ(s.step, onset + 10000 + 2500);
  EXPECT_DOUBLE_EQ(s.reference_us_per_step, 10.0);
  ASSERT_EQ(s.slow_us_per_step.size(), 2u);
  EXPECT_NEAR(s.slow_us_per_step[0], 40.0, 1e-9);
  EXPECT_NEAR(s.slow_us_per_step[1], 40.0, 1e-9);
  EXPECT_EQ(s.chosen, 1);
  EXPECT_GT(s.decided_step, s.step);
  EXPECT_NEAR(s.trial_us_per_step.at(1), 15.0, 1e-9);
  EXPECT_NEAR(s.trial_us_per_step.at(2), 40.0, 1e-9);
}

// With the default chunking (a window in four chunks at least) a count that
// collapses 60-fold costs its first chunk, a quarter window sized at the old
// speed, before the windows shrink to its new step time: ~1.6 s of wall
// time at the collapsed count before the trials, where whole-window chunks
// cost ~6 s.
TEST(ThreadTuner, ACollapsedCountIsSeenWithinAQuarterWindowTimesTheCollapse) {
  for (const int parts : {4, 1}) {
    ThreadTuning tuning{{1, 2}, 0.1, 3, 30};
    tuning.window_chunks = parts;
    ThreadTuner t(tuning);
    for (int k = 0; k < 200 && (k == 0 || t.trialling()); ++k) drive(t, 1, [](int th) { return th == 2 ? 10.0 : 15.0; });
    ASSERT_FALSE(t.trialling());
    ASSERT_EQ(t.threads(), 2);
    EXPECT_EQ(t.max_steps(), parts == 4 ? 2500 : 10000);
    double wall = 0;
    for (int k = 0; k < 100 && !t.trialling(); ++k) {
      const std::int64_t n = t.max_steps();
      t.record(n, 600e-6 * static_cast<double>(n));
      wall += 600e-6 * static_cast<double>(n);
    }
    ASSERT_TRUE(t.trialling());
    if (parts == 4) {
      EXPECT_NEAR(wall, 1.5 + 0.1, 0.02) << parts;
    } else {
      EXPECT_NEAR(wall, 6.0 + 0.1, 0.02) << parts;
    }
    EXPECT_EQ(t.report().retunes.back().reason, "slowdown");
  }
}

// A period that ends while a slow window waits for its verdict waits one
// window: the drop is named a slowdown, not a period.
TEST(ThreadTuner, ASlowdownAtTheEndOfAPeriodIsASlowdown) {
  ThreadTuner t(whole({1, 2}, 0.1, 3, 0.25));
  start_at_two(t);
  ASSERT_EQ(t.threads(), 2);
  t.record(10000, 0.1);
  t.record(10000, 0.1);
  t.record(10000, 0.4);  // slow, and the period is up
  EXPECT_FALSE(t.trialling());
  t.record(2500, 0.1);
  ASSERT_TRUE(t.trialling());
  EXPECT_EQ(t.report().retunes.back().reason, "slowdown");
  // And a period whose last window is not slow trials as a period.
  ThreadTuner p(whole({1, 2}, 0.1, 3, 0.25));
  start_at_two(p);
  p.record(10000, 0.1);
  p.record(10000, 0.1);
  EXPECT_FALSE(p.trialling());
  p.record(10000, 0.1);
  ASSERT_TRUE(p.trialling());
  EXPECT_EQ(p.report().retunes.back().reason, "period");
}

// A brief slowdown, even a long stall within one short chunk, costs no
// trial phase: only consecutive slow windows do, and a window is judged on
// its whole ~0.1 s, not on a chunk.
TEST(ThreadTuner, ABriefSlowdownDoesNotTrial) {
  ThreadTuner t(whole({1, 2}, 0.1, 3, 1000));  // no period retune here
  start_at_two(t);
  ASSERT_EQ(t.threads(), 2);
  // One slow window, then normal ones; then every other window slow. Each
  // chunk is one window (10000 steps: 0.1 s at 10 us, 1 s at 100).
  for (int k = 0; k < 100; ++k) {
    const bool slow = k == 3 || (k >= 50 && k % 2 == 0);
    t.record(10000, (slow ? 100e-6 : 10e-6) * 10000);
    ASSERT_FALSE(t.trialling()) << k;
  }
  // Chunks of 10 steps (a sample every 10 steps): one of them stalls for
  // 0.3 s, three windows' worth. It makes one window slow, not two.
  for (int k = 0; k < 1000; ++k) {
    t.record(10, k == 500 ? 0.3 : 10 * 10e-6);
    ASSERT_FALSE(t.trialling()) << k;
  }
  // The same stall in two consecutive windows is a slowdown.
  for (int k = 0; k < 3; ++k) {
    t.record(10, 0.3);
  }
  EXPECT_TRUE(t.trialling());
  const ThreadTuner::Report r = t.report();
  ASSERT_EQ(r.retunes.size(), 2u);
  EXPECT_EQ(r.retunes[1].reason, "slowdown");
  EXPECT_EQ(r.retunes[1].chosen, -1);  // still trialling
}

// The candidates of --threads N never go above N, the tuner runs none
// above its candidates whatever the timings, and a slowdown moves the run
// among them only; N = 1 leaves one candidate, which never trials.
TEST(ThreadTuner, TheUpperBoundIsRespected) {
  for (int bound = 1; bound <= 12; ++bound) {
    const std::vector<int> c = thread_candidates(bound);
    EXPECT_EQ(c.back(), bound);
    EXPECT_EQ(c.front(), 1);
    EXPECT_TRUE(std::is_sorted(c.begin(), c.end()));
    ThreadTuner t(whole(c, 0.1, 3, 30));
    // More threads are faster (the best is the bound), until the most
    // threads slow down 10x: then the next count down is the best.
    int chunks = 0;
    const auto cost = [&](int th) { return (chunks > 60 && th == bound) ? 1000.0 : 100.0 / th; };
    std::vector<int> used;
    for (; chunks < 200; ++chunks) {
      const std::vector<int> u = drive(t, 1, cost);
      used.push_back(u[0]);
    }
    EXPECT_LE(*std::max_element(used.begin(), used.end()), bound) << bound;
    for (int u : used) EXPECT_TRUE(std::find(c.begin(), c.end(), u) != c.end()) << bound << " ran " << u;
    const ThreadTuner::Report r = t.report();
    if (bound == 1) {
      EXPECT_EQ(used, std::vector<int>(200, 1));
      EXPECT_TRUE(r.retunes.empty());
      continue;
    }
    EXPECT_EQ(r.chosen, c[c.size() - 2]) << bound;
    ASSERT_GE(r.retunes.size(), 2u) << bound;
    EXPECT_EQ(r.retunes[0].chosen, bound);
    EXPECT_EQ(r.retunes[1].reason, "slowdown");
  }
}

// The test hook: the rules' factors apply to the timing of their count's
// chunks within their steps only (here the run's steps, as the time loop
// passes them), as if that count had slowed down at a given step.
TEST(ThreadTuner, InjectedSlowdownRules) {
  const std::vector<SlowdownRule> rules = parse_slowdown_rules("threads=2,after_step=100000,factor=8");
  ASSERT_EQ(rules.size(), 1u);
  EXPECT_EQ(rules[0].threads, 2);
  EXPECT_EQ(rules[0].after_step, 100000);
  EXPECT_DOUBLE_EQ(rules[0].factor, 8.0);
  ThreadTuning tuning = whole({1, 2}, 0.1, 3, 30);
  tuning.injected = rules;
  ThreadTuner t(tuning);
  std::int64_t step = 1000;  // a resumed run: steps from its checkpoint's
  for (int k = 0; k < 200 && step < 300000; ++k) {
    const std::int64_t n = t.max_steps();
    step += n;
    t.record(n, (t.threads() == 2 ? 8e-6 : 10e-6) * static_cast<double>(n), step);
  }
  const ThreadTuner::Report r = t.report();
  ASSERT_EQ(r.retunes.size(), 2u);
  EXPECT_EQ(r.retunes[0].step, 1020);
  EXPECT_EQ(r.retunes[0].chosen, 2);
  EXPECT_EQ(r.retunes[1].reason, "slowdown");
  EXPECT_GT(r.retunes[1].step, 100000);
  EXPECT_LT(r.retunes[1].step, 100000 + 3 * 12500);  // within the third window at 8 us
  EXPECT_NEAR(r.retunes[1].slow_us_per_step.back(), 64.0, 1e-9);
  EXPECT_EQ(r.retunes[1].chosen, 1);

  const auto two = parse_slowdown_rules("threads=1,until_step=50,factor=100;threads=2,after_step=50,factor=1e3;");
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].until_step, 50);
  EXPECT_EQ(two[0].after_step, -1);
  EXPECT_DOUBLE_EQ(two[1].factor, 1000.0);
  EXPECT_TRUE(parse_slowdown_rules("").empty());
  // Timings replaced: 2 threads cost 1000 us per step until step 5000, then 8000.
  ThreadTuning fixed{{1, 2}, 0.1, 3, 30};  // the default chunking
  fixed.injected = parse_slowdown_rules(
      "threads=1,us_per_step=2000;threads=2,until_step=5000,us_per_step=1000;threads=2,after_step=5000,us_per_step=8000");
  ASSERT_EQ(fixed.injected.size(), 3u);
  ThreadTuner f(fixed);
  for (std::int64_t s = 0; s < 8000;) {
    const std::int64_t n = std::min<std::int64_t>(f.max_steps(), 37);  // any real chunking
    f.record(n, 1e-9 * static_cast<double>(n), s += n);
  }
  const ThreadTuner::Report fr = f.report();
  ASSERT_EQ(fr.retunes.size(), 2u);
  EXPECT_EQ(fr.retunes[0].chosen, 2);
  EXPECT_DOUBLE_EQ(fr.retunes[0].trial_us_per_step.at(2), 1000.0);
  EXPECT_DOUBLE_EQ(fr.retunes[0].trial_us_per_step.at(1), 2000.0);
  EXPECT_EQ(fr.retunes[1].reason, "slowdown");
  EXPECT_GT(fr.retunes[1].step, 5000);
  EXPECT_LE(fr.retunes[1].step, 5000 + 2 * 100);  // two windows of at most 100 steps
  EXPECT_EQ(fr.retunes[1].chosen, 1);
  EXPECT_DOUBLE_EQ(fr.retunes[1].trial_us_per_step.at(2), 8000.0);

  for (const char* bad : {"threads=2", "factor=8", "threads=0,factor=8", "threads=2,factor=0", "threads=2,factor=x",
                          "threads=2,factor=8,after=3", "threads=2,factor=8,after_step=-1", "threads",
                          "threads=2,factor=8,us_per_step=10", "threads=2,us_per_step=-1"}) {
    try {
      parse_slowdown_rules(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("SPHEROSHEAR_INJECT_SLOWDOWN"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
}

TEST(ThreadTuner, EqualTimesPreferFewerThreads) {
  ThreadTuner t(whole({1, 2, 4}, 0.1, 1, 30));
  drive(t, 4, [](int) { return 10.0; });
  EXPECT_EQ(t.threads(), 1);
}

TEST(ThreadTuner, OneCandidateNeverTrials) {
  ThreadTuner t(whole({1}, 0.1, 3, 30));
  const std::vector<int> used = drive(t, 50, [](int) { return 10.0; });
  EXPECT_EQ(used, std::vector<int>(50, 1));
  EXPECT_EQ(t.report().trial_phases, 0);
  EXPECT_FALSE(t.trialling());
}

}  // namespace
}  // namespace spheroshear
