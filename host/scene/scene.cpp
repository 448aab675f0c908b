// Scene parsing and the --set overrides (docs/scene.md). See
// host/scene/scene.hpp for the interface; the keys are declared in
// schema.cpp, validation is scene_validate.cpp, the resolved writer
// scene_write.cpp.
//
// Flow of parse_scene():
//   1. toml++ parses the text (syntax errors -> InputError with the line);
//   2. the tree is checked against the declared keys (unknown sections/keys,
//      with a "did you mean" suggestion) and every known key is recorded as an
//      Entry: its node and its line;
//   3. the --set overrides are parsed and replace entries (they are located as
//      "--set section.key" in messages);
//   4. each entry is converted into its Scene field, by the field's type
//      (type errors);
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
#include <span>
#include <sstream>
#include <string_view>
#include <system_error>
#include <utility>
#include <variant>

#include "host/base/errors.hpp"
#include "host/scene/scene_detail.hpp"
#include "host/scene/schema.hpp"
#include "host/scene/toml_format.hpp"

namespace spheroshear {

namespace {

using namespace scene_detail;

// ------------------------------------------------------------- the keys ---

bool is_section(std::string_view name) {
  const auto& s = scene_sections();
  return std::find(s.begin(), s.end(), name) != s.end();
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
  for (const SceneKey& k : scene_keys()) s.offer(k.name, std::string(k.dotted), k.section == section ? 0 : 1);
  return s.hint();
}

std::string suggest_section(std::string_view name) {
  Suggester s{name};
  for (const std::string_view sec : scene_sections()) s.offer(sec, std::string("[").append(sec) + "]");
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
    if (!is_section(name)) {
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
      if (!find_scene_key(dotted)) {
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
  for (const ExclusiveKeys& x : kExclusiveKeys) {
    const std::string a(x.first), b(x.second);
    if (!entries.count(a) || !entries.count(b)) continue;
    const std::size_t la = where.lines[a], lb = where.lines[b];
    const bool b_later = lb >= la;
    where.fail(b_later ? b : a, "cannot be given together with " + (b_later ? a : b) + " (line " +
                                    std::to_string(b_later ? la : lb) + "): " + std::string(x.advice));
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
    if (!is_section(section)) {
      throw InputError("--set " + dotted + ": unknown section [" + section + "]" +
                       suggest_section(section));
    }
    if (!find_scene_key(dotted))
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
    for (const ExclusiveKeys& x : kExclusiveKeys) {
      const std::string_view other = dotted == x.first ? x.second : dotted == x.second ? x.first : "";
      if (other.empty()) continue;
      entries.erase(std::string(other));
      where.lines.erase(std::string(other));
      where.overridden.erase(std::string(other));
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

std::size_t get_choice(const toml::node& n, const std::string& dotted, const Where& w,
                       std::span<const std::string_view> names) {
  const std::vector<std::string_view> list(names.begin(), names.end());
  if (!n.is_string())
    w.fail(dotted, "must be " + choices(list) + " (got " + describe(n) + ")");
  const std::string s = n.as_string()->get();
  for (std::size_t i = 0; i < list.size(); ++i)
    if (list[i] == s) return i;
  w.fail(dotted, "must be " + choices(list) + " (got " + toml_string(s) + ")" + suggest_word(s, list));
}

std::array<double, 2> get_pair(const toml::node& n, const SceneKey& k, const std::string& dotted,
                               const Where& w) {
  const toml::array* a = n.as_array();
  if (!a || a->size() != 2 || !(*a)[0].is_number() || !(*a)[1].is_number()) {
    std::string got = describe(n);
    if (a) got = "an array of " + std::to_string(a->size()) + " element(s)";
    if (a && a->size() == 2) got = "[" + describe((*a)[0]) + ", " + describe((*a)[1]) + "]";
    w.fail(dotted, "must be an array of two numbers " + std::string(k.form) + " (got " + got + ")");
  }
  return {get_double((*a)[0], dotted, w), get_double((*a)[1], dotted, w)};
}

// The entry's value into the key's field, by the field's type.
void set_field(Scene& sc, const SceneKey& k, const toml::node& n, const Where& w) {
  const std::string dotted(k.dotted);
  std::visit(Overloaded{[&](SceneField<std::int64_t> f) { f(sc) = get_int(n, dotted, w); },
                        [&](SceneField<std::optional<std::int64_t>> f) { f(sc) = get_int(n, dotted, w); },
                        [&](SceneField<std::uint64_t> f) {
                          const std::int64_t v = get_int(n, dotted, w);
                          if (v < 0) w.fail(dotted, "must be >= 0 (got " + std::to_string(v) + ")");
                          f(sc) = static_cast<std::uint64_t>(v);
                        },
                        [&](SceneField<double> f) { f(sc) = get_double(n, dotted, w); },
                        [&](SceneField<std::optional<double>> f) { f(sc) = get_double(n, dotted, w); },
                        [&](SceneField<std::optional<std::array<double, 2>>> f) {
                          f(sc) = get_pair(n, k, dotted, w);
                        },
                        [&](SceneField<bool> f) { f(sc) = get_bool(n, dotted, w); },
                        [&](SceneField<std::string> f) { f(sc) = get_string(n, dotted, w); },
                        [&](SceneField<std::vector<std::string>> f) { f(sc) = get_strings(n, dotted, w); },
                        [&](const ChoiceField& c) { c.set(sc, get_choice(n, dotted, w, c.names)); }},
             k.field);
}

// Unsets an optional field (the default of a key that another excludes).
void reset_field(Scene& sc, const SceneKey& k) {
  std::visit(Overloaded{[&](SceneField<std::optional<std::int64_t>> f) { f(sc).reset(); },
                        [&](SceneField<std::optional<double>> f) { f(sc).reset(); },
                        [&](SceneField<std::optional<std::array<double, 2>>> f) { f(sc).reset(); },
                        [&](const auto&) {
                          throw std::logic_error(std::string(k.dotted) + ": an excluded key must be optional");
                        }},
             k.field);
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
  for (const auto& [dotted, entry] : ordered) set_field(scene, *find_scene_key(dotted), *entry.node, where);
  // The default of a key applies only when the key that excludes it is not given.
  for (const ExclusiveKeys& x : kExclusiveKeys) {
    const bool first = entries.count(std::string(x.first)) > 0, second = entries.count(std::string(x.second)) > 0;
    if (first != second) reset_field(scene, *find_scene_key(first ? x.second : x.first));
  }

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
