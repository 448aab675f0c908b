// The CPU a build targets, and the start-up check that the running CPU has
// it (docs/operations.md, "Builds for a cluster").
//
// A -march=native build (SPHEROSHEAR_NATIVE=ON) may use any instruction of
// the building machine; on a CPU without one it would die with SIGILL at an
// arbitrary point. Instead, a constructor that runs before every other static
// initialiser of the program (host/app/cpu_target_check.cpp, compiled for
// baseline x86-64) compares the build's features with the CPU's and exits 2
// naming the missing ones.
#pragma once

#include <nlohmann/json.hpp>

namespace spheroshear {

// The instruction-set extensions the build was compiled for (from the
// compiler's feature macros under the project's flags), in
// __builtin_cpu_supports spelling, ending with nullptr. Only static data, so
// reading it runs no code compiled for those extensions.
extern const char* const kBuildCpuFeatures[];
// The -march the build used: "native (znver3)", "x86-64" for a portable build,
// "x86-64-v3" for one with CMAKE_CXX_FLAGS=-march=x86-64-v3.
extern const char kBuildMarch[];

// Writes to missing[0..cap) the entries of the nullptr-terminated list
// `required` for which supported(name) is 0, in list order, and returns how
// many there are (may exceed cap). supported(name) < 0 (a name it cannot
// check) counts as present.
int missing_cpu_features(const char* const* required, int (*supported)(const char* name), const char** missing,
                         int cap);

// 1 when this CPU has the feature, 0 when not, -1 for a name this compiler's
// __builtin_cpu_supports does not know.
int cpu_supports(const char* name);

// {"march": ..., "features": [...]} for run.json.
nlohmann::ordered_json build_target_json();

}  // namespace spheroshear
