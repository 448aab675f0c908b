// Reliability, done for real on the spheroshear binary: kill -9 at random
// moments and resume, damaged checkpoints, a full disk and a file-size limit.
// Each case ends by comparing the finished run with an uninterrupted one
// byte for byte (time series, trajectory, summary, online analysis), so
// "nothing computed is lost" and "the result is not silently different" are
// both asserted, not just "it did not crash".
//
// The kill moments come from a seeded generator: SPHEROSHEAR_KILL_SEED
// replays a failing sequence (the seed is printed).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <map>
#include <random>
#include <thread>

#include "cli_support.hpp"
#include "host/io/checkpoint.hpp"
#include "host/base/errors.hpp"

using namespace spheroshear::test;
namespace fs = std::filesystem;

namespace {

// ~0.5 s on one thread here; 20 checkpoints, 100 frames with extras, online
// analysis whose accumulators travel in the checkpoint.
const std::vector<std::string> kSets = {
    "system.n=192",
    "system.packing_fraction=0.88",
    "physics.shear_rate=0.005",
    "run.strain=1.0",
    "run.discard_strain=0.2",
    "run.checkpoint_every_strain=0.05",
    "output.timeseries_every_strain=0.005",
    "output.trajectory_every_strain=0.01",
    "output.per_particle=[\"force\",\"velocity\"]",
    "sample.observables=[\"orientation\",\"flow_profile\"]",
    "sample.every_strain=0.02",
};

// `strain` (when not empty) replaces the run.strain of kSets.
std::vector<std::string> run_args(const std::string& out, bool force, const std::string& strain = "") {
  std::vector<std::string> a = {"run", "--out", out, "--threads", "1", "--quiet"};
  if (force) a.push_back("--force");
  for (const std::string& s : kSets) {
    a.push_back("--set");
    a.push_back(strain.empty() || s.rfind("run.strain=", 0) != 0 ? s : "run.strain=" + strain);
  }
  return a;
}

// Where spawn() logs a run in `dir`: outside it, since `dir` may be full.
fs::path log_of(const fs::path& dir) { return dir.string() + ".log"; }

// Starts the binary directly (no shell in between, so the signal reaches
// it), in `dir`, output appended to log_of(dir); `fsize` > 0 sets RLIMIT_FSIZE.
pid_t spawn(const fs::path& dir, const std::vector<std::string>& args, rlim_t fsize = 0) {
  std::vector<std::string> all = {SPHEROSHEAR_BINARY};
  all.insert(all.end(), args.begin(), args.end());
  const std::string log = log_of(dir).string();
  const pid_t pid = fork();
  if (pid == 0) {
    if (chdir(dir.c_str()) != 0) _exit(99);
    if (!freopen(log.c_str(), "a", stdout) || !freopen(log.c_str(), "a", stderr)) _exit(98);
    if (fsize > 0) {
      rlimit lim{fsize, fsize};
      if (setrlimit(RLIMIT_FSIZE, &lim) != 0) _exit(97);
    }
    std::vector<char*> argv;
    for (std::string& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(96);
  }
  return pid;
}

int wait_code(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return WIFSIGNALED(status) ? 128 + WTERMSIG(status) : -1;
}

// Everything a finished run leaves that must not depend on interruptions
// (run.json records wall times and the command line, so it is not here).
std::vector<std::pair<std::string, std::string>> results(const fs::path& run) {
  std::vector<std::pair<std::string, std::string>> r;
  for (const char* f : {"timeseries.csv", "trajectory.gsd", "summary.json", "scene.toml"})
    r.emplace_back(f, slurp(run / f));
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(run / "analysis")) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const fs::path& f : files) r.emplace_back("analysis/" + f.filename().string(), slurp(f));
  return r;
}

void expect_same(const fs::path& want, const fs::path& got) {
  const auto a = results(want), b = results(got);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].first, b[i].first);
    EXPECT_FALSE(a[i].second.empty()) << a[i].first;
    EXPECT_TRUE(a[i].second == b[i].second) << a[i].first << " differs from the uninterrupted run";
  }
}

