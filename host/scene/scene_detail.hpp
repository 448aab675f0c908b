// Internal to host/scene: what the parser (scene.cpp), the validation
// (scene_validate.cpp) and the resolved writer (scene_write.cpp) share.
#pragma once

#include <cstddef>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "host/base/errors.hpp"
#include "host/scene/scene.hpp"

namespace spheroshear::scene_detail {

// TOML names of initial.kind, in enum order (to_string and parsing).
inline constexpr std::pair<std::string_view, InitialKind> kInitialKinds[] = {
    {"random", InitialKind::Random},
    {"file", InitialKind::File},
    {"bidisperse_stacks", InitialKind::BidisperseStacks},
    {"phase_separated", InitialKind::PhaseSeparated},
    {"single_size_rows", InitialKind::SingleSizeRows},
    {"lattice", InitialKind::Lattice},
    {"lattice_defect", InitialKind::LatticeDefect},
    {"lattice_row_shifts", InitialKind::LatticeRowShifts},
    {"lattice_column_shifts", InitialKind::LatticeColumnShifts},
};

inline bool is_bidisperse_ordered(InitialKind k) {
  return k == InitialKind::BidisperseStacks || k == InitialKind::PhaseSeparated ||
         k == InitialKind::SingleSizeRows;
}
inline bool is_lattice(InitialKind k) {
  return k == InitialKind::Lattice || k == InitialKind::LatticeDefect ||
         k == InitialKind::LatticeRowShifts || k == InitialKind::LatticeColumnShifts;
}

inline constexpr std::string_view kPerParticleNames[] = {"force", "torque", "velocity",
                                                         "angular_velocity"};

// "file:line: ", "file: ", "line N: " or "" for a message prefix.
std::string location(const std::string& origin, std::size_t line);

// Where a key came from, for the message prefix.
struct Where {
  std::string origin;                        // file name (or "<built-in>")
  std::map<std::string, std::size_t> lines;  // dotted key -> line in the file
  std::set<std::string> overridden;          // dotted keys set by --set

  bool given(const std::string& dotted) const {
    return overridden.count(dotted) > 0 || lines.count(dotted) > 0;
  }

  // "<where>: <named>: " located at `at` (a dotted key).
  std::string prefix(const std::string& at, const std::string& named) const {
    if (overridden.count(at)) {
      if (at == named) return "--set " + at + ": ";
      return "--set " + at + ": " + named + ": ";
    }
    const auto it = lines.find(at);
    return location(origin, it != lines.end() ? it->second : 0) + named + ": ";
  }

  [[noreturn]] void fail(const std::string& dotted, const std::string& msg) const {
    throw InputError(prefix(dotted, dotted) + msg);
  }
  // Names `named` but points at the line of `at`.
  [[noreturn]] void fail_at(const std::string& at, const std::string& named,
                            const std::string& msg) const {
    throw InputError(prefix(at, named) + msg);
  }
};

// " (did you mean "NAME"?)" for the name closest to `word`, or "".
std::string suggest_word(std::string_view word, const std::vector<std::string_view>& names);
// "a", "b" or "c" (TOML strings), for messages.
std::string choices(const std::vector<std::string_view>& names);

// Ranges and consistency (validate() and the last step of parse_scene()).
void validate_scene(const Scene& sc, const Where& w);

}  // namespace spheroshear::scene_detail
