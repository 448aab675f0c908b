// Validation of a Scene (host/scene/scene.hpp, docs/scene.md): each key, in
// the declared order (host/scene/schema.cpp), where it applies and its range
// or names as declared, and after some keys the checks that involve several
// keys, written out here (kCrossChecks). Messages name the key and, where
// the file has one, the line.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "host/scene/scene.hpp"
#include "host/scene/scene_detail.hpp"
#include "host/scene/schema.hpp"
#include "host/scene/toml_format.hpp"

namespace spheroshear::scene_detail {
namespace {

bool in_range(const SceneKey& k, double x) {
  if (k.lo && !(k.lo_open ? x > *k.lo : x >= *k.lo)) return false;
  if (k.hi && !(k.hi_open ? x < *k.hi : x <= *k.hi)) return false;
  return true;
}

void check_float(const SceneKey& k, const Where& w, double x) {
  const std::string dotted(k.dotted);
  if (!std::isfinite(x)) w.fail(dotted, "must be finite (got " + toml_float(x) + ")");
  if (!in_range(k, x)) w.fail(dotted, "must be " + float_range_text(k, false) + " (got " + shortest(x) + ")");
}

[[noreturn]] void fail_above_max(const SceneKey& k, const Where& w, const std::string& got) {
  const std::int64_t top = k.max.value_or(std::numeric_limits<std::int64_t>::max());
  const std::string note = k.max_note.empty() ? "" : ", " + std::string(k.max_note);
  w.fail(std::string(k.dotted), "must be <= " + std::to_string(top) + note + " (got " + got + ")");
}

void check_int(const SceneKey& k, const Where& w, std::int64_t v) {
  if (k.min && v < *k.min)
    w.fail(std::string(k.dotted), "must be >= " + std::to_string(*k.min) + " (got " + std::to_string(v) + ")");
  if (k.max && v > *k.max) fail_above_max(k, w, std::to_string(v));
}

void check_names(const SceneKey& k, const Where& w, const std::vector<std::string>& values) {
  const std::string dotted(k.dotted);
  const std::vector<std::string_view> allowed = k.entries->names();
  std::set<std::string> seen;
  for (const std::string& name : values) {
    if (std::find(allowed.begin(), allowed.end(), name) == allowed.end()) {
      w.fail(dotted, "unknown " + std::string(k.entries->noun) + " " + toml_string(name) +
                         suggest_word(name, allowed) + "; " + std::string(k.entries->label) + ": " +
                         choices(allowed));
    }
    if (!seen.insert(name).second) w.fail(dotted, toml_string(name) + " is given more than once");
  }
}

// A key as declared: where it applies, then its value's range or names.
void check_key(const SceneKey& k, const Scene& sc, const Where& w) {
  const std::string dotted(k.dotted);
  if (!is_set(k, sc)) return;
  // Present: an optional key that is set, a key with a default that is given.
  if (k.inapplicable && (is_optional(k) || w.given(dotted)))
    if (const std::optional<std::string> why = k.inapplicable(sc)) w.fail(dotted, *why);
  std::visit(
      Overloaded{[&](SceneField<std::int64_t> f) { check_int(k, w, value_of(f, sc)); },
                 [&](SceneField<std::optional<std::int64_t>> f) { check_int(k, w, *value_of(f, sc)); },
                 [&](SceneField<std::uint64_t> f) {
                   // More than TOML can hold only in a Scene built in code.
                   const std::uint64_t v = value_of(f, sc);
                   if (v > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
                     fail_above_max(k, w, std::to_string(v));
                   check_int(k, w, static_cast<std::int64_t>(v));
                 },
                 [&](SceneField<double> f) { check_float(k, w, value_of(f, sc)); },
                 [&](SceneField<std::optional<double>> f) { check_float(k, w, *value_of(f, sc)); },
                 [&](SceneField<std::optional<std::array<double, 2>>> f) {
                   const auto& b = *value_of(f, sc);
                   const std::string got = std::string("[") + toml_float(b[0]) + ", " + toml_float(b[1]) + "]";
                   if (!std::isfinite(b[0]) || !std::isfinite(b[1]))
                     w.fail(dotted, "entries must be finite (got " + got + ")");
                   if (!in_range(k, b[0]) || !in_range(k, b[1]))
                     w.fail(dotted, "entries must be " + float_range_text(k, false) + " (got " + got + ")");
                 },
                 [&](SceneField<std::vector<std::string>> f) {
                   if (k.entries) check_names(k, w, value_of(f, sc));
                 },
                 [&](const ChoiceField& c) {
                   if (c.get(sc) >= c.names.size()) w.fail(dotted, "invalid value");
                 },
                 [](const auto&) {}},
      k.field);
}

// [initial] keys of the ordered starts (docs/initial.md). What needs the
// arrangement's arithmetic (n against rows and columns, the reachable packing)
// is checked by host/setup/ordered.cpp when the start is built.
void validate_ordered_keys(const Scene& sc, const Where& w) {
  const InitialSpec& ini = sc.initial;
  const SystemSpec& sys = sc.system;
  const std::string kind = toml_string(to_string(ini.kind));
  const bool bi = is_bidisperse_ordered(ini.kind), lat = is_lattice(ini.kind);
  if (!bi && !lat) return;
  // The kind names the line: it is what makes these keys matter.
  const std::string at = w.given("initial.kind") ? "initial.kind" : "system.dispersity";
  if (!(sys.asphericity > 0)) {
    w.fail_at(w.given("system.asphericity") ? "system.asphericity" : at, "system.asphericity",
              "must be > 0 for initial.kind = " + kind +
                  " (rods aligned with the flow; got " + shortest(sys.asphericity) + ")");
  }
  if (sys.box) {
    w.fail_at("system.box", "system.box",
              "cannot be used with initial.kind = " + kind +
                  ": the box follows from the arrangement expanded to system.packing_fraction; "
                  "give system.packing_fraction instead");
  }
  if (bi) {
    if (sys.dispersity != Dispersity::Bidisperse) {
      w.fail_at(w.given("system.dispersity") ? "system.dispersity" : at, "system.dispersity",
                "must be \"bidisperse\" for initial.kind = " + kind);
    }
    // Stacks of five big and seven small rods have equal heights only when
    // 5 R_b = 7 R_s.
    if (std::fabs(sys.size_ratio - 1.4) > 1e-12) {
      w.fail_at(w.given("system.size_ratio") ? "system.size_ratio" : at, "system.size_ratio",
                "must be 1.4 for initial.kind = " + kind +
                    " (stacks of 5 big and 7 small rods have equal heights only for R_b/R_s = "
                    "7/5; got " + shortest(sys.size_ratio) + ")");
    }
    const std::int64_t multiple = ini.kind == InitialKind::PhaseSeparated ? 10 : 5;
    if (ini.columns && *ini.columns % multiple != 0) {
      w.fail("initial.columns",
             "must be a multiple of " + std::to_string(multiple) + " for initial.kind = " + kind +
                 " (big rods per row; the rows of small rods and the mixed rows must fit the "
                 "same width; got " + std::to_string(*ini.columns) + ")");
    }
  } else if (sys.dispersity != Dispersity::Monodisperse) {
    w.fail_at(w.given("system.dispersity") ? "system.dispersity" : at, "system.dispersity",
              "must be \"monodisperse\" for initial.kind = " + kind);
  }
}

void even_n_when_bidisperse(const Scene& sc, const Where& w) {
  const SystemSpec& sys = sc.system;
  if (sys.dispersity == Dispersity::Bidisperse && sys.n % 2 != 0) {
    w.fail("system.n", "must be even for system.dispersity = \"bidisperse\" (equal numbers "
                       "of big and small particles) (got " + std::to_string(sys.n) + ")");
  }
}

void packing_fraction_or_box(const Scene& sc, const Where& w) {
  const SystemSpec& sys = sc.system;
  if (sys.packing_fraction && sys.box) {
    const std::string at = w.given("system.box") ? "system.box" : "system.packing_fraction";
    w.fail_at(at, "system.packing_fraction and system.box",
              "are mutually exclusive: give one of them");
  }
  if (!sys.packing_fraction && !sys.box)
    w.fail("system.packing_fraction", "one of system.packing_fraction or system.box is required");
}

void file_named_when_kind_file(const Scene& sc, const Where& w) {
  const InitialSpec& ini = sc.initial;
  if (ini.kind == InitialKind::File && ini.file.empty()) {
    const std::string at = w.given("initial.file") ? "initial.file" : "initial.kind";
    w.fail_at(at, "initial.file", "must name a file when initial.kind = \"file\"");
  }
}

void adaptive_steps(const Scene& sc, const Where& w) {
  const IntegratorSpec& in = sc.integrator;
  if (in.method != Method::Adaptive) return;
  if (!(in.dt_min <= in.dt_max)) {
    const std::string at = w.given("integrator.dt_min") ? "integrator.dt_min" : "integrator.dt_max";
    w.fail_at(at, at,
              "integrator.dt_min must be <= integrator.dt_max (got dt_min = " + shortest(in.dt_min) +
                  ", dt_max = " + shortest(in.dt_max) + ")");
  }
  if (!(in.dt >= in.dt_min && in.dt <= in.dt_max)) {
    const std::string at = w.given("integrator.dt") || !w.given("integrator.dt_max") ? "integrator.dt"
                                                                                      : "integrator.dt_max";
    w.fail_at(at, "integrator.dt",
              "with integrator.method = \"adaptive\" the first step integrator.dt must lie in "
              "[dt_min, dt_max] = [" + shortest(in.dt_min) + ", " + shortest(in.dt_max) + "] (got " +
                  shortest(in.dt) + ")");
  }
}

void discard_before_end(const Scene& sc, const Where& w) {
  const RunSpec& run = sc.run;
  if (!(run.discard_strain < run.strain)) {
    const std::string at =
        w.given("run.discard_strain") || !w.given("run.strain") ? "run.discard_strain"
                                                                 : "run.strain";
    w.fail_at(at, "run.discard_strain",
              "must be < run.strain (got " + shortest(run.discard_strain) +
                  ", run.strain = " + shortest(run.strain) + ")");
  }
}

// [sample]: the online analysis (host/analysis/analysis.hpp, docs/analysis.md).
void all_observables_alone(const Scene& sc, const Where& w) {
  const std::vector<std::string>& obs = sc.sample.observables;
  if (std::find(obs.begin(), obs.end(), "all") != obs.end() && obs.size() > 1)
    w.fail("sample.observables", "\"all\" must be the only entry");
}

void sample_from_before_end(const Scene& sc, const Where& w) {
  const SampleSpec& smp = sc.sample;
  if (smp.from_strain && !(*smp.from_strain < sc.run.strain)) {
    const std::string at =
        w.given("sample.from_strain") || !w.given("run.strain") ? "sample.from_strain" : "run.strain";
    w.fail_at(at, "sample.from_strain",
              "must be < run.strain (got " + shortest(*smp.from_strain) +
                  ", run.strain = " + shortest(sc.run.strain) + ")");
  }
}

// The checks of several keys, each run right after the declared checks of
// the key it is listed under, so that a scene with several faults reports
// the one that comes first in this order.
struct CrossCheck {
  std::string_view after;  // a declared key
  void (*check)(const Scene&, const Where&);
};
constexpr CrossCheck kCrossChecks[] = {
    {"system.n", even_n_when_bidisperse},
    {"system.n", packing_fraction_or_box},
    {"initial.kind", file_named_when_kind_file},
    {"initial.columns", validate_ordered_keys},
    {"integrator.dt_max", adaptive_steps},
    {"run.discard_strain", discard_before_end},
    {"sample.observables", all_observables_alone},
    {"sample.from_strain", sample_from_before_end},
};

}  // namespace

void validate_scene(const Scene& sc, const Where& w) {
  // A check listed under a key that is not declared would never run.
  static const bool listed = [] {
    for (const CrossCheck& c : kCrossChecks)
      if (!find_scene_key(c.after))
        throw std::logic_error("scene_validate.cpp: a check after " + std::string(c.after) + ", not a key");
    return true;
  }();
  (void)listed;
  for (const SceneKey& k : scene_keys()) {
    check_key(k, sc, w);
    for (const CrossCheck& c : kCrossChecks)
      if (c.after == k.dotted) c.check(sc, w);
  }
}

}  // namespace spheroshear::scene_detail