class Reliability : public ::testing::Test {
 protected:
  // One uninterrupted reference run shared by the tests of this program.
  static void SetUpTestSuite() {
    ref_ = fresh_dir("rel_ref");
    const auto t0 = std::chrono::steady_clock::now();
    const int code = wait_code(spawn(ref_, run_args("out", false)));
    ref_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_EQ(code, 0) << slurp(log_of(ref_));
  }
  static void TearDownTestSuite() { fs::remove_all(ref_); }
  // Test directories go when the test passed; a failure leaves them to look at.
  void TearDown() override {
    if (!HasFailure())
      for (const fs::path& p : cleanup_) {
        fs::remove_all(p);
        fs::remove(log_of(p));
      }
  }
  fs::path dir(const std::string& name) { return cleanup_.emplace_back(fresh_dir(name)); }
  static fs::path ref_;
  static double ref_seconds_;
  std::vector<fs::path> cleanup_;
};
fs::path Reliability::ref_;
double Reliability::ref_seconds_ = 0;

TEST_F(Reliability, RandomKillsThenResumeMatchAnUninterruptedRun) {
  ASSERT_GT(ref_seconds_, 0);
  unsigned seed = 20261213;
  if (const char* s = std::getenv("SPHEROSHEAR_KILL_SEED")) seed = static_cast<unsigned>(std::stoul(s));
  std::printf("kill seed %u (SPHEROSHEAR_KILL_SEED replays it); reference run %.2f s\n", seed, ref_seconds_);
  std::mt19937 rng(seed);
  std::fflush(stdout);  // or the children inherit and repeat the buffered line

  const fs::path d = dir("rel_kill");
  const fs::path out = d / "out";
  int kills = 0;
  // Moments from the very start (before the first checkpoint, inside the
  // truncation of a resume) to a fifth of a run, so that it takes many kills
  // to get to the end, each costing the work since the last checkpoint. A
  // reference timed on a busy machine can make the moments too late for
  // the runs that follow: a run that ends after fewer than 5 kills is done
  // again from scratch with moments half as late, up to four times.
  double scale = 0.2;
  for (int attempt = 0; attempt < 4 && kills < 5; ++attempt, scale /= 2) {
    if (attempt > 0) {
      std::printf("only %d kills before the run ended: again with moments up to %.3f s\n", kills,
                  scale * ref_seconds_);
      std::fflush(stdout);
      fs::remove_all(out);
      kills = 0;
    }
    std::uniform_real_distribution<double> delay(0.0, scale * ref_seconds_);
    for (int k = 0; k < 40; ++k) {
      const bool started = fs::exists(out / "checkpoint.bin") || fs::exists(out / "checkpoint.prev.bin");
      // Killed before its first checkpoint, a run has nothing to resume: start over.
      const pid_t pid =
          spawn(d, started ? std::vector<std::string>{"resume", "out", "--quiet"} : run_args("out", true));
      std::this_thread::sleep_for(std::chrono::duration<double>(delay(rng)));
      kill(pid, SIGKILL);
      const int code = wait_code(pid);
      if (code == 128 + SIGKILL) {
        ++kills;
      } else {
        ASSERT_EQ(code, 0) << "cycle " << k << ": " << slurp(log_of(d));
        break;  // the run got to its end between two kills
      }
      // Whatever moment the kill hit, the newest usable checkpoint is valid.
      if (fs::exists(out / "checkpoint.bin") || fs::exists(out / "checkpoint.prev.bin")) {
        EXPECT_NO_THROW(spheroshear::read_checkpoint_or_previous((out / "checkpoint.bin").string())) << "cycle " << k;
      }
    }
  }
  EXPECT_GE(kills, 5);
  const int code = wait_code(spawn(d, {"resume", "out", "--quiet"}));
  ASSERT_EQ(code, 0) << slurp(log_of(d));
  expect_same(ref_ / "out", out);
}

