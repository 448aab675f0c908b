// The start-up CPU check (host/app/cpu_target.hpp). cmake/Flags.cmake compiles
// this file for baseline x86-64 whatever the build's -march, and the check
// path calls only functions of this file and of the C library: an inline
// function from a header could be merged at link time with a copy compiled
// for the build's target.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <unistd.h>

#include "host/app/cpu_target.hpp"

namespace spheroshear {

int missing_cpu_features(const char* const* required, int (*supported)(const char*), const char** missing,
                         int cap) {
  int n = 0;
  for (const char* const* f = required; *f; ++f) {
    if (supported(*f) != 0) continue;
    if (n < cap) missing[n] = *f;
    ++n;
  }
  return n;
}

int cpu_supports(const char* name) {
#if defined(__x86_64__) || defined(__i386__)
#define SPHEROSHEAR_CPU_FEATURE(s) \
  if (std::strcmp(name, s) == 0) return __builtin_cpu_supports(s) ? 1 : 0;
  SPHEROSHEAR_CPU_FEATURE("sse3")
  SPHEROSHEAR_CPU_FEATURE("ssse3")
  SPHEROSHEAR_CPU_FEATURE("sse4.1")
  SPHEROSHEAR_CPU_FEATURE("sse4.2")
  SPHEROSHEAR_CPU_FEATURE("sse4a")
  SPHEROSHEAR_CPU_FEATURE("popcnt")
  SPHEROSHEAR_CPU_FEATURE("aes")
  SPHEROSHEAR_CPU_FEATURE("pclmul")
  SPHEROSHEAR_CPU_FEATURE("avx")
  SPHEROSHEAR_CPU_FEATURE("avx2")
  SPHEROSHEAR_CPU_FEATURE("fma")
  SPHEROSHEAR_CPU_FEATURE("fma4")
  SPHEROSHEAR_CPU_FEATURE("xop")
  SPHEROSHEAR_CPU_FEATURE("bmi")
  SPHEROSHEAR_CPU_FEATURE("bmi2")
  SPHEROSHEAR_CPU_FEATURE("gfni")
  SPHEROSHEAR_CPU_FEATURE("vpclmulqdq")
  SPHEROSHEAR_CPU_FEATURE("avx512f")
  SPHEROSHEAR_CPU_FEATURE("avx512vl")
  SPHEROSHEAR_CPU_FEATURE("avx512bw")
  SPHEROSHEAR_CPU_FEATURE("avx512dq")
  SPHEROSHEAR_CPU_FEATURE("avx512cd")
  SPHEROSHEAR_CPU_FEATURE("avx512vbmi")
  SPHEROSHEAR_CPU_FEATURE("avx512vbmi2")
  SPHEROSHEAR_CPU_FEATURE("avx512ifma")
  SPHEROSHEAR_CPU_FEATURE("avx512vnni")
  SPHEROSHEAR_CPU_FEATURE("avx512bitalg")
  SPHEROSHEAR_CPU_FEATURE("avx512vpopcntdq")
  SPHEROSHEAR_CPU_FEATURE("avx512bf16")
  SPHEROSHEAR_CPU_FEATURE("avx512vp2intersect")
#ifndef __clang__
  SPHEROSHEAR_CPU_FEATURE("f16c")
  SPHEROSHEAR_CPU_FEATURE("lzcnt")
  SPHEROSHEAR_CPU_FEATURE("movbe")
  SPHEROSHEAR_CPU_FEATURE("adx")
  SPHEROSHEAR_CPU_FEATURE("sha")
  SPHEROSHEAR_CPU_FEATURE("avxvnni")
  SPHEROSHEAR_CPU_FEATURE("avx512fp16")
#endif
#undef SPHEROSHEAR_CPU_FEATURE
#else
  (void)name;
#endif
  return -1;
}

nlohmann::ordered_json build_target_json() {
  nlohmann::ordered_json features = nlohmann::ordered_json::array();
  for (const char* const* f = kBuildCpuFeatures; *f; ++f) features.push_back(*f);
  nlohmann::ordered_json j;
  j["march"] = std::string(kBuildMarch);
  j["features"] = features;
  return j;
}

namespace {

// SPHEROSHEAR_CPU_PRETEND_MISSING=avx2,fma (a test hook): these features
// count as absent, so that the refusal can be tested on any machine.
const char* g_pretend_missing = nullptr;

int listed(const char* list, const char* name) {
  const std::size_t len = std::strlen(name);
  for (const char* p = list; *p;) {
    const char* end = std::strchr(p, ',');
    const std::size_t n = end ? static_cast<std::size_t>(end - p) : std::strlen(p);
    if (n == len && std::strncmp(p, name, n) == 0) return 1;
    if (!end) break;
    p = end + 1;
  }
  return 0;
}

int supported_here(const char* name) {
  if (g_pretend_missing && listed(g_pretend_missing, name)) return 0;
  return cpu_supports(name);
}

// Priority 101, the first that user code may take: before every static
// initialiser of the program at the default priority, so before anything
// compiled for the build's target runs.
__attribute__((constructor(101))) void check_cpu_target() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_cpu_init();
#endif
  g_pretend_missing = std::getenv("SPHEROSHEAR_CPU_PRETEND_MISSING");
  const char* missing[64];
  const int n = missing_cpu_features(kBuildCpuFeatures, supported_here, missing, 64);
  if (n == 0) return;
  std::fprintf(stderr, "spheroshear: error: this CPU lacks %s the binary was built for (-march=%s):", 
               n == 1 ? "an instruction-set extension" : "instruction-set extensions", kBuildMarch);
  for (int i = 0; i < n && i < 64; ++i) std::fprintf(stderr, "%s %s", i ? "," : "", missing[i]);
  std::fprintf(stderr,
               "\n  rebuild on a machine like this one, or portably with cmake -DSPHEROSHEAR_NATIVE=OFF "
               "(docs/operations.md, \"Builds for a cluster\")\n");
  _exit(2);
}

}  // namespace

}  // namespace spheroshear
