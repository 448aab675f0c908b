// Scene parsing, defaults, validation and the resolved-scene writer
// (docs/scene.md). See host/scene/scene.hpp for the interface.
//
// Flow of parse_scene():
//   1. toml++ parses the text (syntax errors -> InputError with the line);
//   2. the tree is checked against the schema below (unknown sections/keys,
//      with a "did you mean" suggestion) and every known key is recorded as an
//      Entry: its node and its line;
//   3. the --set overrides are parsed and replace entries (they are located as
//      "--set section.key" in messages);
//   4. each entry is converted into its Scene field (type errors);
//   5. validate_impl() checks ranges and consistency (value errors).
// All messages have the form  "<where>: <section.key>: <what is wrong>".

#include "host/scene/scene.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string_view>
#include <system_error>
#include <utility>

#include "host/base/errors.hpp"
#include "host/scene/observables.hpp"
#include "host/scene/toml_format.hpp"

namespace spheroshear {

namespace {

// ---------------------------------------------------------------- schema ---

struct SectionSchema {
  std::string_view name;
  std::vector<std::string_view> keys;
};

const std::vector<SectionSchema>& schema() {
  static const std::vector<SectionSchema> s = {
      {"system",
       {"n", "packing_fraction", "box", "aspect_ratio_xy", "asphericity", "dispersity",
        "size_ratio", "seed"}},
      {"initial", {"kind", "file", "frame", "max_attempts", "rows", "columns", "displacement"}},
      {"physics", {"shear_rate", "contact", "precision"}},
      {"integrator", {"method", "dt", "tolerance", "dt_min", "dt_max"}},
      {"neighbor", {"skin"}},
      {"run", {"strain", "discard_strain", "checkpoint_every_strain"}},
      {"output", {"timeseries_every_strain", "trajectory_every_strain", "per_particle"}},
      {"sample",
       {"observables", "every_strain", "from_strain", "bin_width", "window", "strip_width",
        "strain_window", "grid"}},
  };
  return s;
}

const SectionSchema* find_section(std::string_view name) {
  for (const auto& sec : schema())
    if (sec.name == name) return &sec;
  return nullptr;
}

bool section_has_key(const SectionSchema& sec, std::string_view key) {
  return std::find(sec.keys.begin(), sec.keys.end(), key) != sec.keys.end();
}

// TOML names of initial.kind, in enum order (to_string and parsing).
constexpr std::pair<std::string_view, InitialKind> kInitialKinds[] = {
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

bool is_bidisperse_ordered(InitialKind k) {
  return k == InitialKind::BidisperseStacks || k == InitialKind::PhaseSeparated ||
         k == InitialKind::SingleSizeRows;
}
bool is_lattice(InitialKind k) {
  return k == InitialKind::Lattice || k == InitialKind::LatticeDefect ||
         k == InitialKind::LatticeRowShifts || k == InitialKind::LatticeColumnShifts;
}

constexpr std::string_view kPerParticleNames[] = {"force", "torque", "velocity",
                                                  "angular_velocity"};

// A one-line description of a node for "got ..." in messages.
std::string describe(const toml::node& node) {
  if (auto v = node.as_string()) return "string " + toml_string(v->get());
  if (auto v = node.as_integer()) return "integer " + std::to_string(v->get());
  if (auto v = node.as_floating_point()) return "float " + toml_float(v->get());
  if (auto v = node.as_boolean()) return std::string("boolean ") + (v->get() ? "true" : "false");
  if (node.is_array()) return "an array";
  if (node.is_table()) return "a table";
  if (node.is_date()) return "a date";
  if (node.is_time()) return "a time";
  if (node.is_date_time()) return "a date-time";
  return "a value of unknown type";
}

// Optimal string alignment distance (Levenshtein plus adjacent transposition).
std::size_t edit_distance(std::string_view a, std::string_view b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<std::size_t>> d(n + 1, std::vector<std::size_t>(m + 1));
  for (std::size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    for (std::size_t j = 1; j <= m; ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[n][m];
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return out;
}

// How far a misspelling may be from a name and still be suggested.
std::size_t suggestion_threshold(std::string_view word) {
  if (word.size() <= 3) return 1;
  if (word.size() <= 6) return 2;
  return 3;
}

// Best (score, text) candidate, kept if within the threshold of `word`.
struct Suggester {
  explicit Suggester(std::string_view w) : word(w) {}
  std::string_view word;
  std::size_t best_score = std::numeric_limits<std::size_t>::max();
  std::string best;
  void offer(std::string_view name, std::string text, std::size_t penalty = 0) {
    const std::size_t score = edit_distance(lower(word), lower(name)) + penalty;
    if (score < best_score) {
      best_score = score;
      best = std::move(text);
    }
  }
  std::string hint() const {
    if (best.empty() || best_score > suggestion_threshold(word)) return "";
    return " (did you mean " + best + "?)";
  }
};

// Suggestion for an unknown key `key` met in section `section` ("" = root).
// Keys of the same section are preferred; the same key name in another
// section costs one edit more (so physics.dt suggests integrator.dt).
std::string suggest_key(std::string_view section, std::string_view key) {
  Suggester s{key};
  for (const auto& sec : schema()) {
    for (const auto k : sec.keys) {
      const std::size_t penalty = sec.name == section ? 0 : 1;
      s.offer(k, std::string(sec.name) + "." + std::string(k), penalty);
    }
  }
  return s.hint();
}

std::string suggest_section(std::string_view name) {
  Suggester s{name};
  for (const auto& sec : schema()) s.offer(sec.name, "[" + std::string(sec.name) + "]");
  return s.hint();
}

std::string suggest_word(std::string_view word, const std::vector<std::string_view>& names) {
  Suggester s{word};
  for (const auto n : names) s.offer(n, toml_string(n));
  return s.hint();
}

// ------------------------------------------------------------- locations ---

// "file:line: ", "file: ", "line N: " or "" for a message prefix.
std::string location(const std::string& origin, std::size_t line) {
  std::string p = origin;
  if (line > 0) p += origin.empty() ? "line " + std::to_string(line) : ":" + std::to_string(line);
  if (!p.empty()) p += ": ";
  return p;
}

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

std::size_t line_of(const toml::key& k, const toml::node& v) {
  const auto& ks = k.source();
  if (ks.begin.line > 0) return ks.begin.line;
  return v.source().begin.line;
}

// --------------------------------------------------------------- entries ---

struct Entry {
  const toml::node* node = nullptr;
  std::size_t order = 0;  // line in the file, or after the file for overrides
};

struct Problem {
  std::size_t line;
  std::string message;
};

// Checks the file's tree against the schema; fills `entries` and `where`.
void collect_file_entries(const toml::table& root, Where& where,
                          std::map<std::string, Entry>& entries) {
  std::vector<Problem> problems;
  auto located = [&](std::size_t line, const std::string& named, const std::string& msg) {
    problems.push_back({line, location(where.origin, line) + named + ": " + msg});
  };
  for (auto&& [k, v] : root) {
    const std::string name(k.str());
    const std::size_t line = line_of(k, v);
    const SectionSchema* sec = find_section(name);
    if (!sec) {
      if (v.is_table())
        located(line, "[" + name + "]", "unknown section" + suggest_section(name));
      else
        located(line, name, "unknown key" + suggest_key("", name));
      continue;
    }
    const toml::table* tbl = v.as_table();
    if (!tbl) {
      located(line, name, "must be a table (a [" + name + "] section), got " + describe(v));
      continue;
    }
    for (auto&& [k2, v2] : *tbl) {
      const std::string key(k2.str());
      const std::string dotted = name + "." + key;
      const std::size_t line2 = line_of(k2, v2);
      if (!section_has_key(*sec, key)) {
        located(line2, dotted, "unknown key" + suggest_key(name, key));
        continue;
      }
      entries[dotted] = Entry{&v2, line2};
      where.lines[dotted] = line2;
    }
  }
  if (!problems.empty()) {
    const auto first = std::min_element(problems.begin(), problems.end(),
                                        [](const Problem& a, const Problem& b) {
                                          return a.line < b.line;
                                        });
    throw InputError(first->message);
  }
  if (entries.count("system.box") && entries.count("system.packing_fraction")) {
    const std::size_t lb = where.lines["system.box"];
    const std::size_t lp = where.lines["system.packing_fraction"];
    const bool box_later = lb >= lp;
    const std::string later = box_later ? "system.box" : "system.packing_fraction";
    const std::string earlier = box_later ? "system.packing_fraction" : "system.box";
    where.fail(later, "cannot be given together with " + earlier + " (line " +
                          std::to_string(box_later ? lp : lb) +
                          "): give either the packing fraction or the box, not both");
  }
}

std::string trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string_view::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return std::string(s.substr(b, e - b + 1));
}

// Parses the overrides; their value nodes are kept alive in `storage`.
void apply_overrides(const std::vector<std::string>& overrides, Where& where,
                     std::map<std::string, Entry>& entries,
                     std::vector<std::unique_ptr<toml::table>>& storage) {
  std::size_t index = 0;
  for (const std::string& ov : overrides) {
    const auto eq = ov.find('=');
    if (eq == std::string::npos)
      throw InputError("--set " + trim(ov) + ": expected section.key=value");
    const std::string dotted = trim(std::string_view(ov).substr(0, eq));
    const std::string value = trim(std::string_view(ov).substr(eq + 1));
    const auto dot = dotted.find('.');
    if (dot == std::string::npos) {
      throw InputError("--set " + dotted + ": expected section.key=value" +
                       suggest_key("", dotted));
    }
    const std::string section = dotted.substr(0, dot);
    const std::string key = dotted.substr(dot + 1);
    const SectionSchema* sec = find_section(section);
    if (!sec) {
      throw InputError("--set " + dotted + ": unknown section [" + section + "]" +
                       suggest_section(section));
    }
    if (!section_has_key(*sec, key))
      throw InputError("--set " + dotted + ": unknown key" + suggest_key(section, key));

    // The value as TOML; a bare word (not valid TOML) is taken as a string.
    std::unique_ptr<toml::table> holder;
    try {
      const std::string doc = "v = " + value;
      auto parsed = toml::parse(std::string_view(doc), std::string_view("--set"));
      if (parsed.size() == 1 && parsed.contains("v"))
        holder = std::make_unique<toml::table>(std::move(parsed));
    } catch (const toml::parse_error&) {
      // not a TOML value: fall through to the bare string
    }
    if (!holder) {
      if (!valid_utf8(value))
        throw InputError("--set " + dotted + ": the value is not valid UTF-8");
      holder = std::make_unique<toml::table>();
      holder->insert("v", value);
    }
    const toml::node* node = holder->get("v");
    storage.push_back(std::move(holder));

    entries[dotted] = Entry{node, std::numeric_limits<std::size_t>::max() / 2 + index++};
    where.overridden.insert(dotted);
    where.lines.erase(dotted);
    // box and packing_fraction exclude each other: an override of one
    // replaces the other, wherever that came from.
    const char* other = dotted == "system.box"                ? "system.packing_fraction"
                        : dotted == "system.packing_fraction" ? "system.box"
                                                              : nullptr;
    if (other) {
      entries.erase(other);
      where.lines.erase(other);
      where.overridden.erase(other);
    }
  }
}

// ------------------------------------------------------------ conversion ---

double get_double(const toml::node& n, const std::string& dotted, const Where& w) {
  if (auto v = n.as_floating_point()) return v->get();
  if (auto v = n.as_integer()) return static_cast<double>(v->get());
  w.fail(dotted, "must be a number (got " + describe(n) + ")");
}

std::int64_t get_int(const toml::node& n, const std::string& dotted, const Where& w) {
  if (auto v = n.as_integer()) return v->get();
  w.fail(dotted, "must be an integer (got " + describe(n) + ")");
}

bool get_bool(const toml::node& n, const std::string& dotted, const Where& w) {
  if (auto v = n.as_boolean()) return v->get();
  w.fail(dotted, "must be true or false (got " + describe(n) + ")");
}

std::vector<std::string> get_strings(const toml::node& n, const std::string& dotted, const Where& w) {
  const toml::array* a = n.as_array();
  if (!a) w.fail(dotted, "must be an array of strings (got " + describe(n) + ")");
  std::vector<std::string> names;
  for (const toml::node& el : *a) {
    if (!el.is_string()) w.fail(dotted, "entries must be strings (got " + describe(el) + ")");
    names.push_back(el.as_string()->get());
  }
  return names;
}

std::string get_string(const toml::node& n, const std::string& dotted, const Where& w) {
  if (auto v = n.as_string()) return v->get();
  w.fail(dotted, "must be a string (got " + describe(n) + ")");
}

std::string choices(const std::vector<std::string_view>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i) out += i + 1 == names.size() ? " or " : ", ";
    out += toml_string(names[i]);
  }
  return out;
}

template <class E>
E get_enum(const toml::node& n, const std::string& dotted, const Where& w,
           const std::vector<std::pair<std::string_view, E>>& table) {
  std::vector<std::string_view> names;
  for (const auto& [name, e] : table) names.push_back(name);
  if (!n.is_string())
    w.fail(dotted, "must be " + choices(names) + " (got " + describe(n) + ")");
  const std::string s = n.as_string()->get();
  for (const auto& [name, e] : table)
    if (name == s) return e;
  w.fail(dotted, "must be " + choices(names) + " (got " + toml_string(s) + ")" +
                     suggest_word(s, names));
}

void set_field(Scene& sc, const std::string& dotted, const toml::node& n, const Where& w) {
  SystemSpec& sys = sc.system;
  InitialSpec& ini = sc.initial;
  if (dotted == "system.n") {
    sys.n = get_int(n, dotted, w);
  } else if (dotted == "system.packing_fraction") {
    sys.packing_fraction = get_double(n, dotted, w);
  } else if (dotted == "system.box") {
    const toml::array* a = n.as_array();
    if (!a || a->size() != 2 || !(*a)[0].is_number() || !(*a)[1].is_number()) {
      std::string got = describe(n);
      if (a) got = "an array of " + std::to_string(a->size()) + " element(s)";
      if (a && a->size() == 2) got = "[" + describe((*a)[0]) + ", " + describe((*a)[1]) + "]";
      w.fail(dotted, "must be an array of two numbers [Lx, Ly] (got " + got + ")");
    }
    sys.box = std::array<double, 2>{get_double((*a)[0], dotted, w),
                                    get_double((*a)[1], dotted, w)};
  } else if (dotted == "system.aspect_ratio_xy") {
    sys.aspect_ratio_xy = get_double(n, dotted, w);
  } else if (dotted == "system.asphericity") {
    sys.asphericity = get_double(n, dotted, w);
  } else if (dotted == "system.dispersity") {
    sys.dispersity = get_enum<Dispersity>(
        n, dotted, w,
        {{"monodisperse", Dispersity::Monodisperse}, {"bidisperse", Dispersity::Bidisperse}});
  } else if (dotted == "system.size_ratio") {
    sys.size_ratio = get_double(n, dotted, w);
  } else if (dotted == "system.seed") {
    const std::int64_t seed = get_int(n, dotted, w);
    if (seed < 0) w.fail(dotted, "must be >= 0 (got " + std::to_string(seed) + ")");
    sys.seed = static_cast<std::uint64_t>(seed);
  } else if (dotted == "initial.kind") {
    ini.kind = get_enum<InitialKind>(n, dotted, w, {std::begin(kInitialKinds), std::end(kInitialKinds)});
  } else if (dotted == "initial.file") {
    ini.file = get_string(n, dotted, w);
  } else if (dotted == "initial.frame") {
    ini.frame = get_int(n, dotted, w);
  } else if (dotted == "initial.max_attempts") {
    ini.max_attempts = get_int(n, dotted, w);
  } else if (dotted == "initial.rows") {
    ini.rows = get_int(n, dotted, w);
  } else if (dotted == "initial.columns") {
    ini.columns = get_int(n, dotted, w);
  } else if (dotted == "initial.displacement") {
    ini.displacement = get_bool(n, dotted, w);
  } else if (dotted == "physics.shear_rate") {
    sc.physics.shear_rate = get_double(n, dotted, w);
  } else if (dotted == "physics.contact") {
    std::vector<std::pair<std::string_view, ContactLaw>> laws;
    for (const ContactLaw c : kAllContactLaws) laws.emplace_back(to_string(c), c);
    sc.physics.contact = get_enum<ContactLaw>(n, dotted, w, laws);
  } else if (dotted == "physics.precision") {
    sc.physics.precision = get_enum<Precision>(
        n, dotted, w, {{"double", Precision::Double}, {"mixed", Precision::Mixed}});
  } else if (dotted == "integrator.method") {
    sc.integrator.method =
        get_enum<Method>(n, dotted, w,
                         {{"euler", Method::Euler}, {"heun", Method::Heun}, {"adaptive", Method::Adaptive}});
  } else if (dotted == "integrator.dt") {
    sc.integrator.dt = get_double(n, dotted, w);
  } else if (dotted == "integrator.tolerance") {
    sc.integrator.tolerance = get_double(n, dotted, w);
  } else if (dotted == "integrator.dt_min") {
    sc.integrator.dt_min = get_double(n, dotted, w);
  } else if (dotted == "integrator.dt_max") {
    sc.integrator.dt_max = get_double(n, dotted, w);
  } else if (dotted == "neighbor.skin") {
    sc.neighbor.skin = get_double(n, dotted, w);
  } else if (dotted == "run.strain") {
    sc.run.strain = get_double(n, dotted, w);
  } else if (dotted == "run.discard_strain") {
    sc.run.discard_strain = get_double(n, dotted, w);
  } else if (dotted == "run.checkpoint_every_strain") {
    sc.run.checkpoint_every_strain = get_double(n, dotted, w);
  } else if (dotted == "output.timeseries_every_strain") {
    sc.output.timeseries_every_strain = get_double(n, dotted, w);
  } else if (dotted == "output.trajectory_every_strain") {
    sc.output.trajectory_every_strain = get_double(n, dotted, w);
  } else if (dotted == "output.per_particle") {
    sc.output.per_particle = get_strings(n, dotted, w);
  } else if (dotted == "sample.observables") {
    sc.sample.observables = get_strings(n, dotted, w);
  } else if (dotted == "sample.every_strain") {
    sc.sample.every_strain = get_double(n, dotted, w);
  } else if (dotted == "sample.from_strain") {
    sc.sample.from_strain = get_double(n, dotted, w);
  } else if (dotted == "sample.bin_width") {
    sc.sample.bin_width = get_double(n, dotted, w);
  } else if (dotted == "sample.window") {
    sc.sample.window = get_double(n, dotted, w);
  } else if (dotted == "sample.strip_width") {
    sc.sample.strip_width = get_double(n, dotted, w);
  } else if (dotted == "sample.strain_window") {
    sc.sample.strain_window = get_double(n, dotted, w);
  } else if (dotted == "sample.grid") {
    sc.sample.grid = get_int(n, dotted, w);
  } else {
    // Unreachable: the schema and this function list the same keys.
    w.fail(dotted, "internal error: key has no field");
  }
}

// ------------------------------------------------------------ validation ---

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

void validate_impl(const Scene& sc, const Where& w) {
  auto finite = [&](const std::string& dotted, double x) {
    if (!std::isfinite(x)) w.fail(dotted, "must be finite (got " + toml_float(x) + ")");
  };
  auto greater = [&](const std::string& dotted, double x, double lo) {
    finite(dotted, x);
    if (!(x > lo))
      w.fail(dotted, "must be > " + shortest(lo) + " (got " + shortest(x) + ")");
  };
  auto at_least = [&](const std::string& dotted, double x, double lo) {
    finite(dotted, x);
    if (!(x >= lo))
      w.fail(dotted, "must be >= " + shortest(lo) + " (got " + shortest(x) + ")");
  };

  // [system]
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
    finite("system.packing_fraction", phi);
    if (!(phi > 0.0 && phi < 1.2))
      w.fail("system.packing_fraction", "must be in (0, 1.2) (got " + shortest(phi) + ")");
  }
  if (sys.box) {
    const auto& b = *sys.box;
    const std::string got = "[" + toml_float(b[0]) + ", " + toml_float(b[1]) + "]";
    if (!std::isfinite(b[0]) || !std::isfinite(b[1]))
      w.fail("system.box", "entries must be finite (got " + got + ")");
    if (!(b[0] > 0.0 && b[1] > 0.0))
      w.fail("system.box", "entries must be > 0 (got " + got + ")");
  }
  greater("system.aspect_ratio_xy", sys.aspect_ratio_xy, 0.0);
  at_least("system.asphericity", sys.asphericity, 0.0);
  at_least("system.size_ratio", sys.size_ratio, 1.0);
  if (sys.seed > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
    w.fail("system.seed", "must be <= 9223372036854775807, the largest TOML integer (got " +
                              std::to_string(sys.seed) + ")");
  }

