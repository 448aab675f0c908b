// The host launchers' thread team: threads that live as long as their
// engine and run one job after another, so a stage of a step costs one
// release and one join instead of a parallel region's fork and join
// (docs/performance.md, "A thread team across the stages").
//
// run(job) calls job(t, size()) on every member, the caller as member 0,
// and returns when all have returned; barrier(t) inside a job waits for
// every member. Each hand-over is one 128-byte block (two cache lines, which
// the CPU fetches together) that one thread writes and the others read, since
// a line moving between this machine's vCPUs costs ~0.1-0.3 us: the job and
// its epoch share a block, each member's arrival and its share of a
// reduction share one, and the barrier is a dissemination barrier (log2 size
// rounds, one written block per member and round). Waiting
// spins for kSpin, then a worker waiting for a job sleeps (C++20 atomic
// wait, a futex) and every other wait yields: an idle team does not keep a
// core busy while the host samples or writes. Results never depend on the
// team: the launchers give each member a static share and combine maxima.
#pragma once

#include <pthread.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace spheroshear {

class ThreadTeam {
 public:
  explicit ThreadTeam(int threads)
      : size_(threads < 1 ? 1 : threads), rounds_(rounds_for(size_)), member_(static_cast<std::size_t>(size_)),
        signal_(static_cast<std::size_t>(size_ * rounds_)) {
    workers_.reserve(static_cast<std::size_t>(size_ - 1));
    for (int t = 1; t < size_; ++t) workers_.emplace_back([this, t] { serve(t); });
  }
  ~ThreadTeam() {
    if (forked()) {  // the workers stayed in the parent process
      for (auto& w : workers_) w.detach();
      return;
    }
    control_.stop = true;
    release();
    for (auto& w : workers_) w.join();
  }
  ThreadTeam(const ThreadTeam&) = delete;
  ThreadTeam& operator=(const ThreadTeam&) = delete;

  int size() const { return size_; }

  template <class Job>
  void run(const Job& job) {
    if (size_ == 1) {
      job(0, 1);
      return;
    }
    // A child of fork() has only the thread that forked: the join would wait
    // forever (Python's multiprocessing forks, for one).
    if (forked()) throw std::logic_error("a thread team does not survive fork(): make the engine in the child");
    control_.job = &job;
    control_.call = [](const void* j, int t, int n) { (*static_cast<const Job*>(j))(t, n); };
    const unsigned e = release();
    job(0, size_);
    for (int t = 1; t < size_; ++t) {
      const std::atomic<unsigned>& done = member_[static_cast<std::size_t>(t)].done;
      wait_until([&] { return done.load(std::memory_order_acquire) == e; });
    }
  }

  // Every member of the running job meets here.
  void barrier(int t) {
    if (size_ == 1) return;
    Member& me = member_[static_cast<std::size_t>(t)];
    const unsigned b = ++me.barriers;
    for (int k = 0, step = 1; k < rounds_; ++k, step *= 2) {
      signal(k, (t + step) % size_).store(b, std::memory_order_release);
      const std::atomic<unsigned>& mine = signal(k, t);
      // Reached b (the partner may be one barrier ahead), modulo 2^32.
      wait_until([&] { return static_cast<int>(mine.load(std::memory_order_acquire) - b) >= 0; });
    }
  }

  // Member t's share of a reduction, read by the caller after run().
  double& partial(int t) { return member_[static_cast<std::size_t>(t)].partial; }

 private:
  // Spinning this long covers the host's work between the stages of a step.
  static constexpr std::chrono::microseconds kSpin{200};

  // Children of fork() since the team was made, counted by an atfork
  // handler registered with the first team.
  static std::atomic<unsigned>& forks() {
    static std::atomic<unsigned> count{0};
    static const int registered = pthread_atfork(nullptr, nullptr, [] { count.fetch_add(1); });
    (void)registered;
    return count;
  }
  bool forked() const { return forks().load(std::memory_order_relaxed) != forks_at_start_; }

  static int rounds_for(int n) {
    int r = 0;
    while ((1 << r) < n) ++r;
    return r;
  }

  static void pause() {
#if defined(__x86_64__) || defined(__i386__)
    _mm_pause();
#else
    std::this_thread::yield();
#endif
  }

  // Polls ready() for kSpin, then yields between polls. A team with more
  // members than the machine has cores yields at every poll: the member it
  // waits for may need this core.
  template <class Ready>
  bool spin_until(const Ready& ready) const {
    const auto t0 = std::chrono::steady_clock::now();
    for (unsigned k = 1;; ++k) {
      if (ready()) return true;
      if (oversubscribed_) std::this_thread::yield();
      else pause();
      if (k % 64 == 0 && std::chrono::steady_clock::now() - t0 > kSpin) return false;
    }
  }
  template <class Ready>
  void wait_until(const Ready& ready) const {
    if (spin_until(ready)) return;
    while (!ready()) std::this_thread::yield();
  }

  unsigned release() {
    const unsigned e = control_.epoch.load(std::memory_order_relaxed) + 1;
    control_.epoch.store(e, std::memory_order_seq_cst);
    if (sleepers_.load(std::memory_order_seq_cst) > 0) control_.epoch.notify_all();
    return e;
  }

  void serve(int t) {
    Member& me = member_[static_cast<std::size_t>(t)];
    unsigned seen = 0;
    for (;;) {
      const auto moved = [&] { return control_.epoch.load(std::memory_order_acquire) != seen; };
      if (!spin_until(moved)) {
        sleepers_.fetch_add(1, std::memory_order_seq_cst);
        while (control_.epoch.load(std::memory_order_seq_cst) == seen)
          control_.epoch.wait(seen, std::memory_order_seq_cst);
        sleepers_.fetch_sub(1, std::memory_order_seq_cst);
      }
      seen = control_.epoch.load(std::memory_order_acquire);
      if (control_.stop) return;
      control_.call(control_.job, t, size_);
      me.done.store(seen, std::memory_order_release);
    }
  }

  std::atomic<unsigned>& signal(int round, int t) {
    return signal_[static_cast<std::size_t>(round * size_ + t)].v;
  }

  // Written by the caller: the job, then its epoch.
  struct alignas(128) Control {
    std::atomic<unsigned> epoch{0};
    const void* job = nullptr;
    void (*call)(const void*, int, int) = nullptr;
    bool stop = false;
  };
  // Written by its member: the epoch of its last finished job, its share.
  struct alignas(128) Member {
    std::atomic<unsigned> done{0};
    double partial = 0;
    unsigned barriers = 0;
  };
  struct alignas(128) Signal {
    std::atomic<unsigned> v{0};
  };

  const int size_;
  const int rounds_;
  const bool oversubscribed_ = static_cast<unsigned>(size_) > std::thread::hardware_concurrency();
  const unsigned forks_at_start_ = forks().load();
  Control control_;
  alignas(128) std::atomic<int> sleepers_{0};
  std::vector<Member> member_;
  std::vector<Signal> signal_;
  std::vector<std::thread> workers_;
};

}  // namespace spheroshear
