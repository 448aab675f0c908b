// Internal to host/scene: what the declaration of the keys (schema.cpp), the
// parser (scene.cpp), the validation (scene_validate.cpp) and the resolved
// writer (scene_write.cpp) share.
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
#include "host/scene/schema.hpp"

namespace spheroshear::scene_detail {

inline bool is_bidisperse_ordered(InitialKind k) {
  return k == InitialKind::BidisperseStacks || k == InitialKind::PhaseSeparated ||
         k == InitialKind::SingleSizeRows;
}
inline bool is_lattice(InitialKind k) {
  return k == InitialKind::Lattice || k == InitialKind::LatticeDefect ||
         k == InitialKind::LatticeRowShifts || k == InitialKind::LatticeColumnShifts;
}

// The keys of the ordered starts' dimensions (the others derive them).
inline bool uses_rows(InitialKind k) { return is_lattice(k) || k == InitialKind::BidisperseStacks; }
inline bool uses_columns(InitialKind k) {
  return is_lattice(k) || k == InitialKind::PhaseSeparated || k == InitialKind::SingleSizeRows;
}

// Two keys that exclude each other. A file may not give both; giving one
// (in the file or by --set) drops the other's default, and a --set of one
// replaces the other wherever that came from.
struct ExclusiveKeys {
  std::string_view first, second;  // the first's field is optional (its default is dropped)
  std::string_view advice;         // how to resolve it, after the message
};
inline constexpr ExclusiveKeys kExclusiveKeys[] = {
    {"system.packing_fraction", "system.box", "give either the packing fraction or the box, not both"},
};

// The visits of a key's field: one lambda per type.
template <class... F>
struct Overloaded : F... {
  using F::operator()...;
};
template <class... F>
Overloaded(F...) -> Overloaded<F...>;

// A field of a const Scene, to read.
template <class T>
const T& value_of(SceneField<T> f, const Scene& s) {
  return f(const_cast<Scene&>(s));
}

// A float key's declared range: "> 0", "in (0, 1.2)"; `doc`: with ≥ and ≤
// (docs/scene.md) rather than >= and <= (messages).
std::string float_range_text(const SceneKey& k, bool doc);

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