  // [initial]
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

  // [physics]
  at_least("physics.shear_rate", sc.physics.shear_rate, 0.0);
  if (std::find(kAllContactLaws.begin(), kAllContactLaws.end(), sc.physics.contact) == kAllContactLaws.end())
    w.fail("physics.contact", "invalid value");
  if (sc.physics.precision != Precision::Double && sc.physics.precision != Precision::Mixed)
    w.fail("physics.precision", "invalid value");

  // [integrator]
  if (sc.integrator.method != Method::Euler && sc.integrator.method != Method::Heun &&
      sc.integrator.method != Method::Adaptive)
    w.fail("integrator.method", "invalid value");
  greater("integrator.dt", sc.integrator.dt, 0.0);
  {
    const IntegratorSpec& in = sc.integrator;
    const bool adaptive = in.method == Method::Adaptive;
    for (const char* key : {"integrator.tolerance", "integrator.dt_min", "integrator.dt_max"})
      if (!adaptive && w.given(key))
        w.fail(key, std::string("applies only to integrator.method = \"adaptive\" (method is \"") +
                        to_string(in.method) + "\")");
    greater("integrator.tolerance", in.tolerance, 0.0);
    greater("integrator.dt_min", in.dt_min, 0.0);
    greater("integrator.dt_max", in.dt_max, 0.0);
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

  // [neighbor]
  greater("neighbor.skin", sc.neighbor.skin, 0.0);

  // [run]
  const RunSpec& run = sc.run;
  greater("run.strain", run.strain, 0.0);
  at_least("run.discard_strain", run.discard_strain, 0.0);
  if (!(run.discard_strain < run.strain)) {
    const std::string at =
        w.given("run.discard_strain") || !w.given("run.strain") ? "run.discard_strain"
                                                                 : "run.strain";
    w.fail_at(at, "run.discard_strain",
              "must be < run.strain (got " + shortest(run.discard_strain) +
                  ", run.strain = " + shortest(run.strain) + ")");
  }
  greater("run.checkpoint_every_strain", run.checkpoint_every_strain, 0.0);

  // [output]
  const OutputSpec& out = sc.output;
  greater("output.timeseries_every_strain", out.timeseries_every_strain, 0.0);
  at_least("output.trajectory_every_strain", out.trajectory_every_strain, 0.0);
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

  // [sample]: the online analysis (host/analysis/analysis.hpp, docs/analysis.md).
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
  at_least("sample.every_strain", smp.every_strain, 0.0);
  if (smp.from_strain) {
    at_least("sample.from_strain", *smp.from_strain, 0.0);
    if (!(*smp.from_strain < run.strain)) {
      const std::string at =
          w.given("sample.from_strain") || !w.given("run.strain") ? "sample.from_strain" : "run.strain";
      w.fail_at(at, "sample.from_strain",
                "must be < run.strain (got " + shortest(*smp.from_strain) +
                    ", run.strain = " + shortest(run.strain) + ")");
    }
  }
  greater("sample.bin_width", smp.bin_width, 0.0);
  greater("sample.window", smp.window, 0.0);
  greater("sample.strip_width", smp.strip_width, 0.0);
  greater("sample.strain_window", smp.strain_window, 0.0);
  if (smp.grid < 1) w.fail("sample.grid", "must be >= 1 (got " + std::to_string(smp.grid) + ")");
  if (smp.grid > 4096) w.fail("sample.grid", "must be <= 4096 (got " + std::to_string(smp.grid) + ")");
}

}  // namespace

// ---------------------------------------------------------------- public ---

const char* to_string(Dispersity d) {
  switch (d) {
    case Dispersity::Monodisperse: return "monodisperse";
    case Dispersity::Bidisperse: return "bidisperse";
  }
  return "invalid";
}

// The law's own name (kernels/laws.hpp), so a new law needs no edit here.
const char* to_string(ContactLaw c) {
  for (const ContactLaw l : kAllContactLaws)
    if (l == c) return with_contact_law(c, [](auto law) { return decltype(law)::name; });
  return "invalid";
}

const char* to_string(Precision p) {
  switch (p) {
    case Precision::Double: return "double";
    case Precision::Mixed: return "mixed";
  }
  return "invalid";
}

const char* to_string(Method m) {
  switch (m) {
    case Method::Euler: return "euler";
    case Method::Heun: return "heun";
    case Method::Adaptive: return "adaptive";
  }
  return "invalid";
}

const char* to_string(InitialKind k) {
  for (const auto& [name, kind] : kInitialKinds)
    if (kind == k) return name.data();  // the literals are NUL-terminated
  return "invalid";
}

Scene parse_scene(const std::string& toml_text, const std::string& origin,
                  const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(std::string_view(toml_text), std::string_view(origin));
  } catch (const toml::parse_error& e) {
    const auto& src = e.source();
    std::string msg = location(origin, src.begin.line) + "TOML syntax error: " +
                      std::string(e.description());
    if (src.begin.column > 0) msg += " (column " + std::to_string(src.begin.column) + ")";
    throw InputError(msg);
  }

