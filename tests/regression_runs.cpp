// Regression: small seeded runs whose time series match stored references,
// and restarts that are exact: a run interrupted by SIGINT, or killed with
// SIGKILL, then resumed, writes byte-identical results to an uninterrupted run.
//
// Regenerate the references (after an intended change of the physics) with
//   SPHEROSHEAR_REGENERATE=1 ctest -R Regression
// which rewrites tests/data/regression_*.csv; review the diff before committing.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "cli_support.hpp"

using namespace spheroshear::test;
namespace fs = std::filesystem;

namespace {

std::vector<std::vector<double>> parse_csv(const std::string& text, std::vector<std::string>* header) {
  std::stringstream ss(text);
  std::string line;
  std::getline(ss, line);
  if (header) {
    std::stringstream hs(line);
    std::string c;
    while (std::getline(hs, c, ',')) header->push_back(c);
  }
  std::vector<std::vector<double>> rows;
  while (std::getline(ss, line)) {
    std::stringstream ls(line);
    std::string c;
    std::vector<double> r;
    while (std::getline(ls, c, ',')) r.push_back(c == "nan" ? std::nan("") : std::stod(c));
    rows.push_back(r);
  }
  return rows;
}

struct RegressionCase {
  const char* name;
  const char* sets;
};

class Regression : public ::testing::TestWithParam<RegressionCase> {};

}  // namespace

TEST_P(Regression, TimeSeriesMatchesStoredReference) {
  const RegressionCase c = GetParam();
  const fs::path d = fresh_dir(std::string("regr_") + c.name);
  const Result r = run_cli(std::string("run --out out --fixed-threads 2 --quiet ") + c.sets, d);
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string got = slurp(d / "out" / "timeseries.csv");
  const fs::path ref = fs::path(SPHEROSHEAR_SOURCE_DIR) / "tests" / "data" / (std::string("regression_") + c.name + ".csv");
  if (std::getenv("SPHEROSHEAR_REGENERATE")) {
    write_file(ref, got);
    GTEST_SKIP() << "regenerated " << ref;
  }
  ASSERT_TRUE(fs::exists(ref)) << ref << " missing; regenerate with SPHEROSHEAR_REGENERATE=1";
  std::vector<std::string> hg, hr;
  const auto a = parse_csv(got, &hg), b = parse_csv(slurp(ref), &hr);
  ASSERT_EQ(hg, hr);
  ASSERT_EQ(a.size(), b.size());
  // Same binary and inputs give identical bits; across compilers and CPUs the
  // chaotic dynamics amplify last-bit differences, so compare to 1e-8 relative
  // over this short run (the drift between -O2 and -O3 builds is far below it).
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t k = 0; k < a[i].size(); ++k) {
      // How often the list is rebuilt is policy, not physics: a tighter or
      // looser (but correct) rebuild test must not fail the regression.
      if (hg[k] == "neighbor_rebuilds") continue;
      if (std::isnan(b[i][k])) {
        EXPECT_TRUE(std::isnan(a[i][k])) << hg[k] << " row " << i;
        continue;
      }
      EXPECT_NEAR(a[i][k], b[i][k], 1e-8 * (std::fabs(b[i][k]) + 1e-6)) << hg[k] << " row " << i;
    }
}

INSTANTIATE_TEST_SUITE_P(
    Runs, Regression,
    ::testing::Values(
        RegressionCase{"rods_bidisperse",
                       "--set system.n=128 --set system.packing_fraction=0.85 --set system.seed=11 "
                       "--set physics.shear_rate=0.01 --set run.strain=0.4 --set run.discard_strain=0.1 "
                       "--set output.timeseries_every_strain=0.02 --set output.trajectory_every_strain=0"},
        RegressionCase{"disks_hertz",
                       "--set system.n=128 --set system.asphericity=0 --set system.packing_fraction=0.86 "
                       "--set physics.contact=hertz --set physics.shear_rate=0.01 --set run.strain=0.4 "
                       "--set run.discard_strain=0.1 --set output.timeseries_every_strain=0.02 "
                       "--set output.trajectory_every_strain=0"},
        RegressionCase{"rods_mono_euler",
                       "--set system.n=96 --set system.dispersity=monodisperse --set system.packing_fraction=0.8 "
                       "--set integrator.method=euler --set physics.shear_rate=0.02 --set run.strain=0.4 "
                       "--set run.discard_strain=0.1 --set output.timeseries_every_strain=0.02 "
                       "--set output.trajectory_every_strain=0"}),
    [](const auto& info) { return std::string(info.param.name); });

