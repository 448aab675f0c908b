// Scene parsing and the --set overrides (docs/scene.md). See
// host/scene/scene.hpp for the interface; validation is scene_validate.cpp,
// the resolved writer scene_write.cpp.
//
// Flow of parse_scene():
//   1. toml++ parses the text (syntax errors -> InputError with the line);
//   2. the tree is checked against the schema below (unknown sections/keys,
//      with a "did you mean" suggestion) and every known key is recorded as an
//      Entry: its node and its line;
//   3. the --set overrides are parsed and replace entries (they are located as
//      "--set section.key" in messages);
//   4. each entry is converted into its Scene field (type errors);
//   5. validate_scene() checks ranges and consistency (value errors).
// All messages have the form  "<where>: <section.key>: <what is wrong>".

#include "host/scene/scene.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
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
#include "host/scene/scene_detail.hpp"
#include "host/scene/toml_format.hpp"

namespace spheroshear {

namespace {

using namespace scene_detail;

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
}  // namespace

std::string scene_detail::location(const std::string& origin, std::size_t line) {
  std::string p = origin;
  if (line > 0) p += origin.empty() ? "line " + std::to_string(line) : ":" + std::to_string(line);
  if (!p.empty()) p += ": ";
  return p;
}

std::string scene_detail::suggest_word(std::string_view word, const std::vector<std::string_view>& names) {
  Suggester s{word};
  for (const auto n : names) s.offer(n, toml_string(n));
  return s.hint();
}

std::string scene_detail::choices(const std::vector<std::string_view>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i) out += i + 1 == names.size() ? " or " : ", ";
    out += toml_string(names[i]);
  }
  return out;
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

  scene_detail::validate_scene(scene, where);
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
  scene_detail::validate_scene(scene, where);
}

}  // namespace spheroshear
