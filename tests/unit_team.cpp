// The host launchers' thread team (kernels/team.hpp) and the launchers'
// static shares on it (kernels/launch.hpp): every member runs every job
// once, a barrier separates what members write from what the others read,
// a worker that went to sleep wakes for the next job, and the launchers on
// a team give the serial launcher's values.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <thread>
#include <vector>

#include "kernels/launch.hpp"
#include "kernels/team.hpp"

namespace spheroshear {
namespace {

TEST(Team, EveryMemberRunsEveryJobOnce) {
  for (const int size : {1, 2, 3, 5}) {
    ThreadTeam team(size);
    ASSERT_EQ(team.size(), size);
    std::vector<int> calls(static_cast<std::size_t>(size), 0);
    std::vector<int> seen_size(static_cast<std::size_t>(size), 0);
    constexpr int kJobs = 2000;
    for (int j = 0; j < kJobs; ++j)
      team.run([&](int t, int n) {
        ++calls[static_cast<std::size_t>(t)];
        seen_size[static_cast<std::size_t>(t)] = n;
      });
    for (int t = 0; t < size; ++t) {
      EXPECT_EQ(calls[static_cast<std::size_t>(t)], kJobs) << "size " << size << " member " << t;
      EXPECT_EQ(seen_size[static_cast<std::size_t>(t)], size);
    }
  }
}

// Phase r: each member writes its slot with r; after the barrier every
// member must read r in every slot, before anyone writes r + 1. A barrier
// that let a member through early would show an old or a newer value.
TEST(Team, BarrierSeparatesWritesFromReads) {
  for (const int size : {2, 3, 4, 5}) {
    ThreadTeam team(size);
    std::vector<long> slot(static_cast<std::size_t>(size) * 16, -1);  // members 128 bytes apart
    std::vector<int> wrong(static_cast<std::size_t>(size), 0);
    constexpr int kRounds = 500;
    team.run([&](int t, int n) {
      for (int r = 0; r < kRounds; ++r) {
        slot[static_cast<std::size_t>(t) * 16] = r;
        team.barrier(t);
        for (int u = 0; u < n; ++u)
          if (slot[static_cast<std::size_t>(u) * 16] != r) ++wrong[static_cast<std::size_t>(t)];
        team.barrier(t);
      }
    });
    EXPECT_EQ(std::accumulate(wrong.begin(), wrong.end(), 0), 0) << "size " << size;
  }
}

// Past the spin time the workers sleep; the next job must wake them, and
// a team whose workers sleep must still shut down.
TEST(Team, SleepingWorkersWakeForTheNextJob) {
  ThreadTeam team(3);
  int total = 0;
  for (int j = 0; j < 10; ++j) {
    std::this_thread::sleep_for(std::chrono::milliseconds(3));
    std::vector<int> ran(3, 0);
    team.run([&](int t, int) { ran[static_cast<std::size_t>(t)] = 1; });
    total += ran[0] + ran[1] + ran[2];
  }
  EXPECT_EQ(total, 30);
  ThreadTeam idle(2);
  std::this_thread::sleep_for(std::chrono::milliseconds(3));
}  // both destroyed with sleeping workers: the test's timeout catches a hang

// A child of fork() has no workers: its first job must fail with an error
// (not wait forever), and the parent's team must go on.
TEST(Team, AJobInAForkedChildIsAnErrorNotAHang) {
  ThreadTeam team(2);
  team.run([](int, int) {});
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    try {
      team.run([](int, int) {});
    } catch (const std::logic_error&) {
      _exit(0);
    }
    _exit(1);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "the child's job did not throw";
  int ran = 0;
  team.run([&](int t, int) {
    if (t == 1) ran = 1;
  });
  EXPECT_EQ(ran, 1);
}

TEST(Team, SharesCoverTheRangeInWholeGrains) {
  for (const int n : {0, 1, 7, 64, 1000, 1031})
    for (const int nth : {1, 2, 3, 5})
      for (const int grain : {1, 8, 64}) {
        int next = 0;
        for (int t = 0; t < nth; ++t) {
          const detail::Share s = detail::share(n, t, nth, grain);
          EXPECT_EQ(s.begin, next) << n << " " << nth << " " << grain << " " << t;
          EXPECT_LE(s.begin, s.end);
          if (s.end < n) {
            EXPECT_EQ(s.end % grain, 0);
          }
          next = s.end;
        }
        EXPECT_EQ(next, n) << n << " " << nth << " " << grain;
      }
}

struct Value {
  const double* v;
  double operator()(int i) const { return v[i]; }
};
struct Twice {
  const double* in;
  double* out;
  static constexpr bool independent_lanes = true;
  void operator()(int i) const { out[i] = 2 * in[i]; }
};
struct Neighbour {
  const double* twice;  // written by the first loop, read across shares
  double operator()(int i) const { return twice[(i * 37 + 11) % 1031]; }
};

// The launchers on a team against the serial launcher: a max with NaN
// entries (ignored, as std::max(m, v) does) whose largest value sits in the
// last member's share, and two loops whose second reads what other
// members' first loops wrote.
TEST(Team, LaunchersOnATeamGiveTheSerialValues) {
  constexpr int n = 1031;
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) v[static_cast<std::size_t>(i)] = std::fmod(i * 0.618, 1.0);
  v[5] = std::numeric_limits<double>::quiet_NaN();
  v[n - 2] = 7.5;
  const double serial = parallel_max(SerialExec{}, n, Value{v.data()});
  ASSERT_EQ(serial, 7.5);
  std::vector<double> twice_serial(n), twice(n);
  const double serial2 =
      parallel_for_then_max(SerialExec{}, n, Twice{v.data(), twice_serial.data()}, n, Neighbour{twice_serial.data()});
  for (const int size : {2, 3, 5}) {
    ThreadTeam team(size);
    for (ThreadTeam* tm : {&team, static_cast<ThreadTeam*>(nullptr)}) {
      const OpenMPExec ex{size, tm};
      EXPECT_EQ(parallel_max(ex, n, Value{v.data()}), serial) << "size " << size << (tm ? " team" : " region");
      std::fill(twice.begin(), twice.end(), 0.0);
      EXPECT_EQ(parallel_for_then_max(ex, n, Twice{v.data(), twice.data()}, n, Neighbour{twice.data()}), serial2);
      for (int i = 0; i < n; ++i)
        if (i != 5) {
          EXPECT_EQ(twice[static_cast<std::size_t>(i)], twice_serial[static_cast<std::size_t>(i)]);
        }
    }
  }
}

}  // namespace
}  // namespace spheroshear
