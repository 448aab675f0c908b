// The thread tuner's choices from given chunk timings (host/app/tuning.hpp): no
// clock is read here, every timing is made up, so nothing depends on the
// speed of the machine running the test.
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <map>

#include "host/app/tuning.hpp"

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
  ThreadTuner t(ThreadTuning{{1, 2}, 0.1, 3, 30});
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
    ThreadTuner t(ThreadTuning{{1, 2}, 0.1, 3, 30});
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
  ThreadTuner t(ThreadTuning{{1, 2}, 0.1, 3, 30});
  t.record(20, 20 * 50e-6);  // warm-up: 50 us per step
  EXPECT_EQ(t.max_steps(), 2000);  // 0.1 s of trial
  for (int k = 0; k < 6; ++k) t.record(t.max_steps(), t.max_steps() * 50e-6);
  EXPECT_FALSE(t.trialling());
  EXPECT_EQ(t.max_steps(), 600000);  // the rest of the 30 s period
  t.record(200000, 10.0);
  EXPECT_EQ(t.max_steps(), 400000);
  // A step slower than a whole trial still takes one step per chunk.
  ThreadTuner slow(ThreadTuning{{1, 2}, 0.1, 3, 30});
  slow.record(1, 0.5);
  EXPECT_EQ(slow.max_steps(), 1);
}

// Chunks cut short (the time loop ends one at every sample) add up to one
// trial of ~trial_seconds.
TEST(ThreadTuner, ShortChunksAddUpToOneTrial) {
  ThreadTuner t(ThreadTuning{{1, 2}, 0.01, 3, 30});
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
  ThreadTuner t(ThreadTuning{{1, 2}, 0.1, 3, 30});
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

// After retune_seconds of stepping it trials again and follows a change.
TEST(ThreadTuner, RetunesWhenTheMachineChanges) {
  ThreadTuner t(ThreadTuning{{1, 2}, 0.1, 3, 30});
  drive(t, 7, [](int th) { return th == 2 ? 10.0 : 15.0; });
  ASSERT_EQ(t.threads(), 2);
  // The second core becomes slow: the run goes on at 2 until the period
  // ends, then trials and moves to 1.
  const auto slow2 = [](int th) { return th == 2 ? 40.0 : 15.0; };
  const std::vector<int> used = drive(t, 1 + 6, slow2);
  EXPECT_EQ(used.front(), 2);
  EXPECT_TRUE(!t.trialling());
  EXPECT_EQ(t.threads(), 1);
  const ThreadTuner::Report r = t.report();
  EXPECT_EQ(r.trial_phases, 2);
  EXPECT_GT(r.steps.at(1), 0);
  EXPECT_GT(r.steps.at(2), 0);
}

TEST(ThreadTuner, EqualTimesPreferFewerThreads) {
  ThreadTuner t(ThreadTuning{{1, 2, 4}, 0.1, 1, 30});
  drive(t, 4, [](int) { return 10.0; });
  EXPECT_EQ(t.threads(), 1);
}

TEST(ThreadTuner, OneCandidateNeverTrials) {
  ThreadTuner t(ThreadTuning{{1}, 0.1, 3, 30});
  const std::vector<int> used = drive(t, 50, [](int) { return 10.0; });
  EXPECT_EQ(used, std::vector<int>(50, 1));
  EXPECT_EQ(t.report().trial_phases, 0);
  EXPECT_FALSE(t.trialling());
}

}  // namespace
}  // namespace spheroshear
