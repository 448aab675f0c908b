// The command line as a user meets it: version, validate, bad input with
// the key and line named and exit code 2, I/O failure with exit code 4, and
// a run directory that is never overwritten by accident.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_support.hpp"

using namespace spheroshear::test;
namespace fs = std::filesystem;

namespace {

const char* kSmallScene = R"([system]
n = 32
packing_fraction = 0.5
asphericity = 4.0
seed = 3

[physics]
shear_rate = 0.01

[run]
strain = 0.05
discard_strain = 0.0
checkpoint_every_strain = 0.02

[output]
timeseries_every_strain = 0.01
trajectory_every_strain = 0.025
per_particle = ["force", "angular_velocity"]
)";

}  // namespace

TEST(Cli, VersionAndHelp) {
  const Result v = run_cli("--version");
  EXPECT_EQ(v.code, 0);
  EXPECT_NE(v.output.find("spheroshear"), std::string::npos);
  const Result h = run_cli("run --help");
  EXPECT_EQ(h.code, 0);
  EXPECT_NE(h.output.find("--threads"), std::string::npos);
  EXPECT_EQ(run_cli("frobnicate").code, 2);
  EXPECT_EQ(run_cli("run --threads -3").code, 2);
}

TEST(Cli, ValidatePrintsResolvedSceneAndRejectsBadKeys) {
  const fs::path d = fresh_dir("validate");
  write_file(d / "ok.toml", kSmallScene);
  const Result ok = run_cli("validate ok.toml", d);
  EXPECT_EQ(ok.code, 0) << ok.output;
  EXPECT_NE(ok.output.find("[integrator]"), std::string::npos);  // defaults are written out
  write_file(d / "bad.toml", "[system]\nn = 32\n\n[physics]\nshear_rat = 0.01\n");
  const Result bad = run_cli("validate bad.toml", d);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("bad.toml:5"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("shear_rate"), std::string::npos) << bad.output;  // suggestion
  const Result neg = run_cli("validate ok.toml --set integrator.dt=-0.01", d);
  EXPECT_EQ(neg.code, 2);
  EXPECT_NE(neg.output.find("integrator.dt"), std::string::npos) << neg.output;
}

TEST(Cli, UnreachablePackingIsBadInputNamingTheKey) {
  const fs::path d = fresh_dir("packing");
  write_file(d / "s.toml", kSmallScene);
  const Result r =
      run_cli("validate s.toml --set system.n=128 --set system.packing_fraction=1.15 --set initial.max_attempts=1", d);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("system.packing_fraction"), std::string::npos) << r.output;
}