  Where where;
  where.origin = origin;
  std::map<std::string, Entry> entries;
  std::vector<std::unique_ptr<toml::table>> storage;
  collect_file_entries(root, where, entries);
  apply_overrides(overrides, where, entries, storage);

  // Convert in file order, overrides last, so the first bad key is reported.
  std::vector<std::pair<std::string, Entry>> ordered(entries.begin(), entries.end());
  std::stable_sort(ordered.begin(), ordered.end(),
                   [](const auto& a, const auto& b) { return a.second.order < b.second.order; });

  Scene scene;
  scene.source = origin;
  for (const auto& [dotted, entry] : ordered) set_field(scene, dotted, *entry.node, where);
  // The default packing fraction applies only when no box is given.
  if (entries.count("system.box") && !entries.count("system.packing_fraction"))
    scene.system.packing_fraction.reset();

  validate_impl(scene, where);
  return scene;
}

Scene load_scene(const std::string& path, const std::vector<std::string>& overrides) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const std::error_code ec(errno, std::generic_category());
    throw IoError("cannot read scene file '" + path + "': " + ec.message());
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw IoError("cannot read scene file '" + path + "': read failed");
  return parse_scene(text.str(), path, overrides);
}

void validate(const Scene& scene) {
  Where where;
  where.origin = scene.source;
  validate_impl(scene, where);
}

