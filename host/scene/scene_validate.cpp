// Validation of a Scene: ranges and consistency (host/scene/scene.hpp,
// docs/scene.md). Messages name the key and, where the file has one, the line.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "host/scene/observables.hpp"
#include "host/scene/scene.hpp"
#include "host/scene/scene_detail.hpp"
#include "host/scene/toml_format.hpp"

namespace spheroshear::scene_detail {
namespace {

// Number checks that name the key (and its line) of a failing value.
struct Checks {
  const Where& w;
  void finite(const std::string& dotted, double x) const {
    if (!std::isfinite(x)) w.fail(dotted, "must be finite (got " + toml_float(x) + ")");
  }
  void greater(const std::string& dotted, double x, double lo) const {
    finite(dotted, x);
    if (!(x > lo))
      w.fail(dotted, "must be > " + shortest(lo) + " (got " + shortest(x) + ")");
  }
  void at_least(const std::string& dotted, double x, double lo) const {
    finite(dotted, x);
    if (!(x >= lo))
      w.fail(dotted, "must be >= " + shortest(lo) + " (got " + shortest(x) + ")");
  }
};

// [initial] keys of the ordered starts (docs/initial.md). What needs the
// arrangement's arithmetic (n against rows and columns, the reachable packing)
// is checked by host/setup/ordered.cpp when the start is built.
void validate_ordered_keys(const Scene& sc, const Where& w) {
  const InitialSpec& ini = sc.initial;
  const SystemSpec& sys = sc.system;
  const std::string kind = toml_string(to_string(ini.kind));
  const bool bi = is_bidisperse_ordered(ini.kind), lat = is_lattice(ini.kind);
  const bool uses_rows = lat || ini.kind == InitialKind::BidisperseStacks;
  const bool uses_columns = lat || ini.kind == InitialKind::PhaseSeparated ||
                            ini.kind == InitialKind::SingleSizeRows;
  auto dimension = [&](const std::string& dotted, const std::optional<std::int64_t>& v, bool used) {
    if (!v) return;
    if (!used) w.fail(dotted, "is not used by initial.kind = " + kind + "; leave it out");
    if (*v < 1) w.fail(dotted, "must be >= 1 (got " + std::to_string(*v) + ")");
  };
  dimension("initial.rows", ini.rows, uses_rows);
  dimension("initial.columns", ini.columns, uses_columns);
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

void validate_system(const Scene& sc, const Checks& c) {
  const Where& w = c.w;
  const SystemSpec& sys = sc.system;
  if (sys.n < 1) w.fail("system.n", "must be >= 1 (got " + std::to_string(sys.n) + ")");
  if (sys.dispersity != Dispersity::Monodisperse && sys.dispersity != Dispersity::Bidisperse)
    w.fail("system.dispersity", "invalid value");
  if (sys.dispersity == Dispersity::Bidisperse && sys.n % 2 != 0) {
    w.fail("system.n", "must be even for system.dispersity = \"bidisperse\" (equal numbers "
                       "of big and small particles) (got " + std::to_string(sys.n) + ")");
  }
  if (sys.packing_fraction && sys.box) {
    const std::string at = w.given("system.box") ? "system.box" : "system.packing_fraction";
    w.fail_at(at, "system.packing_fraction and system.box",
              "are mutually exclusive: give one of them");
  }
  if (!sys.packing_fraction && !sys.box)
    w.fail("system.packing_fraction", "one of system.packing_fraction or system.box is required");
  if (sys.packing_fraction) {
    const double phi = *sys.packing_fraction;
    c.finite("system.packing_fraction", phi);
    if (!(phi > 0.0 && phi < 1.2))
      w.fail("system.packing_fraction", "must be in (0, 1.2) (got " + shortest(phi) + ")");
  }
  if (sys.box) {
    const auto& b = *sys.box;
    const std::string got = std::string("[") + toml_float(b[0]) + ", " + toml_float(b[1]) + "]";
    if (!std::isfinite(b[0]) || !std::isfinite(b[1]))
      w.fail("system.box", "entries must be finite (got " + got + ")");
    if (!(b[0] > 0.0 && b[1] > 0.0))
      w.fail("system.box", "entries must be > 0 (got " + got + ")");
  }
  c.greater("system.aspect_ratio_xy", sys.aspect_ratio_xy, 0.0);
  c.at_least("system.asphericity", sys.asphericity, 0.0);
  c.at_least("system.size_ratio", sys.size_ratio, 1.0);
  if (sys.seed > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
    w.fail("system.seed", "must be <= 9223372036854775807, the largest TOML integer (got " +
                              std::to_string(sys.seed) + ")");
  }
}

void validate_initial(const Scene& sc, const Checks& c) {
  const Where& w = c.w;
  const InitialSpec& ini = sc.initial;
  bool known_kind = false;
  for (const auto& [name, k] : kInitialKinds) known_kind = known_kind || k == ini.kind;
  if (!known_kind) w.fail("initial.kind", "invalid value");
  if (ini.kind == InitialKind::File && ini.file.empty()) {
    const std::string at = w.given("initial.file") ? "initial.file" : "initial.kind";
    w.fail_at(at, "initial.file", "must name a file when initial.kind = \"file\"");
  }
  if (ini.frame < -1)
    w.fail("initial.frame", "must be >= -1 (got " + std::to_string(ini.frame) + ")");
  if (ini.max_attempts < 1) {
    w.fail("initial.max_attempts",
           "must be >= 1 (got " + std::to_string(ini.max_attempts) + ")");
  }
  validate_ordered_keys(sc, w);
}

void validate_physics_integrator(const Scene& sc, const Checks& c) {
  const Where& w = c.w;
  c.at_least("physics.shear_rate", sc.physics.shear_rate, 0.0);
  if (std::find(kAllContactLaws.begin(), kAllContactLaws.end(), sc.physics.contact) == kAllContactLaws.end())
    w.fail("physics.contact", "invalid value");
  if (sc.physics.precision != Precision::Double && sc.physics.precision != Precision::Mixed)
    w.fail("physics.precision", "invalid value");

  // [integrator]
  if (sc.integrator.method != Method::Euler && sc.integrator.method != Method::Heun &&
      sc.integrator.method != Method::Adaptive)
    w.fail("integrator.method", "invalid value");
  c.greater("integrator.dt", sc.integrator.dt, 0.0);
  {
    const IntegratorSpec& in = sc.integrator;
    const bool adaptive = in.method == Method::Adaptive;
    for (const char* key : {"integrator.tolerance", "integrator.dt_min", "integrator.dt_max"})
      if (!adaptive && w.given(key))
        w.fail(key, std::string("applies only to integrator.method = \"adaptive\" (method is \"") +
                        to_string(in.method) + "\")");
    c.greater("integrator.tolerance", in.tolerance, 0.0);
    c.greater("integrator.dt_min", in.dt_min, 0.0);
    c.greater("integrator.dt_max", in.dt_max, 0.0);
    if (adaptive && !(in.dt_min <= in.dt_max)) {
      const std::string at = w.given("integrator.dt_min") ? "integrator.dt_min" : "integrator.dt_max";
      w.fail_at(at, at,
                "integrator.dt_min must be <= integrator.dt_max (got dt_min = " + shortest(in.dt_min) +
                    ", dt_max = " + shortest(in.dt_max) + ")");
    }
    if (adaptive && !(in.dt >= in.dt_min && in.dt <= in.dt_max)) {
      const std::string at = w.given("integrator.dt") || !w.given("integrator.dt_max") ? "integrator.dt"
                                                                                        : "integrator.dt_max";
      w.fail_at(at, "integrator.dt",
                "with integrator.method = \"adaptive\" the first step integrator.dt must lie in "
                "[dt_min, dt_max] = [" + shortest(in.dt_min) + ", " + shortest(in.dt_max) + "] (got " +
                    shortest(in.dt) + ")");
    }
  }
}

void validate_run_output(const Scene& sc, const Checks& c) {
  const Where& w = c.w;
  c.greater("neighbor.skin", sc.neighbor.skin, 0.0);

  // [run]
  const RunSpec& run = sc.run;
  c.greater("run.strain", run.strain, 0.0);
  c.at_least("run.discard_strain", run.discard_strain, 0.0);
  if (!(run.discard_strain < run.strain)) {
    const std::string at =
        w.given("run.discard_strain") || !w.given("run.strain") ? "run.discard_strain"
                                                                 : "run.strain";
    w.fail_at(at, "run.discard_strain",
              "must be < run.strain (got " + shortest(run.discard_strain) +
                  ", run.strain = " + shortest(run.strain) + ")");
  }
  c.greater("run.checkpoint_every_strain", run.checkpoint_every_strain, 0.0);

  // [output]
  const OutputSpec& out = sc.output;
  c.greater("output.timeseries_every_strain", out.timeseries_every_strain, 0.0);
  c.at_least("output.trajectory_every_strain", out.trajectory_every_strain, 0.0);
  const std::vector<std::string_view> allowed(std::begin(kPerParticleNames),
                                              std::end(kPerParticleNames));
  std::set<std::string> seen;
  for (const std::string& name : out.per_particle) {
    if (std::find(allowed.begin(), allowed.end(), name) == allowed.end()) {
      w.fail("output.per_particle", "unknown name " + toml_string(name) + suggest_word(name, allowed) +
                                        "; allowed: " + choices(allowed));
    }
    if (!seen.insert(name).second)
      w.fail("output.per_particle", toml_string(name) + " is given more than once");
  }
}

// [sample]: the online analysis (host/analysis/analysis.hpp, docs/analysis.md).
void validate_sample(const Scene& sc, const Checks& c) {
  const Where& w = c.w;
  const RunSpec& run = sc.run;
  const SampleSpec& smp = sc.sample;
  std::vector<std::string_view> observables;
  for (const std::string& name : analysis_observables()) observables.push_back(name);
  observables.push_back("all");
  std::set<std::string> seen_obs;
  for (const std::string& name : smp.observables) {
    if (std::find(observables.begin(), observables.end(), name) == observables.end()) {
      w.fail("sample.observables", "unknown observable " + toml_string(name) +
                                       suggest_word(name, observables) + "; known: " + choices(observables));
    }
    if (!seen_obs.insert(name).second)
      w.fail("sample.observables", toml_string(name) + " is given more than once");
  }
  if (seen_obs.count("all") && smp.observables.size() > 1)
    w.fail("sample.observables", "\"all\" must be the only entry");
  c.at_least("sample.every_strain", smp.every_strain, 0.0);
  if (smp.from_strain) {
    c.at_least("sample.from_strain", *smp.from_strain, 0.0);
    if (!(*smp.from_strain < run.strain)) {
      const std::string at =
          w.given("sample.from_strain") || !w.given("run.strain") ? "sample.from_strain" : "run.strain";
      w.fail_at(at, "sample.from_strain",
                "must be < run.strain (got " + shortest(*smp.from_strain) +
                    ", run.strain = " + shortest(run.strain) + ")");
    }
  }
  c.greater("sample.bin_width", smp.bin_width, 0.0);
  c.greater("sample.window", smp.window, 0.0);
  c.greater("sample.strip_width", smp.strip_width, 0.0);
  c.greater("sample.strain_window", smp.strain_window, 0.0);
  if (smp.grid < 1) w.fail("sample.grid", "must be >= 1 (got " + std::to_string(smp.grid) + ")");
  if (smp.grid > 4096) w.fail("sample.grid", "must be <= 4096 (got " + std::to_string(smp.grid) + ")");
}

}  // namespace

void validate_scene(const Scene& sc, const Where& w) {
  const Checks c{w};
  validate_system(sc, c);
  validate_initial(sc, c);
  validate_physics_integrator(sc, c);
  validate_run_output(sc, c);
  validate_sample(sc, c);
}

}  // namespace spheroshear::scene_detail
