// The declaration of every scene key (host/scene/schema.hpp), the TOML names
// of the scene's enums and what follows from them for the docs.
//
// Add a key: its field in host/scene/scene.hpp (type and default), its entry
// below, and its row in docs/scene.md (SPHEROSHEAR_REGENERATE=1 ctest -R
// unit_scene_doc writes the tables). A check that involves other keys goes in
// scene_validate.cpp and its words in `condition`.
#include "host/scene/schema.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include "host/scene/observables.hpp"
#include "host/scene/scene_detail.hpp"
#include "host/scene/toml_format.hpp"

namespace spheroshear {

namespace {

using scene_detail::is_bidisperse_ordered;
using scene_detail::is_lattice;
using scene_detail::Overloaded;
using scene_detail::value_of;

// ---------------------------------------------------------------- enums ---

// The TOML name of each enumerator: a switch without a default, so an
// enumerator without its name does not compile (-Werror=switch); "" for a
// value that is no enumerator. Contact laws take their own names
// (kernels/laws.hpp), through the one switch over laws.
constexpr std::string_view name_of(Dispersity d) {
  switch (d) {
    case Dispersity::Monodisperse: return "monodisperse";
    case Dispersity::Bidisperse: return "bidisperse";
  }
  return {};
}

constexpr std::string_view name_of(InitialKind k) {
  switch (k) {
    case InitialKind::Random: return "random";
    case InitialKind::File: return "file";
    case InitialKind::BidisperseStacks: return "bidisperse_stacks";
    case InitialKind::PhaseSeparated: return "phase_separated";
    case InitialKind::SingleSizeRows: return "single_size_rows";
    case InitialKind::Lattice: return "lattice";
    case InitialKind::LatticeDefect: return "lattice_defect";
    case InitialKind::LatticeRowShifts: return "lattice_row_shifts";
    case InitialKind::LatticeColumnShifts: return "lattice_column_shifts";
  }
  return {};
}

constexpr std::string_view name_of(Precision p) {
  switch (p) {
    case Precision::Double: return "double";
    case Precision::Mixed: return "mixed";
  }
  return {};
}

constexpr std::string_view name_of(Method m) {
  switch (m) {
    case Method::Euler: return "euler";
    case Method::Heun: return "heun";
    case Method::Adaptive: return "adaptive";
  }
  return {};
}

constexpr std::string_view name_of(ContactLaw c) {
  for (const ContactLaw l : kAllContactLaws)
    if (l == c) return with_contact_law(c, [](auto law) { return std::string_view(decltype(law)::name); });
  return {};
}

// The enums are scoped (underlying type int) and numbered from 0 without
// gaps, so their names are those of 0, 1, ... up to the first value without one.
template <class E>
constexpr std::size_t name_count() {
  std::size_t n = 0;
  while (!name_of(static_cast<E>(n)).empty()) ++n;
  return n;
}

template <class E>
constexpr auto kNames = [] {
  std::array<std::string_view, name_count<E>()> a{};
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = name_of(static_cast<E>(i));
  return a;
}();

static_assert(kNames<ContactLaw>.size() == kAllContactLaws.size());

template <class E>
const char* enum_text(E e) {
  const std::string_view n = name_of(e);
  return n.empty() ? "invalid" : n.data();  // the names are NUL-terminated literals
}

// ------------------------------------------------------------ builders ---

template <auto Section, auto Member>
auto& member(Scene& s) {
  return (s.*Section).*Member;
}

// One key of the declaration, by its field; the setters name what the
// field's type allows (a wrong one throws on first use of scene_keys()).
struct Decl {
  SceneKey k;

  bool is_int() const {
    return std::holds_alternative<SceneField<std::int64_t>>(k.field) ||
           std::holds_alternative<SceneField<std::optional<std::int64_t>>>(k.field) ||
           std::holds_alternative<SceneField<std::uint64_t>>(k.field);
  }
  bool is_float() const {
    return std::holds_alternative<SceneField<double>>(k.field) ||
           std::holds_alternative<SceneField<std::optional<double>>>(k.field) ||
           std::holds_alternative<SceneField<std::optional<std::array<double, 2>>>>(k.field);
  }
  void require(bool ok, const char* what) const {
    if (!ok) throw std::logic_error(std::string(k.dotted) + ": " + what + " does not fit the field's type");
  }