namespace {

const char* kRestartSets =
    "--set system.n=256 --set system.packing_fraction=0.88 --set physics.shear_rate=0.005 "
    "--set run.strain=1.0 --set run.discard_strain=0.2 --set run.checkpoint_every_strain=0.1 "
    "--set output.timeseries_every_strain=0.01 --set output.trajectory_every_strain=0.05 "
    "--set output.per_particle=[\\\"force\\\"]";

pid_t spawn(const fs::path& dir, const std::string& args) {
  const pid_t pid = fork();
  if (pid == 0) {
    if (chdir(dir.c_str()) != 0) _exit(99);
    const std::string log = (dir / "spawn.log").string();
    execl("/bin/sh", "sh", "-c", (std::string("exec " SPHEROSHEAR_BINARY " ") + args + " > " + log + " 2>&1").c_str(),
          static_cast<char*>(nullptr));
    _exit(98);
  }
  return pid;
}

// Waits until the run has written at least `rows` samples, then signals it.
int interrupt_after(const fs::path& dir, pid_t pid, int sig, std::size_t rows) {
  for (int k = 0; k < 6000; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const std::string ts = slurp(dir / "out" / "timeseries.csv");
    if (static_cast<std::size_t>(std::count(ts.begin(), ts.end(), '\n')) > rows) break;
  }
  kill(pid, sig);
  int status = 0;
  waitpid(pid, &status, 0);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return WIFSIGNALED(status) ? 128 + WTERMSIG(status) : -1;
}

void expect_same_run(const fs::path& a, const fs::path& b) {
  EXPECT_EQ(slurp(a / "timeseries.csv"), slurp(b / "timeseries.csv"));
  EXPECT_EQ(slurp(a / "trajectory.gsd"), slurp(b / "trajectory.gsd"));
  EXPECT_EQ(slurp(a / "summary.json"), slurp(b / "summary.json"));
}

}  // namespace

TEST(Restart, InterruptedAndKilledRunsResumeBitwise) {
  const fs::path full = fresh_dir("restart_full");
  ASSERT_EQ(run_cli(std::string("run --out out --quiet --threads 1 ") + kRestartSets, full).code, 0);

  // SIGINT: the run writes a checkpoint at the current step and exits 130.
  const fs::path intr = fresh_dir("restart_int");
  const int code = interrupt_after(intr, spawn(intr, std::string("run --out out --threads 1 ") + kRestartSets), SIGINT, 30);
  ASSERT_EQ(code, 130) << slurp(intr / "spawn.log");
  const Result r1 = run_cli("resume out --threads 0 --quiet", intr);  // another launcher on purpose
  ASSERT_EQ(r1.code, 0) << r1.output;
  expect_same_run(full / "out", intr / "out");

  // SIGKILL: nothing is flushed by the program; the last scheduled checkpoint
  // is intact and the resumed run recomputes what was lost.
  const fs::path kil = fresh_dir("restart_kill");
  const int kcode = interrupt_after(kil, spawn(kil, std::string("run --out out --threads 1 ") + kRestartSets), SIGKILL, 45);
  ASSERT_EQ(kcode, 128 + SIGKILL);
  const Result r2 = run_cli("resume out --fixed-threads 2 --quiet", kil);
  ASSERT_EQ(r2.code, 0) << r2.output;
  expect_same_run(full / "out", kil / "out");
}

TEST(Restart, AdaptiveRunResumesBitwise) {
  // The adaptive integrator's controller (time, proposal, counters) travels
  // in the checkpoint: an interrupted and resumed run equals the
  // uninterrupted one byte for byte, and every sample sits on its strain.
  const std::string sets = std::string(kRestartSets) +
                           " --set integrator.method=adaptive --set integrator.tolerance=1e-2"
                           " --set run.strain=0.6";
  const fs::path full = fresh_dir("restart_adaptive_full");
  ASSERT_EQ(run_cli("run --out out --quiet --threads 1 " + sets, full).code, 0);
  const fs::path intr = fresh_dir("restart_adaptive_int");
  const int code = interrupt_after(intr, spawn(intr, "run --out out --threads 1 " + sets), SIGINT, 20);
  ASSERT_EQ(code, 130) << slurp(intr / "spawn.log");
  const Result r = run_cli("resume out --fixed-threads 2 --quiet", intr);
  ASSERT_EQ(r.code, 0) << r.output;
  expect_same_run(full / "out", intr / "out");
  // Samples every 0.01 of strain (time 2 at rate 0.005), landed exactly.
  std::vector<std::string> h;
  const auto rows = parse_csv(slurp(full / "out" / "timeseries.csv"), &h);
  ASSERT_EQ(rows.size(), 61u);
  for (std::size_t i = 0; i < rows.size(); ++i) EXPECT_EQ(rows[i][2], static_cast<double>(i * 100) * 0.02) << i;
  const nlohmann::json run = read_json(full / "out" / "run.json");
  EXPECT_EQ(run["method"], "adaptive");
  EXPECT_GT(run["force_evaluations"].get<std::int64_t>(), 0);
}
