// The build's CPU target and the start-up check (host/app/cpu_target.hpp), and
// where the binary finds its scripts (host/app/install_paths.hpp).
#include "host/app/cpu_target.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <set>
#include <string>

#include "cli_support.hpp"
#include "host/app/install_paths.hpp"

using namespace spheroshear;
using namespace spheroshear::test;
namespace fs = std::filesystem;

namespace {

// A fake CPU: has exactly the features in g_have; "mystery" is unknown.
std::set<std::string> g_have;
int fake_supports(const char* name) {
  if (std::strcmp(name, "mystery") == 0) return -1;
  return g_have.count(name) ? 1 : 0;
}

}  // namespace

TEST(CpuTarget, ReportsExactlyTheMissingFeaturesInOrder) {
  const char* required[] = {"sse4.2", "avx", "avx2", "fma", "bmi2", "avx512f", "mystery", nullptr};
  g_have = {"sse4.2", "avx", "fma"};
  const char* missing[8] = {};
  ASSERT_EQ(missing_cpu_features(required, fake_supports, missing, 8), 3);
  EXPECT_STREQ(missing[0], "avx2");
  EXPECT_STREQ(missing[1], "bmi2");
  EXPECT_STREQ(missing[2], "avx512f");
  // More missing than room: the count is still the whole number.
  g_have = {};
  const char* two[2] = {};
  EXPECT_EQ(missing_cpu_features(required, fake_supports, two, 2), 6);
  EXPECT_STREQ(two[0], "sse4.2");
  EXPECT_STREQ(two[1], "avx");
  g_have = {"sse4.2", "avx", "avx2", "fma", "bmi2", "avx512f"};
  EXPECT_EQ(missing_cpu_features(required, fake_supports, missing, 8), 0);
}

TEST(CpuTarget, EveryBuildFeatureIsCheckableAndPresentHere) {
  // Every name the build lists must be one cpu_supports() can check, or the
  // start-up check would pass it unseen; and the tests run where the build
  // was made, so all are present.
  int n = 0;
  for (const char* const* f = kBuildCpuFeatures; *f; ++f, ++n) {
    EXPECT_EQ(cpu_supports(*f), 1) << *f;
  }
  const nlohmann::ordered_json j = build_target_json();
  EXPECT_EQ(j["features"].size(), static_cast<std::size_t>(n));
  EXPECT_EQ(j["march"].get<std::string>(), kBuildMarch);
  EXPECT_NE(std::string(kBuildMarch), "unknown");
#if defined(__AVX2__) && !defined(__clang__)
  EXPECT_NE(j["features"].dump().find("\"avx2\""), std::string::npos);
#endif
  EXPECT_EQ(cpu_supports("no-such-feature"), -1);
}

TEST(CpuTarget, BinaryRefusesACpuWithoutAFeatureItWasBuiltFor) {
  if (kBuildCpuFeatures[0] == nullptr) GTEST_SKIP() << "a baseline build needs no extension";
  const std::string f = kBuildCpuFeatures[0];
  ASSERT_EQ(run_cli("--version").code, 0);
  // The test hook makes the check see a CPU without f. It runs before the
  // command line is parsed: --version alone would print and exit 0.
  const Result bad = run_cli("--version", ".", "SPHEROSHEAR_CPU_PRETEND_MISSING=nothing," + f);
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_NE(bad.output.find("this CPU lacks"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find(": " + f + "\n"), std::string::npos) << bad.output;
  EXPECT_EQ(bad.output.find("spheroshear 0."), std::string::npos) << "printed its version first: " << bad.output;
  // A feature the build does not use changes nothing.
  EXPECT_EQ(run_cli("--version", ".", "SPHEROSHEAR_CPU_PRETEND_MISSING=no-such-feature").code, 0);
}

TEST(CpuTarget, RunJsonRecordsTheBuildTarget) {
  const fs::path d = fresh_dir("cpu_target_run");
  const Result r = run_cli("run --set system.n=32 --set system.packing_fraction=0.5 --set run.strain=0.05 --set run.discard_strain=0.0 --out out --quiet", d);
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json j = read_json(d / "out" / "run.json");
  const nlohmann::json& t = j["invocations"].back()["build_target"];
  EXPECT_EQ(t["march"].get<std::string>(), kBuildMarch);
  EXPECT_EQ(t["features"], build_target_json()["features"]);
  fs::remove_all(d);
}

TEST(InstallPaths, ScriptsDirectory) {
  const fs::path d = fresh_dir("install_paths");
  fs::create_directories(d / "build");
  fs::create_directories(d / "prefix" / "bin");
  const std::string rel = "../share/spheroshear/scripts";
  // The environment wins, made absolute.
  EXPECT_EQ(resolve_scripts_dir((d / "prefix/bin/spheroshear").string(), (d / "x/../env").c_str(),
                                (d / "build").string(), "/src/scripts", rel),
            (d / "env").string());
  // The build tree's binary: the source tree's scripts/ (an empty variable is unset).
  EXPECT_EQ(resolve_scripts_dir((d / "build/spheroshear").string(), "", (d / "build").string(), "/src/scripts", rel),
            "/src/scripts");
  // Anywhere else: relative to the binary, never the source tree.
  EXPECT_EQ(resolve_scripts_dir((d / "prefix/bin/spheroshear").string(), nullptr, (d / "build").string(),
                                "/src/scripts", rel),
            (d / "prefix/share/spheroshear/scripts").string());
  fs::remove_all(d);
}