std::string default_scene_toml() {
  return R"(# spheroshear built-in default scene (docs/scene.md).
# Units: 2 R_s = 1 (length), k_e = 1 (energy), k_d * area = 1, t0 = 1 (time).

[system]
n = 512                      # number of spherocylinders (even: half big, half small)
packing_fraction = 0.85      # phi; the box is square (aspect_ratio_xy = 1)
aspect_ratio_xy = 1.0        # Lx / Ly
asphericity = 4.0            # alpha = A / R (spine half-length over cap radius)
dispersity = "bidisperse"    # equal numbers of big and small particles
size_ratio = 1.4             # R_b / R_s
seed = 1                     # random initial configuration

[initial]
kind = "random"              # random placement without spine-spine crossings
max_attempts = 1000000       # tries per particle before giving up

[physics]
shear_rate = 2e-3            # gamma dot, in 1/t0 (the paper: 1e-5 .. 1e-6, for production)
contact = "harmonic"         # F = (k_e / d) (1 - r / d)

[integrator]
method = "heun"              # two-stage Heun
dt = 0.02                    # step, in t0

[neighbor]
skin = 0.3                   # Verlet skin on the spine-spine distance

[run]
strain = 20.0                # total strain gamma of the run
discard_strain = 4.0         # transient left out of the averages
checkpoint_every_strain = 1.0

[output]
timeseries_every_strain = 0.02
trajectory_every_strain = 0.5
per_particle = []            # any of "force", "torque", "velocity", "angular_velocity"

[sample]
observables = []             # online analysis into RUN_DIR/analysis (docs/analysis.md); [] = none
)";
}