TEST_F(Reliability, CorruptNewestCheckpointResumesFromThePreviousOne) {
  const fs::path d = dir("rel_corrupt");
  const fs::path out = d / "out";
  const pid_t pid = spawn(d, run_args("out", false));
  // Wait for a few checkpoints, then kill.
  for (int k = 0; k < 3000 && !fs::exists(out / "checkpoint.prev.bin"); ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::this_thread::sleep_for(std::chrono::duration<double>(0.2 * ref_seconds_));
  kill(pid, SIGKILL);
  const int killed = wait_code(pid);
  if (killed == 0) {
    GTEST_SKIP() << "the run finished before it could be killed";
  }
  ASSERT_TRUE(fs::exists(out / "checkpoint.prev.bin"));
  std::string ck = slurp(out / "checkpoint.bin");
  ck[ck.size() / 3] ^= 0x10;
  // A kill between a checkpoint write's two renames leaves both names on one
  // file (the previous one is kept as a hard link, and the new one had not yet
  // replaced the newest name): both are the intact last checkpoint. Replace
  // the newest name by a new file, so that only it is corrupt; rewriting it in
  // place would have corrupted both (seen once in ctest -j2).
  fs::remove(out / "checkpoint.bin");
  write_file(out / "checkpoint.bin", ck);
  const Result r = run_cli("resume out --quiet", d);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("checksum mismatch"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("resuming from"), std::string::npos) << r.output;
  expect_same(ref_ / "out", out);
}

TEST_F(Reliability, SigtermWritesACheckpointAndExits130) {
  const fs::path d = dir("rel_term");
  const fs::path out = d / "out";
  const pid_t pid = spawn(d, run_args("out", false));
  for (int k = 0; k < 3000 && !fs::exists(out / "checkpoint.prev.bin"); ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  kill(pid, SIGTERM);
  const int code = wait_code(pid);
  if (code == 0) {
    GTEST_SKIP() << "the run finished before the signal";
  }
  ASSERT_EQ(code, 130) << slurp(log_of(d));
  EXPECT_NE(slurp(log_of(d)).find("spheroshear resume out"), std::string::npos) << slurp(log_of(d));
  // The checkpoint is at the step the signal arrived at, not a scheduled one.
  const auto cp = spheroshear::read_checkpoint((out / "checkpoint.bin").string());
  EXPECT_GT(cp.step, 0);
  EXPECT_EQ(read_json(out / "run.json")["status"], "interrupted");
  ASSERT_EQ(wait_code(spawn(d, {"resume", "out", "--quiet", "--fixed-threads", "2"})), 0) << slurp(log_of(d));
  expect_same(ref_ / "out", out);
}

// A finished run extended with `resume --strain` ends as a run asked for the
// larger strain from the start: time series, trajectory, summary, online
// analysis, scene.toml and the final checkpoint, byte for byte. The first
// total (0.537) is on neither the sample nor the checkpoint grid, so a
// resume that wrote the short run's last state as a sample, or restarted
// the schedule at the old end, would differ.
TEST_F(Reliability, ResumeWithRaisedStrainEqualsTheLongerRun) {
  const fs::path d = dir("rel_extend");
  const fs::path out = d / "out";
  ASSERT_EQ(wait_code(spawn(d, run_args("out", false, "0.537"))), 0) << slurp(log_of(d));
  EXPECT_NE(slurp(out / "scene.toml").find("strain = 0.537"), std::string::npos);
  // Asking for less than the run has done is bad input and changes nothing.
  const std::string series = slurp(out / "timeseries.csv");
  Result r = run_cli("resume out --quiet --strain 0.3", d);
  EXPECT_EQ(r.code, spheroshear::kExitBadInput) << r.output;
  EXPECT_NE(r.output.find("--strain 0.3: the run has already reached strain 0.53"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(out / "timeseries.csv"), series);
  r = run_cli("resume out --quiet --strain 0.1", d);  // also below run.discard_strain = 0.2
  EXPECT_EQ(r.code, spheroshear::kExitBadInput) << r.output;
  // Raised in two steps, the second after a hard kill that came once the
  // new total was recorded: a plain resume then heads for it.
  r = run_cli("resume out --quiet --strain 0.8", d);
  ASSERT_EQ(r.code, 0) << r.output;
  const pid_t pid = spawn(d, {"resume", "out", "--quiet", "--strain", "1.0"});
  for (int k = 0; k < 20000 && slurp(out / "scene.toml").find("strain = 1.0") == std::string::npos; ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  kill(pid, SIGKILL);
  const int code = wait_code(pid);
  if (code == 128 + SIGKILL) {
    EXPECT_NE(spheroshear::read_checkpoint_or_previous((out / "checkpoint.bin").string())
                  .checkpoint.scene_toml.find("strain = 1.0"),
              std::string::npos);
    ASSERT_EQ(wait_code(spawn(d, {"resume", "out", "--quiet"})), 0) << slurp(log_of(d));
  } else {
    ASSERT_EQ(code, 0) << slurp(log_of(d));
  }
  expect_same(ref_ / "out", out);
  EXPECT_TRUE(slurp(ref_ / "out" / "checkpoint.bin") == slurp(out / "checkpoint.bin"));
  const auto inv = read_json(out / "run.json")["invocations"];
  ASSERT_GE(inv.size(), 3u);
  EXPECT_DOUBLE_EQ(inv[0]["total_strain"].get<double>(), 0.537);
  EXPECT_FALSE(inv[0].contains("total_strain_raised_from"));
  EXPECT_DOUBLE_EQ(inv[1]["total_strain"].get<double>(), 0.8);
  EXPECT_DOUBLE_EQ(inv[1]["total_strain_raised_from"].get<double>(), 0.537);
  EXPECT_DOUBLE_EQ(inv.back()["total_strain"].get<double>(), 1.0);
}

TEST_F(Reliability, ResumeOfAFinishedRunTouchesNothing) {
  const fs::path d = dir("rel_finished");
  const fs::path out = d / "out";
  ASSERT_EQ(wait_code(spawn(d, run_args("out", false, "0.3"))), 0) << slurp(log_of(d));
  std::map<std::string, std::pair<std::string, fs::file_time_type>> before;
  for (const auto& f : fs::directory_iterator(out))
    before[f.path().filename().string()] = {slurp(f.path()), fs::last_write_time(f.path())};
  // What a workflow does when it reruns a job it marked incomplete.
  const Result r = run_cli("resume out --quiet", d);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("nothing to resume"), std::string::npos) << r.output;
  std::size_t files = 0;
  for (const auto& f : fs::directory_iterator(out)) {
    const std::string name = f.path().filename().string();
    ASSERT_TRUE(before.count(name)) << name << " appeared";
    EXPECT_EQ(slurp(f.path()), before[name].first) << name << " was rewritten";
    EXPECT_TRUE(fs::last_write_time(f.path()) == before[name].second) << name << " was touched";
    ++files;
  }
  EXPECT_EQ(files, before.size());
  // A raised total still continues the finished run.
  const Result more = run_cli("resume out --quiet --strain 0.4", d);
  ASSERT_EQ(more.code, 0) << more.output;
  EXPECT_NE(slurp(out / "timeseries.csv"), before["timeseries.csv"].first);
}

// Runs into `dir` with its writes failing partway; expects exit 4 with a
// message naming a file of the run and `reason`, a readable checkpoint, and
// a resume (elsewhere, with space) that finishes with the reference result.
void expect_write_failure_recovers(const fs::path& ref, const fs::path& dir, const fs::path& rescue,
                                   const std::string& reason, rlim_t fsize) {
  const pid_t pid = spawn(dir, run_args("out", false), fsize);
  const int code = wait_code(pid);
  const std::string log = slurp(log_of(dir));
  ASSERT_EQ(code, spheroshear::kExitIo) << log;
  EXPECT_NE(log.find(reason), std::string::npos) << log;
  EXPECT_NE(log.find("out/"), std::string::npos) << log;  // names the file
  EXPECT_NE(log.find("spheroshear resume"), std::string::npos) << log;  // and says what to do
  ASSERT_TRUE(fs::exists(dir / "out" / "checkpoint.bin")) << log;
  EXPECT_NO_THROW(spheroshear::read_checkpoint_or_previous((dir / "out" / "checkpoint.bin").string()));
  fs::remove_all(rescue);
  fs::create_directories(rescue);
  fs::copy(dir / "out", rescue / "out", fs::copy_options::recursive);
  const Result r = run_cli("resume out --quiet", rescue);
  ASSERT_EQ(r.code, 0) << r.output;
  expect_same(ref, rescue / "out");
}

TEST_F(Reliability, FileSizeLimitIsExitFourAndLosesNothing) {
  // The trajectory is the largest file; a limit at a third of it stops the
  // run in the middle of a frame.
  const auto gsd = fs::file_size(ref_ / "out" / "trajectory.gsd");
  const fs::path d = dir("rel_fsize");
  expect_write_failure_recovers(ref_ / "out", d, dir("rel_fsize_rescue"), std::strerror(EFBIG), gsd / 3);
}

TEST_F(Reliability, FullDiskIsExitFourAndLosesNothing) {
  // A real full filesystem: a small tmpfs (needs root, as in CI here).
  std::uintmax_t total = 0;
  for (const auto& e : fs::recursive_directory_iterator(ref_ / "out"))
    if (e.is_regular_file()) total += e.file_size();
  const fs::path mnt = dir("rel_tmpfs");
  const std::string opts = "size=" + std::to_string(total / 2);
  if (mount("tmpfs", mnt.c_str(), "tmpfs", 0, opts.c_str()) != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here (" << std::strerror(errno)
                 << "); FileSizeLimitIsExitFourAndLosesNothing covers the same path";
  struct Unmount {
    fs::path at;
    ~Unmount() { umount(at.c_str()); }
  } unmount{mnt};
  expect_write_failure_recovers(ref_ / "out", mnt, dir("rel_tmpfs_rescue"), std::strerror(ENOSPC), 0);
}

}  // namespace