  Decl& min(std::int64_t v) { require(is_int(), "min"); k.min = v; return *this; }
  Decl& max(std::int64_t v, std::string_view note = {}) {
    require(is_int(), "max");
    k.max = v;
    k.max_note = note;
    return *this;
  }
  Decl& above(double v) { require(is_float(), "above"); k.lo = v; k.lo_open = true; return *this; }
  Decl& from(double v) { require(is_float(), "from"); k.lo = v; k.lo_open = false; return *this; }
  Decl& below(double v) { require(is_float(), "below"); k.hi = v; k.hi_open = true; return *this; }
  Decl& entries(NameList names) {
    require(std::holds_alternative<SceneField<std::vector<std::string>>>(k.field), "entries");
    k.entries = names;
    return *this;
  }
  Decl& form(std::string_view f) {
    require(std::holds_alternative<SceneField<std::optional<std::array<double, 2>>>>(k.field), "form");
    k.form = f;
    return *this;
  }
  Decl& unit(std::string_view u) { k.unit = u; return *this; }
  Decl& meaning(std::string_view m) { k.meaning = m; return *this; }
  Decl& condition(std::string_view c) { k.condition = c; return *this; }
  Decl& allowed_doc(std::string_view a) { k.allowed_doc = a; return *this; }
  Decl& unset(std::string_view u) { k.unset_doc = u; return *this; }
  Decl& applies(std::optional<std::string> (*f)(const Scene&)) { k.inapplicable = f; return *this; }
  Decl& resolved_note(std::string_view (*f)(const Scene&)) { k.resolved_note = f; return *this; }
  Decl& builtin(std::string_view value, std::string_view comment = {}) {
    k.builtin_value = value;
    k.builtin_comment = comment;
    return *this;
  }
  operator SceneKey() const { return k; }  // NOLINT: the list's elements
};

template <auto Section, auto Member>
Decl key(std::string_view dotted) {
  Decl d;
  d.k.dotted = dotted;
  const std::size_t dot = dotted.find('.');
  d.k.section = dotted.substr(0, dot);
  d.k.name = dotted.substr(dot + 1);
  using T = std::remove_reference_t<decltype(member<Section, Member>(std::declval<Scene&>()))>;
  if constexpr (std::is_enum_v<T>) {
    d.k.field = ChoiceField{
        kNames<T>,
        [](const Scene& s) {
          const auto i = static_cast<std::size_t>(member<Section, Member>(const_cast<Scene&>(s)));
          return std::min(i, kNames<T>.size());
        },
        [](Scene& s, std::size_t i) { member<Section, Member>(s) = static_cast<T>(i); }};
  } else {
    d.k.field = &member<Section, Member>;
  }
  return d;
}

// ------------------------------------------------- conditions of keys ---

std::optional<std::string> only_adaptive(const Scene& sc) {
  if (sc.integrator.method == Method::Adaptive) return std::nullopt;
  return std::string("applies only to integrator.method = \"adaptive\" (method is \"") +
         to_string(sc.integrator.method) + "\")";
}

std::string not_used_by_kind(const Scene& sc) {
  return "is not used by initial.kind = " + toml_string(to_string(sc.initial.kind)) + "; leave it out";
}

std::optional<std::string> only_with_rows(const Scene& sc) {
  if (scene_detail::uses_rows(sc.initial.kind)) return std::nullopt;
  return not_used_by_kind(sc);
}

std::optional<std::string> only_with_columns(const Scene& sc) {
  if (scene_detail::uses_columns(sc.initial.kind)) return std::nullopt;
  return not_used_by_kind(sc);
}

// Ordered starts take Lx / Ly from their arrangement; the aspect only picks
// the lattice when neither rows nor columns is given.
std::string_view aspect_note(const Scene& sc) {
  if (sc.system.box) return "not used: the box is given";
  const InitialSpec& ini = sc.initial;
  const bool picks_lattice = is_lattice(ini.kind) && !ini.rows && !ini.columns;
  if (is_bidisperse_ordered(ini.kind) || (is_lattice(ini.kind) && !picks_lattice))
    return "not used: the arrangement sets Lx / Ly";
  return "";
}

std::vector<std::string_view> per_particle_names() {
  return {"force", "torque", "velocity", "angular_velocity"};
}

std::vector<std::string_view> observable_names() {
  std::vector<std::string_view> names;
  for (const std::string& n : analysis_observables()) names.push_back(n);
  names.push_back("all");
  return names;
}

// --------------------------------------------------------- the keys ---

std::vector<SceneKey> declare() {
  constexpr std::int64_t kTomlIntMax = std::numeric_limits<std::int64_t>::max();
  return {
      // [system]
      key<&Scene::system, &SystemSpec::n>("system.n")
          .min(1)
          .condition("even when bidisperse")
          .meaning("number of particles N")
          .builtin("512", "number of spherocylinders (even: half big, half small)"),
      key<&Scene::system, &SystemSpec::packing_fraction>("system.packing_fraction")
          .above(0)
          .below(1.2)
          .unit("1")
          .meaning("packing fraction φ; the box follows from φ, the total particle area and `aspect_ratio_xy`")
          .builtin("0.85", "phi; the box is square (aspect_ratio_xy = 1)"),
      key<&Scene::system, &SystemSpec::box>("system.box")
          .above(0)
          .form("[Lx, Ly]")
          .unit("2 R_s")
          .unset("—")
          .meaning("`[Lx, Ly]`, box side lengths; replaces `packing_fraction`"),
      key<&Scene::system, &SystemSpec::aspect_ratio_xy>("system.aspect_ratio_xy")
          .above(0)
          .unit("1")
          .meaning("L_x / L_y when the box follows from `packing_fraction`; not used when `box` is given")
          .resolved_note(aspect_note)
          .builtin("1.0", "Lx / Ly"),
      key<&Scene::system, &SystemSpec::asphericity>("system.asphericity")
          .from(0)
          .unit("1")
          .meaning("α = A / R")
          .builtin("4.0", "alpha = A / R (spine half-length over cap radius)"),
      key<&Scene::system, &SystemSpec::dispersity>("system.dispersity")
          .meaning("one size, or equal numbers of big and small particles")
          .builtin("\"bidisperse\"", "equal numbers of big and small particles"),
      key<&Scene::system, &SystemSpec::size_ratio>("system.size_ratio")
          .from(1)
          .unit("1")
          .meaning("R_b / R_s; only used when bidisperse (still checked)")
          .builtin("1.4", "R_b / R_s"),
      key<&Scene::system, &SystemSpec::seed>("system.seed")
          .min(0)
          .max(kTomlIntMax, "the largest TOML integer")
          .meaning("seed of the random initial configuration")
          .builtin("1", "random initial configuration"),

      // [initial]
      key<&Scene::initial, &InitialSpec::kind>("initial.kind")
          .meaning("where the initial configuration comes from")
          .builtin("\"random\"", "random placement without spine-spine crossings"),
      key<&Scene::initial, &InitialSpec::file>("initial.file")
          .condition("non-empty when `kind = \"file\"`")
          .meaning("a checkpoint, or a GSD file (name ending in `.gsd`)"),
      key<&Scene::initial, &InitialSpec::frame>("initial.frame")
          .min(-1)
          .meaning("GSD frame to start from; −1 = the last frame"),
      key<&Scene::initial, &InitialSpec::max_attempts>("initial.max_attempts")
          .min(1)
          .meaning("random start: placements tried per particle; ordered starts: displacements tried per particle")
          .builtin("1000000", "tries per particle before giving up"),
      key<&Scene::initial, &InitialSpec::rows>("initial.rows")
          .min(1)
          .condition("only `bidisperse_stacks` and the `lattice*` kinds")
          .applies(only_with_rows)
          .unset("derived from `n`")
          .meaning("rows of stacks, or lattice rows ([initial.md](initial.md))"),
      key<&Scene::initial, &InitialSpec::columns>("initial.columns")
          .min(1)
          .condition("multiple of 5 (`single_size_rows`) or 10 (`phase_separated`); only those and the "
                     "`lattice*` kinds")
          .applies(only_with_columns)
          .unset("`10` (bidisperse row kinds), derived from `n` (lattices)")
          .meaning("big rods per row, or lattice columns"),
      key<&Scene::initial, &InitialSpec::displacement>("initial.displacement")
          .meaning("ordered starts: displace each rod at random within its Voronoi cell"),

      // [physics]
      key<&Scene::physics, &PhysicsSpec::shear_rate>("physics.shear_rate")
          .from(0)
          .unit("1/t0")
          .meaning("strain rate γ̇; the host flows as v = γ̇ y x̂ and the strain is γ = γ̇ t")
          .builtin("2e-3", "gamma dot, in 1/t0 (the paper: 1e-5 .. 1e-6, for production)"),
      key<&Scene::physics, &PhysicsSpec::contact>("physics.contact")
          .allowed_doc("the name of a law in the Contacts table of docs/model.md")
          .meaning("contact law, with δ = 1 − r_ij/d_ij, d_ij = R_i + R_j and r_ij the spine-spine distance: "
                   "harmonic F = (k_e/d_ij) δ (seed eq. for F^el); the formula of each law is in docs/model.md")
          .builtin("\"harmonic\"", "F = (k_e / d) (1 - r / d)"),
      key<&Scene::physics, &PhysicsSpec::precision>("physics.precision")
          .meaning("precision of the pair force kernel: `\"mixed\"` evaluates the spine geometry and the contact "
                   "law of each pair in float (the minimum-image separation is formed in double first) and "
                   "accumulates in double; the gather, the integrator, the neighbor list and the sampled "
                   "measurements (energy, virial, contacts) stay double. Cost and accuracy: "
                   "docs/performance.md, docs/accuracy.md"),

      // [integrator]
      key<&Scene::integrator, &IntegratorSpec::method>("integrator.method")
          .meaning("explicit Euler, the two-stage Heun method of the seed, or adaptive Heun-Euler (below)")
          .builtin("\"heun\"", "two-stage Heun"),
      key<&Scene::integrator, &IntegratorSpec::dt>("integrator.dt")
          .above(0)
          .condition("adaptive: in [`dt_min`, `dt_max`]")
          .unit("t0")
          .meaning("time step Δt; adaptive: the first step tried and the unit of the output schedule")
          .builtin("0.02", "step, in t0"),
      key<&Scene::integrator, &IntegratorSpec::tolerance>("integrator.tolerance")
          .above(0)
          .condition("adaptive only")
          .applies(only_adaptive)
          .unit("2 R_s")
          .meaning("largest local error per step, absolute: a particle's position error, with its angle error "
                   "counted times A + R"),
      key<&Scene::integrator, &IntegratorSpec::dt_min>("integrator.dt_min")
          .above(0)
          .condition("adaptive only")
          .applies(only_adaptive)
          .unit("t0")
          .meaning("smallest step; a step at `dt_min` is accepted even above the tolerance (counted in run.json "
                   "`adaptive_dt_min_accepts`)"),
      key<&Scene::integrator, &IntegratorSpec::dt_max>("integrator.dt_max")
          .above(0)
          .condition("≥ `dt_min`; adaptive only")
          .applies(only_adaptive)
          .unit("t0")
          .meaning("largest step; keep it below the stability limit (about 0.2, docs/accuracy.md)"),

      // [neighbor]
      key<&Scene::neighbor, &NeighborSpec::skin>("neighbor.skin")
          .above(0)
          .unit("2 R_s")
          .meaning("Verlet skin: a pair is listed when its spine-spine distance is below R_i + R_j + `skin`; the "
                   "list is rebuilt when motion since the build could use up the skin")
          .builtin("0.3", "Verlet skin on the spine-spine distance"),

      // [run]
      key<&Scene::run, &RunSpec::strain>("run.strain")
          .above(0)
          .unit("1")
          .meaning("total strain γ of the run")
          .builtin("20.0", "total strain gamma of the run"),
      key<&Scene::run, &RunSpec::discard_strain>("run.discard_strain")
          .from(0)
          .condition("< `strain`")
          .unit("1")
          .meaning("initial transient left out of the averages in `summary.json`")
          .builtin("4.0", "transient left out of the averages"),
      key<&Scene::run, &RunSpec::checkpoint_every_strain>("run.checkpoint_every_strain")
          .above(0)
          .unit("1")
          .meaning("strain between checkpoints")
          .builtin("1.0"),

      // [output]
      key<&Scene::output, &OutputSpec::timeseries_every_strain>("output.timeseries_every_strain")
          .above(0)
          .unit("1")
          .meaning("strain between rows of the time series")
          .builtin("0.02"),
      key<&Scene::output, &OutputSpec::trajectory_every_strain>("output.trajectory_every_strain")
          .from(0)
          .unit("1")
          .meaning("strain between frames of `trajectory.gsd`; 0 = no trajectory")
          .builtin("0.5"),
      key<&Scene::output, &OutputSpec::per_particle>("output.per_particle")
          .entries({per_particle_names, "name", "allowed"})
          .meaning("extra float64 per-particle data in the trajectory frames, under `log/particles/...`")
          .builtin("[]", "any of \"force\", \"torque\", \"velocity\", \"angular_velocity\""),

      // [sample]
      key<&Scene::sample, &SampleSpec::observables>("sample.observables")
          .entries({observable_names, "observable", "known"})
          .condition("`\"all\"` only alone")
          .meaning("what to compute (docs/analysis.md's observables); `[]` = no online analysis")
          .builtin("[]", "online analysis into RUN_DIR/analysis (docs/analysis.md); [] = none"),
      key<&Scene::sample, &SampleSpec::every_strain>("sample.every_strain")
          .from(0)
          .unit("1")
          .meaning("strain between analysed states; 0 = `output.timeseries_every_strain`"),
      key<&Scene::sample, &SampleSpec::from_strain>("sample.from_strain")
          .from(0)
          .condition("< `run.strain`")
          .unit("1")
          .unset("unset")
          .meaning("ensemble averages from this strain; unset = `run.discard_strain` (written in the resolved "
                   "scene only when given)"),
      key<&Scene::sample, &SampleSpec::bin_width>("sample.bin_width")
          .above(0)
          .unit("2 R_s")
          .meaning("C_n bins and cut spacing (the seed: 0.1 for α = 0.01, 0.2 for α = 4)"),
      key<&Scene::sample, &SampleSpec::window>("sample.window")
          .above(0)
          .unit("2 R_s")
          .meaning("width of the square window of the correlation cuts"),
      key<&Scene::sample, &SampleSpec::strip_width>("sample.strip_width")
          .above(0)
          .unit("2 R_s")
          .meaning("flow-profile strips"),
      key<&Scene::sample, &SampleSpec::strain_window>("sample.strain_window")
          .above(0)
          .unit("1")
          .meaning("Δγ of the flow-profile windows"),
      key<&Scene::sample, &SampleSpec::grid>("sample.grid")
          .min(1)
          .max(4096)
          .meaning("`nematic_field`: grid × grid cells"),
  };
}

// ---------------------------------------------------------- the texts ---

std::string join_strings(const std::vector<std::string>& v) {
  std::string out = "[";
  for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + toml_string(v[i]);
  return out + "]";
}

std::string int_range(const SceneKey& k) {
  std::string s;
  if (k.min && k.max)
    s = std::to_string(*k.min) + " … " + std::to_string(*k.max);
  else if (k.min)
    s = "≥ " + std::to_string(*k.min);
  else if (k.max)
    s = "≤ " + std::to_string(*k.max);
  if (k.max && !k.max_note.empty()) s += " (" + std::string(k.max_note) + ")";
  return s;
}

std::string quoted_list(const std::vector<std::string_view>& names) {
  std::string s;
  for (std::size_t i = 0; i < names.size(); ++i) s += (i ? ", `" : "`") + toml_string(names[i]) + "`";
  return s;
}

}  // namespace

// ------------------------------------------------------------- public ---

const char* to_string(Dispersity d) { return enum_text(d); }
const char* to_string(ContactLaw c) { return enum_text(c); }
const char* to_string(Precision p) { return enum_text(p); }
const char* to_string(Method m) { return enum_text(m); }
const char* to_string(InitialKind k) { return enum_text(k); }

const std::vector<SceneKey>& scene_keys() {
  static const std::vector<SceneKey> keys = declare();
  return keys;
}

const std::vector<std::string_view>& scene_sections() {
  static const std::vector<std::string_view> sections = [] {
    std::vector<std::string_view> s;
    for (const SceneKey& k : scene_keys())
      if (std::find(s.begin(), s.end(), k.section) == s.end()) s.push_back(k.section);
    return s;
  }();
  return sections;
}

const SceneKey* find_scene_key(std::string_view dotted) {
  for (const SceneKey& k : scene_keys())
    if (k.dotted == dotted) return &k;
  return nullptr;
}

std::string scene_detail::float_range_text(const SceneKey& k, bool doc) {
  if (k.lo && k.hi)
    return std::string("in ") + (k.lo_open ? "(" : "[") + shortest(*k.lo) + ", " + shortest(*k.hi) +
           (k.hi_open ? ")" : "]");
  if (k.lo) return std::string(k.lo_open ? "> " : doc ? "≥ " : ">= ") + shortest(*k.lo);
  if (k.hi) return std::string(k.hi_open ? "< " : doc ? "≤ " : "<= ") + shortest(*k.hi);
  return "";
}

bool is_optional(const SceneKey& key) {
  return std::holds_alternative<SceneField<std::optional<std::int64_t>>>(key.field) ||
         std::holds_alternative<SceneField<std::optional<double>>>(key.field) ||
         std::holds_alternative<SceneField<std::optional<std::array<double, 2>>>>(key.field);
}

bool is_set(const SceneKey& key, const Scene& scene) {
  return std::visit(Overloaded{[&](SceneField<std::optional<std::int64_t>> f) { return value_of(f, scene).has_value(); },
                               [&](SceneField<std::optional<double>> f) { return value_of(f, scene).has_value(); },
                               [&](SceneField<std::optional<std::array<double, 2>>> f) {
                                 return value_of(f, scene).has_value();
                               },
                               [](const auto&) { return true; }},
                    key.field);
}

std::optional<std::string> value_toml(const SceneKey& key, const Scene& scene) {
  if (!is_set(key, scene)) return std::nullopt;
  return std::visit(
      Overloaded{[&](SceneField<std::int64_t> f) { return std::to_string(value_of(f, scene)); },
                 [&](SceneField<std::optional<std::int64_t>> f) { return std::to_string(*value_of(f, scene)); },
                 [&](SceneField<std::uint64_t> f) { return std::to_string(value_of(f, scene)); },
                 [&](SceneField<double> f) { return toml_float(value_of(f, scene)); },
                 [&](SceneField<std::optional<double>> f) { return toml_float(*value_of(f, scene)); },
                 [&](SceneField<std::optional<std::array<double, 2>>> f) {
                   const auto& a = *value_of(f, scene);
                   std::string s = "[";  // appended, not "[" + ...: g++ 12 warns falsely (-Wrestrict) there
                   s += toml_float(a[0]);
                   s += ", ";
                   s += toml_float(a[1]);
                   return s + "]";
                 },
                 [&](SceneField<bool> f) { return std::string(value_of(f, scene) ? "true" : "false"); },
                 [&](SceneField<std::string> f) { return toml_string(value_of(f, scene)); },
                 [&](SceneField<std::vector<std::string>> f) { return join_strings(value_of(f, scene)); },
                 [&](const ChoiceField& c) {
                   const std::size_t i = c.get(scene);
                   return toml_string(i < c.names.size() ? c.names[i] : "invalid");
                 }},
      key.field);
}

std::string key_type_name(const SceneKey& key) {
  return std::visit(Overloaded{[](SceneField<std::int64_t>) { return "integer"; },
                               [](SceneField<std::optional<std::int64_t>>) { return "integer"; },
                               [](SceneField<std::uint64_t>) { return "integer"; },
                               [](SceneField<double>) { return "float"; },
                               [](SceneField<std::optional<double>>) { return "float"; },
                               [](SceneField<std::optional<std::array<double, 2>>>) { return "array of 2 floats"; },
                               [](SceneField<bool>) { return "boolean"; },
                               [](SceneField<std::string>) { return "string"; },
                               [](SceneField<std::vector<std::string>>) { return "array of strings"; },
                               [](const ChoiceField&) { return "string"; }},
                    key.field);
}

std::string key_default_doc(const SceneKey& key) {
  static const Scene defaults;
  const std::optional<std::string> v = value_toml(key, defaults);
  if (!v) return key.unset_doc.empty() ? "—" : std::string(key.unset_doc);
  return "`" + *v + "`";
}

std::string key_allowed_doc(const SceneKey& key) {
  std::string s(key.allowed_doc);
  if (s.empty()) {
    s = std::visit(Overloaded{[&](SceneField<std::optional<std::array<double, 2>>>) {
                                return "both " + scene_detail::float_range_text(key, true);
                              },
                              [&](SceneField<bool>) { return std::string("`true`, `false`"); },
                              [&](SceneField<std::string>) { return std::string(); },
                              [&](SceneField<std::vector<std::string>>) {
                                if (!key.entries) return std::string();
                                return "each of " + quoted_list(key.entries->names()) + ", at most once";
                              },
                              [&](const ChoiceField& c) {
                                return quoted_list(std::vector<std::string_view>(c.names.begin(), c.names.end()));
                              },
                              [&](const auto&) { return key.min || key.max ? int_range(key) : scene_detail::float_range_text(key, true); }},
                   key.field);
  }
  if (!key.condition.empty()) s += (s.empty() ? "" : "; ") + std::string(key.condition);
  return s.empty() ? "any" : s;
}

}  // namespace spheroshear