namespace {
constexpr std::string_view kSourcePrefix = "# Source: ";
}  // namespace

std::string resolved_source(const std::string& resolved_toml) {
  std::istringstream in(resolved_toml);
  std::string line;
  for (int k = 0; k < 3 && std::getline(in, line); ++k)
    if (line.starts_with(kSourcePrefix)) return line.substr(kSourcePrefix.size());
  return "";
}

std::string to_toml(const Scene& sc) {
  std::string src;
  // The file name goes into a comment: no control characters, and UTF-8 only
  // (a file name need not be either).
  const bool utf8 = valid_utf8(sc.source);
  for (const char c : sc.source) {
    const auto u = static_cast<unsigned char>(c);
    src += (u < 0x20 || u == 0x7f || (!utf8 && u >= 0x80)) ? '?' : c;
  }
  std::ostringstream o;
  o << "# spheroshear resolved scene: every key with its value, defaults included.\n"
    << kSourcePrefix << src << "\n"
    << "# Units: 2 R_s = 1, k_e = 1, k_d * area = 1, t0 = 1 (docs/scene.md).\n";
  const SystemSpec& sys = sc.system;
  o << "\n[system]\n"
    << "n = " << sys.n << "\n";
  if (sys.box) {
    o << "box = [" << toml_float((*sys.box)[0]) << ", " << toml_float((*sys.box)[1]) << "]\n"
      << "aspect_ratio_xy = " << toml_float(sys.aspect_ratio_xy)
      << "  # not used: the box is given\n";
  } else {
    if (sys.packing_fraction)
      o << "packing_fraction = " << toml_float(*sys.packing_fraction) << "\n";
    o << "aspect_ratio_xy = " << toml_float(sys.aspect_ratio_xy);
    // Ordered starts take Lx/Ly from their arrangement; the aspect only picks
    // the lattice when neither rows nor columns is given.
    const InitialSpec& ini = sc.initial;
    const bool picks_lattice = is_lattice(ini.kind) && !ini.rows && !ini.columns;
    if (is_bidisperse_ordered(ini.kind) || (is_lattice(ini.kind) && !picks_lattice))
      o << "  # not used: the arrangement sets Lx / Ly";
    o << "\n";
  }
  o << "asphericity = " << toml_float(sys.asphericity) << "\n"
    << "dispersity = " << toml_string(to_string(sys.dispersity)) << "\n"
    << "size_ratio = " << toml_float(sys.size_ratio) << "\n"
    << "seed = " << sys.seed << "\n";

  const InitialSpec& ini = sc.initial;
  o << "\n[initial]\n"
    << "kind = " << toml_string(to_string(ini.kind)) << "\n"
    << "file = " << toml_string(ini.file) << "\n"
    << "frame = " << ini.frame << "\n"
    << "max_attempts = " << ini.max_attempts << "\n";
  // Unset dimensions are derived from system.n (docs/initial.md).
  if (ini.rows) o << "rows = " << *ini.rows << "\n";
  if (ini.columns) o << "columns = " << *ini.columns << "\n";
  o << "displacement = " << (ini.displacement ? "true" : "false") << "\n";

  o << "\n[physics]\n"
    << "shear_rate = " << toml_float(sc.physics.shear_rate) << "\n"
    << "contact = " << toml_string(to_string(sc.physics.contact)) << "\n"
    << "precision = " << toml_string(to_string(sc.physics.precision)) << "\n";

  o << "\n[integrator]\n"
    << "method = " << toml_string(to_string(sc.integrator.method)) << "\n"
    << "dt = " << toml_float(sc.integrator.dt) << "\n";
  if (sc.integrator.method == Method::Adaptive)
    o << "tolerance = " << toml_float(sc.integrator.tolerance) << "\n"
      << "dt_min = " << toml_float(sc.integrator.dt_min) << "\n"
      << "dt_max = " << toml_float(sc.integrator.dt_max) << "\n";

  o << "\n[neighbor]\n"
    << "skin = " << toml_float(sc.neighbor.skin) << "\n";

  o << "\n[run]\n"
    << "strain = " << toml_float(sc.run.strain) << "\n"
    << "discard_strain = " << toml_float(sc.run.discard_strain) << "\n"
    << "checkpoint_every_strain = " << toml_float(sc.run.checkpoint_every_strain) << "\n";

  o << "\n[output]\n"
    << "timeseries_every_strain = " << toml_float(sc.output.timeseries_every_strain) << "\n"
    << "trajectory_every_strain = " << toml_float(sc.output.trajectory_every_strain) << "\n"
    << "per_particle = [";
  for (std::size_t i = 0; i < sc.output.per_particle.size(); ++i)
    o << (i ? ", " : "") << toml_string(sc.output.per_particle[i]);
  o << "]\n";

  const SampleSpec& smp = sc.sample;
  o << "\n[sample]\n"
    << "observables = [";
  for (std::size_t i = 0; i < smp.observables.size(); ++i)
    o << (i ? ", " : "") << toml_string(smp.observables[i]);
  o << "]\n"
    << "every_strain = " << toml_float(smp.every_strain) << "\n";
  // Unset: run.discard_strain (sample_analysis_options in host/analysis/analysis.hpp).
  if (smp.from_strain) o << "from_strain = " << toml_float(*smp.from_strain) << "\n";
  o << "bin_width = " << toml_float(smp.bin_width) << "\n"
    << "window = " << toml_float(smp.window) << "\n"
    << "strip_width = " << toml_float(smp.strip_width) << "\n"
    << "strain_window = " << toml_float(smp.strain_window) << "\n"
    << "grid = " << smp.grid << "\n";
  return o.str();
}

}  // namespace spheroshear
