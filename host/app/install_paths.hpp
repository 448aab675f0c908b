// Where the programs's Python helpers and sweep workflow are found at run
// time (docs/operations.md, "Installing"): the directory that holds plot.py,
// render.py, accuracy.py and sweep/ (Snakefile, aggregate.py, profiles/).
#pragma once

#include <string>

namespace spheroshear {

// `env` ($SPHEROSHEAR_SCRIPTS) when set and not empty; else, for the binary
// of the build tree (`exe` in `build_dir`), the source tree's `source_scripts`;
// else the installed layout, `installed_rel` relative to the binary's
// directory (bin/../share/spheroshear/scripts), whether or not it exists:
// the callers say what is missing where.
std::string resolve_scripts_dir(const std::string& exe, const char* env, const std::string& build_dir,
                                const std::string& source_scripts, const std::string& installed_rel);

// The running binary, from /proc/self/exe ("" when it cannot be read).
std::string self_exe_path();

}  // namespace spheroshear