TEST(Cli, AFatalSignalIsNamedWithTheCallStackAndKeepsItsStatus) {
  // A run that a SIGBUS or SIGSEGV ends says so on stderr (a batch log may
  // be all that is left of it) and still dies of that signal.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "a sanitizer build leaves fatal signals to the sanitizer's own report";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
  GTEST_SKIP() << "a sanitizer build leaves fatal signals to the sanitizer's own report";
#endif
#endif
  const fs::path d = fresh_dir("fault");
  write_file(d / "s.toml", kSmallScene);
  const Result r = run_cli("run s.toml --out out --threads 1 --quiet --set run.strain=1000", d,
                           "ulimit -c 0; exec timeout --preserve-status -s BUS 1");
  EXPECT_EQ(r.code, 128 + SIGBUS) << r.output;
  EXPECT_NE(r.output.find("spheroshear: fatal SIGBUS"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("call stack"), std::string::npos) << r.output;
}

TEST(Cli, AStaleOpenMPRegistrationOfAKilledProcessEndsNoRun) {
  // LLVM's OpenMP runtime registers a process in /dev/shm under its pid; a
  // process killed between creating that file and sizing it leaves it
  // empty, and the next process of that pid died by SIGBUS on start-up. In
  // a new pid namespace the run is pid 1, so its file name is known.
  if (std::system("unshare --pid --fork --mount-proc true > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "no pid namespaces here (needs root, as in CI)";
  const fs::path shm = "/dev/shm/__KMP_REGISTERED_LIB_1_" + std::to_string(getuid());
  if (!fs::is_directory(shm.parent_path())) GTEST_SKIP() << "no /dev/shm";
  const fs::path d = fresh_dir("stale_omp");
  write_file(d / "s.toml", kSmallScene);
  fs::remove(shm);
  write_file(shm, "");  // what the kill left
  const Result r = run_cli("run s.toml --out out --threads 2 --quiet", d, "exec unshare --pid --fork --mount-proc");
  fs::remove(shm);
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(r.output.find("fatal"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(d / "out" / "summary.json"));
}

TEST(Cli, RunWritesTheRunDirectoryAndNeverOverwritesIt) {
  const fs::path d = fresh_dir("run");
  write_file(d / "s.toml", kSmallScene);
  const Result r = run_cli("run s.toml --out out --threads 1 --quiet", d);
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"scene.toml", "timeseries.csv", "summary.json", "run.json", "checkpoint.bin", "trajectory.gsd"})
    EXPECT_TRUE(fs::exists(d / "out" / f)) << f;
  const auto summary = read_json(d / "out" / "summary.json");
  for (const char* k : {"pressure", "S2", "theta2", "omega_over_rate", "Z"})
    EXPECT_TRUE(summary["observables"].contains(k)) << k;
  const auto run = read_json(d / "out" / "run.json");
  EXPECT_EQ(run["threads"], 1);
  EXPECT_GT(run["steps_per_second"].get<double>(), 0);
  EXPECT_EQ(run["end_step"], 250);  // strain 0.05 / (0.01 * 0.02)
  // Header + one row per 0.01 of strain from 0 to 0.05.
  const std::string ts = slurp(d / "out" / "timeseries.csv");
  EXPECT_EQ(std::count(ts.begin(), ts.end(), '\n'), 7);
  // The resolved scene reproduces the run.
  const Result again = run_cli("validate out/scene.toml", d);
  EXPECT_EQ(again.code, 0) << again.output;
  // A second run into the same directory is refused, and the first is intact.
  const Result twice = run_cli("run s.toml --out out --quiet", d);
  EXPECT_EQ(twice.code, 2);
  EXPECT_NE(twice.output.find("resume"), std::string::npos);
  EXPECT_EQ(slurp(d / "out" / "timeseries.csv"), ts);
}

// Without --threads, a run of >= 1024 particles on more than one core tunes
// its thread count by measurement (host/app/tuning.hpp): it switches counts
// between chunks (the first trial runs 1 thread right after a warm-up at 2),
// records what it did in run.json, and writes bitwise the results of a run
// at one fixed count.
TEST(Cli, DefaultThreadsAreTunedAndKeepTheBits) {
  const fs::path d = fresh_dir("tuned");
  write_file(d / "s.toml", R"([system]
n = 1024
packing_fraction = 0.8
asphericity = 0.0
seed = 5

[physics]
shear_rate = 0.01

[run]
strain = 4.0
discard_strain = 1.0
checkpoint_every_strain = 2.0

[output]
timeseries_every_strain = 0.5
)");
  const Result fixed = run_cli("run s.toml --out fixed --threads 1 --quiet", d);
  ASSERT_EQ(fixed.code, 0) << fixed.output;
  const Result tuned = run_cli("run s.toml --out tuned", d);
  ASSERT_EQ(tuned.code, 0) << tuned.output;
  EXPECT_EQ(slurp(d / "tuned" / "timeseries.csv"), slurp(d / "fixed" / "timeseries.csv"));
  EXPECT_EQ(slurp(d / "tuned" / "summary.json"), slurp(d / "fixed" / "summary.json"));
  const auto run = read_json(d / "tuned" / "run.json");
  if (std::thread::hardware_concurrency() < 2) {
    EXPECT_FALSE(run.contains("thread_tuning"));
    GTEST_SKIP() << "one core: nothing to tune";
  }
  EXPECT_NE(tuned.output.find("tuned by measurement"), std::string::npos) << tuned.output;
  ASSERT_TRUE(run.contains("thread_tuning")) << run.dump();
  const auto& t = run["thread_tuning"];
  EXPECT_EQ(t["candidates"][0], 1);
  std::int64_t steps = 0;
  for (const auto& [k, v] : t["steps_by_threads"].items()) steps += v.get<std::int64_t>();
  EXPECT_EQ(steps, run["end_step"].get<std::int64_t>());
  EXPECT_TRUE(t["steps_by_threads"].contains("1")) << t.dump();
  EXPECT_GE(t["steps_by_threads"].size(), 2u) << t.dump();
  const int last = run["threads"];  // the last chunk's count: a trial's when the run ended in one
  EXPECT_TRUE(last == 1 || last == static_cast<int>(std::thread::hardware_concurrency())) << last;
  EXPECT_FALSE(read_json(d / "fixed" / "run.json").contains("thread_tuning"));
}

// --threads N is an upper bound the tuner picks under, and the tuner picks
// again while the run runs: here 2 threads slow down 8x at step 5000 (the
// test hook SPHEROSHEAR_INJECT_SLOWDOWN, with timings that replace the
// measured ones, so no load of the machine changes what the tuner sees). The
// run trials at once, not after the 30 s period, moves to 1 thread and says
// so in run.json; its outputs are the bytes of a run at a fixed count.
TEST(Cli, ASlowdownUnderThreadsNRetunesAndKeepsTheBits) {
  const fs::path d = fresh_dir("slowdown");
  write_file(d / "s.toml", R"([system]
n = 1024
packing_fraction = 0.8
asphericity = 0.0
seed = 5

[physics]
shear_rate = 0.01

[integrator]
method = "euler"

[run]
strain = 1.6
discard_strain = 0.4
checkpoint_every_strain = 0.8

[output]
timeseries_every_strain = 0.1
)");  // 8000 steps
  const std::string inject =
      "SPHEROSHEAR_INJECT_SLOWDOWN='threads=1,us_per_step=2000;threads=2,until_step=5000,us_per_step=1000;"
      "threads=2,after_step=5000,us_per_step=8000'";
  const Result tuned = run_cli("run s.toml --out tuned --threads 2", d, inject);
  ASSERT_EQ(tuned.code, 0) << tuned.output;
  EXPECT_NE(tuned.output.find("tuned by measurement (at most 2)"), std::string::npos) << tuned.output;
  const Result fixed = run_cli("run s.toml --out fixed --fixed-threads 2 --quiet", d, inject);
  ASSERT_EQ(fixed.code, 0) << fixed.output;
  // Every output but run.json is the same, byte for byte.
  int files = 0;
  for (const auto& f : fs::directory_iterator(d / "fixed")) {
    if (f.path().filename() == "run.json") continue;
    EXPECT_EQ(slurp(d / "tuned" / f.path().filename()), slurp(f.path())) << f.path().filename();
    ++files;
  }
  EXPECT_GE(files, 4);  // scene, timeseries, summary, checkpoint
  const auto fixed_run = read_json(d / "fixed" / "run.json");
  EXPECT_EQ(fixed_run["threads"], 2);
  EXPECT_FALSE(fixed_run.contains("thread_tuning"));

  const auto run = read_json(d / "tuned" / "run.json");
  ASSERT_TRUE(run.contains("thread_tuning")) << run.dump();
  const auto& t = run["thread_tuning"];
  EXPECT_EQ(t["candidates"], nlohmann::json::parse("[1, 2]"));
  std::int64_t steps = 0;
  for (const auto& [k, v] : t["steps_by_threads"].items()) {
    EXPECT_TRUE(k == "1" || k == "2") << k;
    steps += v.get<std::int64_t>();
  }
  EXPECT_EQ(steps, 8000);
  const auto& retunes = t["retunes"];
  ASSERT_EQ(retunes.size(), 2u) << t.dump(1);
  EXPECT_EQ(retunes[0]["reason"], "start");
  EXPECT_EQ(retunes[0]["step"], 20);  // after the warm-up
  EXPECT_EQ(retunes[0]["chosen"], 2);
  const auto& s = retunes[1];
  EXPECT_EQ(s["reason"], "slowdown") << s.dump();
  EXPECT_GT(s["step"].get<std::int64_t>(), 5000);
  EXPECT_LE(s["step"].get<std::int64_t>(), 5000 + 2 * 100);  // two windows: at most 100 steps each
  EXPECT_EQ(s["threads_before"], 2);
  EXPECT_DOUBLE_EQ(s["reference_us_per_step"].get<double>(), 1000.0);
  ASSERT_EQ(s["slow_us_per_step"].size(), 2u);
  // Both over twice the reference; the first may hold steps from before 5000.
  for (const auto& us : s["slow_us_per_step"]) EXPECT_GT(us.get<double>(), 2000.0);
  EXPECT_NEAR(s["slow_us_per_step"][1].get<double>(), 8000.0, 1e-6);
  EXPECT_NEAR(s["trial_us_per_step"]["1"].get<double>(), 2000.0, 1e-6);
  EXPECT_NEAR(s["trial_us_per_step"]["2"].get<double>(), 8000.0, 1e-6);
  EXPECT_EQ(s["chosen"], 1);
  EXPECT_GT(s["decided_step"].get<std::int64_t>(), s["step"].get<std::int64_t>());
  EXPECT_EQ(t["chosen"], 1);
  EXPECT_EQ(t["trial_phases"], 2);
  EXPECT_EQ(run["threads"], 1);  // the last chunk's count
}

// --threads 1 is one thread, never tuned; --fixed-threads and --threads
// exclude each other; a bad hook is bad input, naming the variable.
TEST(Cli, ThreadsOneAndFixedThreadsAreNotTuned) {
  const fs::path d = fresh_dir("fixed_threads");
  write_file(d / "s.toml", kSmallScene);
  const Result one = run_cli("run s.toml --out one --threads 1 --quiet", d);
  ASSERT_EQ(one.code, 0) << one.output;
  EXPECT_FALSE(read_json(d / "one" / "run.json").contains("thread_tuning"));
  const Result two = run_cli("run s.toml --out two --threads 2 --quiet", d);
  ASSERT_EQ(two.code, 0) << two.output;
  EXPECT_TRUE(read_json(d / "two" / "run.json").contains("thread_tuning"));
  EXPECT_EQ(slurp(d / "two" / "timeseries.csv"), slurp(d / "one" / "timeseries.csv"));
  const Result both = run_cli("run s.toml --out both --threads 2 --fixed-threads 2 --quiet", d);
  EXPECT_EQ(both.code, 2) << both.output;
  EXPECT_NE(both.output.find("--fixed-threads"), std::string::npos) << both.output;
  const Result bad = run_cli("run s.toml --out bad --threads 2 --quiet", d, "SPHEROSHEAR_INJECT_SLOWDOWN=threads=2");
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_NE(bad.output.find("SPHEROSHEAR_INJECT_SLOWDOWN"), std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(d / "bad" / "timeseries.csv"));
  const Result resume = run_cli("resume two --fixed-threads 1 --quiet --strain 0.07", d);
  ASSERT_EQ(resume.code, 0) << resume.output;
  const auto r = read_json(d / "two" / "run.json");
  EXPECT_EQ(r["threads"], 1);
  EXPECT_FALSE(r.contains("thread_tuning"));
}

TEST(Cli, IoFailureAndCorruptCheckpoint) {
  const fs::path d = fresh_dir("io");
  write_file(d / "s.toml", kSmallScene);
  write_file(d / "blocker", "not a directory");
  const Result r = run_cli("run s.toml --out blocker/sub --quiet", d);
  EXPECT_EQ(r.code, 4) << r.output;
  ASSERT_EQ(run_cli("run s.toml --out out --quiet", d).code, 0);
  const std::string summary = slurp(d / "out" / "summary.json");
  // A corrupt newest checkpoint: set aside, the previous one resumed, and the
  // run recomputed from there to the same result.
  std::string ck = slurp(d / "out" / "checkpoint.bin");
  ck[ck.size() / 2] ^= 0x5a;
  write_file(d / "out" / "checkpoint.bin", ck);
  const Result fell_back = run_cli("resume out", d);
  EXPECT_EQ(fell_back.code, 0) << fell_back.output;
  EXPECT_NE(fell_back.output.find("checksum mismatch"), std::string::npos) << fell_back.output;
  EXPECT_NE(fell_back.output.find("checkpoint.prev.bin"), std::string::npos) << fell_back.output;
  EXPECT_EQ(slurp(d / "out" / "summary.json"), summary);
  int aside = 0;
  for (const auto& f : fs::directory_iterator(d / "out"))
    aside += f.path().filename().string().rfind("checkpoint.corrupt.", 0) == 0;
  EXPECT_EQ(aside, 1);
  // Both unusable: bad input, naming both files.
  for (const char* name : {"checkpoint.bin", "checkpoint.prev.bin"}) {
    std::string c = slurp(d / "out" / name);
    c[c.size() / 2] ^= 0x5a;
    write_file(d / "out" / name, c);
  }
  const Result bad = run_cli("resume out", d);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("checkpoint.bin"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("checkpoint.prev.bin"), std::string::npos) << bad.output;
}

TEST(Cli, TrajectoryIsReadByPythonGsdWithExtras) {
  const fs::path d = fresh_dir("gsdrun");
  write_file(d / "s.toml", kSmallScene);
  ASSERT_EQ(run_cli("run s.toml --out out --quiet", d).code, 0);
  // strain 0.05 with a frame every 0.025: frames at 0, 0.025, 0.05.
  const std::string py =
      "import sys, gsd.hoomd\n"
      "t = gsd.hoomd.open(sys.argv[1], 'rb')\n"
      "assert len(t) == 3, len(t)\n"
      "f = t[2]\n"
      "assert f.particles.N == 32\n"
      "assert list(f.particles.types) == ['small', 'big'], f.particles.types\n"
      "assert f.log['particles/force'].shape == (32, 2)\n"
      "assert f.log['particles/angular_velocity'].shape == (32,)\n"
      "assert abs(f.configuration.box[3] - 0.05) < 1e-6, f.configuration.box\n"
      "assert f.configuration.step == 250\n"
      "print('ok')\n";
  write_file(d / "check.py", py);
  const Result r = run_cli("--version >/dev/null && /usr/bin/python3 check.py out/trajectory.gsd", d);
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("ok"), std::string::npos) << r.output;
}

TEST(Cli, InitialConfigurationFromFile) {
  const fs::path d = fresh_dir("fromfile");
  write_file(d / "s.toml", kSmallScene);
  ASSERT_EQ(run_cli("run s.toml --out first --quiet", d).code, 0);
  for (const char* file : {"first/trajectory.gsd", "first/checkpoint.bin"}) {
    const Result r = run_cli(std::string("run s.toml --out second --force --quiet --set initial.kind=file --set initial.file=") +
                                 file,
                             d);
    EXPECT_EQ(r.code, 0) << file << ": " << r.output;
  }
  // A file with another number of particles is refused, naming the key.
  const Result bad =
      run_cli("run s.toml --out third --quiet --set system.n=34 --set initial.kind=file --set initial.file=first/checkpoint.bin", d);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("system.n"), std::string::npos) << bad.output;
}

TEST(Cli, BadFlagsAreBadInputNamingTheFlag) {
  const fs::path d = fresh_dir("flags");
  const std::pair<const char*, const char*> cases[] = {
      {"run --threads -5 --out o", "--threads"},
      {"run --threads many --out o", "--threads"},
      {"run --backend cuda --out o", "--backend"},
      {"run --frobnicate --out o", "--frobnicate"},
      {"resume no_such_dir", "no_such_dir"},
      {"run --set system.n=abc --out o", "system.n"},
      {"run --set system --out o", "section.key=value"},
  };
  for (const auto& [args, named] : cases) {
    const Result r = run_cli(args, d);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.output;
    EXPECT_NE(r.output.find(named), std::string::npos) << args << "\n" << r.output;
  }
  EXPECT_FALSE(fs::exists(d / "o"));  // nothing started
}

// `summarize`: the run's own summary.json is its default output; `auto`
// discards what the steady-state test finds to be transient.
TEST(Cli, SummarizeFromAnotherDiscardedStrain) {
  const fs::path d = fresh_dir("cli_summarize");
  write_file(d / "s.toml", kSmallScene);
  Result r = run_cli("run s.toml --out run --quiet --set run.strain=0.2", d);
  ASSERT_EQ(r.code, 0) << r.output;
  r = run_cli("summarize run --out again.json", d);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(slurp(d / "again.json"), slurp(d / "run" / "summary.json"));
  const auto s = read_json(d / "run" / "summary.json");
  for (const char* name : {"pressure", "Z", "S2", "theta2", "S2_instantaneous"}) {
    ASSERT_TRUE(s["observables"].contains(name)) << name;
    EXPECT_TRUE(s["observables"][name]["plateau"].is_boolean()) << name;
    EXPECT_EQ(s["observables"][name]["halves"].size(), 2u) << name;
  }
  EXPECT_TRUE(s["steady_state"]["observables"].contains("nematic_sin2"));

  // A transient of known length in the pressure: 1 + 5 exp(-strain / 2) on
  // white noise of 0.01, 4000 samples to strain 40; its remaining bias is
  // below the noise of the mean (0.01 / sqrt(n)) only from strain ~ 17.
  const fs::path syn = d / "syn";
  fs::create_directories(syn);
  fs::copy_file(d / "run" / "scene.toml", syn / "scene.toml");
  std::string csv = slurp(d / "run" / "timeseries.csv");
  csv = csv.substr(0, csv.find('\n') + 1);
  // The rows follow the run's header by name (columns not set here are 0),
  // so a new column does not tear them.
  std::vector<std::string> header;
  {
    std::stringstream hs(csv.substr(0, csv.size() - 1));
    std::string c;
    while (std::getline(hs, c, ',')) header.push_back(c);
  }
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0, 0.01);
  for (int i = 0; i < 4000; ++i) {
    const double strain = 0.01 * i;
    const double p = 1 + 5 * std::exp(-strain / 2) + g(rng);
    const std::map<std::string, double> v = {
        {"step", i * 5},      {"strain", strain},          {"time", strain * 100}, {"pressure", p},
        {"S2", 0.5},          {"theta2", 0.1},             {"omega_over_rate", -0.4}, {"Z", 3 + g(rng)},
        {"Z_bs_over_Z", 0.5}, {"nematic_cos2", 0.49},      {"nematic_sin2", 0.05}};
    std::string row;
    for (const std::string& name : header) {
      char cell[64];
      const auto it = v.find(name);
      std::snprintf(cell, sizeof cell, "%.17g", it == v.end() ? 0.0 : it->second);
      if (!row.empty()) row += ',';
      row += cell;
    }
    csv += row + "\n";
  }
  write_file(syn / "timeseries.csv", csv);
  r = run_cli("summarize syn --discard-strain auto --out auto.json", d);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto a = read_json(d / "auto.json");
  const double cut = a["steady_state"]["observables"]["pressure"]["discard_strain"].get<double>();
  EXPECT_GT(cut, 8.0);
  EXPECT_LT(cut, 25.0);
  EXPECT_TRUE(a["steady_state"]["observables"]["pressure"]["settled"].get<bool>());
  EXPECT_EQ(a["discard_strain"].get<double>(), a["steady_state"]["discard_strain"].get<double>());
  EXPECT_EQ(a["discard_from"], "steady_state");
  const double p = a["observables"]["pressure"]["mean"].get<double>();
  EXPECT_NEAR(p, 1.0, 3 * a["observables"]["pressure"]["error"].get<double>() + 5 * std::exp(-cut / 2));
  r = run_cli("summarize syn --discard-strain 30", d);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(nlohmann::json::parse(r.output)["samples"].get<int>(), 1000);

  r = run_cli("summarize syn --discard-strain abc", d);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--discard-strain abc"), std::string::npos) << r.output;
  fs::remove_all(d);
}
