// Parameter sweeps: expansion of a sweep file into run directories and the
// hand-over to Snakemake (host/app/sweep.hpp, docs/operations.md "Sweeps").
//
// Expansion reuses the --set mechanism of parse_scene(): an inline base
// becomes overrides applied to an empty scene, a base file is parsed as it
// is, and each grid point adds its swept values as overrides. Messages that
// parse_scene() addresses to "--set KEY" are re-addressed to the line of the
// sweep file that gave KEY.
#include "host/app/sweep.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <system_error>
#include <thread>
#include <tuple>

#include "host/base/errors.hpp"
#include "host/base/files.hpp"
#include "host/app/install_paths.hpp"
#include "host/scene/scene.hpp"
#include "host/scene/toml_format.hpp"

namespace spheroshear {

namespace fs = std::filesystem;

namespace {

// ----------------------------------------------------------- formatting ---

// TOML floats and strings: host/scene/toml_format.hpp (floats with
// to_chars' exponent, as sweep.json has always held them).

std::string toml_text(const toml::node& n);

std::string toml_key(std::string_view k) {
  const bool bare = !k.empty() && std::all_of(k.begin(), k.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
  return bare ? std::string(k) : toml_string(k);
}

// The node as TOML value text, as --set would be given it.
std::string toml_text(const toml::node& n) {
  if (auto v = n.as_string()) return toml_string(v->get());
  if (auto v = n.as_integer()) return std::to_string(v->get());
  if (auto v = n.as_floating_point()) return toml_float_to_chars_exponent(v->get());
  if (auto v = n.as_boolean()) return v->get() ? "true" : "false";
  if (auto a = n.as_array()) {
    std::string s = "[";
    for (std::size_t i = 0; i < a->size(); ++i) s += (i ? ", " : "") + toml_text(*a->get(i));
    return s + "]";
  }
  if (auto t = n.as_table()) {
    std::string s = "{";
    bool first = true;
    for (auto&& [k, v] : *t) {
      s += (first ? " " : ", ") + toml_key(k.str()) + " = " + toml_text(v);
      first = false;
    }
    return s + (first ? "}" : " }");
  }
  std::ostringstream o;  // dates and times
  n.visit([&](auto&& x) { o << x; });
  return o.str();
}

// The value for a run's name: strings as they are, numbers in their
// shortest form ("1e-05", "0.8"), arrays joined with 'x' ("40x40").
std::string label_text(const toml::node& n) {
  if (auto v = n.as_string()) return v->get();
  if (auto v = n.as_floating_point()) return shortest(v->get());
  if (auto a = n.as_array()) {
    std::string s;
    for (std::size_t i = 0; i < a->size(); ++i) s += (i ? "x" : "") + label_text(*a->get(i));
    return s;
  }
  return toml_text(n);
}

nlohmann::ordered_json json_of(const toml::node& n) {
  if (auto v = n.as_string()) return v->get();
  if (auto v = n.as_integer()) return v->get();
  if (auto v = n.as_floating_point()) {
    if (std::isfinite(v->get())) return v->get();
    return toml_float(v->get());
  }
  if (auto v = n.as_boolean()) return v->get();
  return toml_text(n);
}

std::string describe(const toml::node& n) {
  if (n.is_string()) return "string " + toml_text(n);
  if (n.is_integer()) return "integer " + toml_text(n);
  if (n.is_floating_point()) return "float " + toml_text(n);
  if (n.is_boolean()) return "boolean " + toml_text(n);
  if (n.is_array()) return "an array";
  if (n.is_table()) return "a table";
  return "a date or time";
}

// "file:line: " (or "file: " without a line).
std::string at(const std::string& origin, std::size_t line) {
  return origin + (line > 0 ? ":" + std::to_string(line) : "") + ": ";
}

std::size_t line_of(const toml::key& k, const toml::node& v) {
  return k.source().begin.line > 0 ? k.source().begin.line : v.source().begin.line;
}

// ------------------------------------------------------------ expansion ---

// Where a key given to parse_scene() as an override came from.
struct KeyOrigin {
  std::string label;  // `base.system.n` or `sweep "physics.shear_rate" = 1e-05`
  std::size_t line = 0;
};

// Re-addresses a parse_scene() message "--set KEY: rest" to the sweep file.
std::string readdress(const std::string& msg, const std::string& origin,
                      const std::map<std::string, KeyOrigin>& keys, const std::string& run) {
  const std::string tag = "--set ";
  if (msg.rfind(tag, 0) != 0) return msg;
  const auto colon = msg.find(": ", tag.size());
  const std::string key = msg.substr(tag.size(), colon == std::string::npos ? std::string::npos : colon - tag.size());
  const auto it = keys.find(key);
  if (it == keys.end()) return origin + ": " + msg.substr(tag.size());
  const std::string rest = colon == std::string::npos ? "invalid" : msg.substr(colon + 2);
  return at(origin, it->second.line) + it->second.label + ": " + rest + run;
}

struct Leaf {
  std::string key;
  const toml::node* node;  // the array of values
  std::size_t line, column;
};

// The [sweep] table's arrays under their dotted keys: "system.seed" = [...]
// and [sweep.system] seed = [...] (or system.seed = [...]) are the same key.
void collect_leaves(const toml::table& t, const std::string& prefix, std::vector<Leaf>& out,
                    const std::string& origin) {
  for (auto&& [k, v] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const toml::table* sub = v.as_table()) {
      if (sub->empty())
        throw InputError(at(origin, line_of(k, v)) + "sweep \"" + key + "\": an empty table; give " +
                         "an array of values, e.g. \"system.seed\" = [1, 2, 3]");
      collect_leaves(*sub, key, out, origin);
      continue;
    }
    const toml::source_position p = v.source().begin;
    out.push_back({key, &v, p.line > 0 ? p.line : line_of(k, v), p.column});
  }
}

std::string read_text(const fs::path& p, bool& ok) {
  std::ifstream in(p, std::ios::binary);
  ok = static_cast<bool>(in);
  std::ostringstream s;
  if (ok) s << in.rdbuf();
  return s.str();
}

}  // namespace

std::string sanitize_label(const std::string& text) {
  std::string s;
  for (const char c : text) {
    const bool keep = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '+' || c == '-';
    s += keep ? c : '_';
  }
  if (s.empty()) s = "_";
  if (s[0] == '.') s[0] = '_';
  return s;
}

std::string run_name(const std::vector<std::string>& keys, const std::vector<SweepParam>& params) {
  auto last = [](const std::string& k) {
    const auto d = k.rfind('.');
    return d == std::string::npos ? k : k.substr(d + 1);
  };
  std::string name;
  for (std::size_t i = 0; i < params.size(); ++i) {
    const std::string short_key = last(params[i].key);
    bool shared = false;
    for (const std::string& k : keys) shared |= k != params[i].key && last(k) == short_key;
    if (i) name += ',';
    name += sanitize_label(shared ? params[i].key : short_key);
    name += '=';
    name += params[i].label;
  }
  return name;
}

namespace {

// The base scene of a sweep file: a file, or inline tables turned into
// overrides (in file order, so the first bad key is the first reported).
struct BaseScene {
  std::string path;  // the scene file, when `base` names one
  std::string text, origin;
  std::vector<std::string> overrides;
  std::map<std::string, KeyOrigin> origins;
};

BaseScene read_base(const toml::node* base, std::size_t base_line, const std::string& origin,
                    const std::string& base_dir) {
  BaseScene b;
  b.origin = origin;
  if (base && base->is_string()) {
    fs::path p = base->as_string()->get();
    if (p.is_relative()) p = fs::path(base_dir) / p;
    b.path = p.lexically_normal().string();
    bool ok = false;
    b.text = read_text(b.path, ok);
    if (!ok) {
      const std::error_code ec(errno, std::generic_category());
      throw InputError(at(origin, base_line) + "base: cannot read scene file '" + b.path + "': " + ec.message());
    }
    b.origin = b.path;
  } else if (base && base->is_table()) {
    std::size_t box_line = 0, phi_line = 0;
    for (auto&& [sk, sv] : *base->as_table()) {
      const std::string section(sk.str());
      const toml::table* sec = sv.as_table();
      if (!sec) {  // base.n = ...: let parse_scene suggest the section
        b.overrides.push_back(section + "=" + toml_text(sv));
        b.origins[section] = {"base." + section, line_of(sk, sv)};
        continue;
      }
      for (auto&& [k, v] : *sec) {
        const std::string dotted = section + "." + std::string(k.str());
        b.overrides.push_back(dotted + "=" + toml_text(v));
        b.origins[dotted] = {"base." + dotted, line_of(k, v)};
        if (dotted == "system.box") box_line = line_of(k, v);
        if (dotted == "system.packing_fraction") phi_line = line_of(k, v);
      }
    }
    if (box_line && phi_line)  // overrides replace each other; a file may not give both
      throw InputError(at(origin, std::max(box_line, phi_line)) +
                       (box_line > phi_line ? "base.system.box: cannot be given together with base.system.packing_fraction"
                                            : "base.system.packing_fraction: cannot be given together with base.system.box") +
                       " (line " + std::to_string(std::min(box_line, phi_line)) +
                       "): give either the packing fraction or the box, not both");
    // Overrides in file order, so the first bad key is the first reported.
    std::sort(b.overrides.begin(), b.overrides.end(), [&](const std::string& x, const std::string& y) {
      return b.origins[x.substr(0, x.find('='))].line < b.origins[y.substr(0, y.find('='))].line;
    });
  } else if (base) {
    throw InputError(at(origin, base_line) + "base: must be a scene file name (a string) or [base.<section>] " +
                     "tables of scene keys (got " + describe(*base) + ")");
  }
  return b;
}

// The swept keys of [sweep] in file order (into `keys`), and one list of
// parameters per key.
std::vector<std::vector<SweepParam>> read_swept(const toml::node* sweep, std::size_t sweep_line,
                                                const std::string& origin, std::vector<std::string>& keys) {
  if (!sweep)
    throw InputError(origin + ": [sweep]: missing; list scene keys with arrays of values, e.g.\n"
                     "  [sweep]\n  \"system.packing_fraction\" = [0.80, 0.85]\n  \"system.seed\" = [1, 2, 3]");
  if (!sweep->is_table())
    throw InputError(at(origin, sweep_line) + "sweep: must be a table ([sweep]) of scene keys with arrays of " +
                     "values (got " + describe(*sweep) + ")");
  std::vector<Leaf> leaves;
  collect_leaves(*sweep->as_table(), "", leaves, origin);
  if (leaves.empty())
    throw InputError(at(origin, sweep_line) + "[sweep]: no keys; list scene keys with arrays of values, e.g. " +
                     "\"system.seed\" = [1, 2, 3]");
  std::sort(leaves.begin(), leaves.end(),
            [](const Leaf& a, const Leaf& b) { return std::tie(a.line, a.column) < std::tie(b.line, b.column); });

  // One list of parameters per key.
  std::vector<std::vector<SweepParam>> values;
  std::map<std::string, std::size_t> key_line;
  for (const Leaf& leaf : leaves) {
    const std::string where = "sweep \"" + leaf.key + "\"";
    const toml::array* a = leaf.node->as_array();
    if (!a)
      throw InputError(at(origin, leaf.line) + where + ": must be an array of the values to sweep, e.g. [" +
                       toml_text(*leaf.node) + ", ...] (got " + describe(*leaf.node) + ")");
    if (a->empty()) throw InputError(at(origin, leaf.line) + where + ": must list at least one value (got [])");
    std::vector<SweepParam> list;
    std::map<std::string, std::size_t> seen;  // label -> line
    for (const toml::node& el : *a) {
      SweepParam p;
      p.key = leaf.key;
      p.toml_value = toml_text(el);
      p.label = sanitize_label(label_text(el));
      p.json_value = json_of(el).dump();
      p.line = el.source().begin.line > 0 ? el.source().begin.line : leaf.line;
      const auto [it, fresh] = seen.emplace(p.label, p.line);
      if (!fresh) {
        throw InputError(at(origin, p.line) + where + ": " + p.toml_value +
                         " gives the run-name value \"" + p.label + "\" already given on line " +
                         std::to_string(it->second) + "; list each value once");
      }
      list.push_back(p);
    }
    key_line[leaf.key] = leaf.line;
    keys.push_back(leaf.key);
    values.push_back(std::move(list));
  }
  if (key_line.count("system.box") && key_line.count("system.packing_fraction")) {
    const std::size_t lb = key_line["system.box"], lp = key_line["system.packing_fraction"];
    throw InputError(at(origin, std::max(lb, lp)) + "sweep \"" +
                     (lb > lp ? "system.box" : "system.packing_fraction") + "\": cannot be swept together with " +
                     (lb > lp ? "system.packing_fraction" : "system.box") + " (line " +
                     std::to_string(std::min(lb, lp)) + "): they replace each other; sweep one of them");
  }

  return values;
}

// The runs of the grid: first key slowest, like nested loops in file order.
void expand_grid(const BaseScene& base, const std::vector<std::vector<SweepParam>>& values,
                 const std::string& origin, SweepPlan& plan) {
  std::vector<std::size_t> index(values.size(), 0);
  std::map<std::string, std::size_t> names;
  for (;;) {
    SweepRun run;
    std::vector<std::string> overrides = base.overrides;
    std::map<std::string, KeyOrigin> run_origins = base.origins;
    for (std::size_t k = 0; k < values.size(); ++k) {
      const SweepParam& p = values[k][index[k]];
      run.params.push_back(p);
      overrides.push_back(p.key + "=" + p.toml_value);
      run_origins[p.key] = {"sweep \"" + p.key + "\" = " + p.toml_value, p.line};
    }
    run.name = run_name(plan.keys, run.params);
    if (run.name.size() > 200)
      throw InputError(origin + ": run name '" + run.name + "' is longer than 200 characters; sweep fewer keys " +
                       "or shorter values");
    const std::string in_run = values.size() > 1 ? " (run " + run.name + ")" : "";
    try {
      Scene scene = parse_scene(base.text, base.origin, overrides);
      // The path the Snakefile runs it from, so the run's own rewrite of
      // scene.toml is the same text.
      scene.source = "runs/" + run.name + "/scene.toml";
      run.scene_toml = to_toml(scene);
    } catch (const InputError& e) {
      throw InputError(readdress(e.what(), origin, run_origins, in_run));
    }
    const auto [it, fresh] = names.emplace(run.name, plan.runs.size());
    if (!fresh)
      throw InputError(origin + ": two grid points give the same run name '" + run.name +
                       "'; make the swept values distinguishable");
    plan.runs.push_back(std::move(run));
    std::size_t k = values.size();
    while (k > 0 && ++index[k - 1] == values[k - 1].size()) index[--k] = 0;
    if (k == 0) break;
  }
}

}  // namespace

SweepPlan parse_sweep(const std::string& text, const std::string& origin, const std::string& base_dir) {
  toml::table root;
  try {
    root = toml::parse(std::string_view(text), std::string_view(origin));
  } catch (const toml::parse_error& e) {
    throw InputError(at(origin, e.source().begin.line) + "TOML syntax error: " + std::string(e.description()));
  }
  SweepPlan plan;
  plan.source = origin;

  const toml::node* base = nullptr;
  const toml::node* sweep = nullptr;
  std::size_t base_line = 0, sweep_line = 0;
  for (auto&& [k, v] : root) {
    const std::string name(k.str());
    if (name == "base") {
      base = &v;
      base_line = line_of(k, v);
    } else if (name == "sweep") {
      sweep = &v;
      sweep_line = line_of(k, v);
    } else {
      throw InputError(at(origin, line_of(k, v)) + name +
                       ": unknown key; a sweep file has `base` (a scene file name, or [base.<section>] tables "
                       "of scene keys) and [sweep] (scene keys with arrays of values)");
    }
  }

  const BaseScene base_scene = read_base(base, base_line, origin, base_dir);
  plan.base = base_scene.path;
  const std::vector<std::vector<SweepParam>> values = read_swept(sweep, sweep_line, origin, plan.keys);
  expand_grid(base_scene, values, origin, plan);
  return plan;
}

SweepPlan load_sweep(const std::string& path) {
  bool ok = false;
  const std::string text = read_text(path, ok);
  if (!ok) {
    const std::error_code ec(errno, std::generic_category());
    throw IoError("cannot read sweep file '" + path + "': " + ec.message());
  }
  return parse_sweep(text, path, fs::path(path).parent_path().string());
}

// ------------------------------------------------------------ directory ---

bool same_scene_text(const std::string& a, const std::string& b, std::string* difference) {
  auto lines = [](const std::string& s) {
    std::vector<std::pair<std::size_t, std::string>> out;
    std::istringstream in(s);
    std::string line;
    for (std::size_t n = 1; std::getline(in, line); ++n) {
      while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
      const auto first = line.find_first_not_of(" \t");
      if (first == std::string::npos || line[first] == '#') continue;
      out.emplace_back(n, line);
    }
    return out;
  };
  const auto la = lines(a), lb = lines(b);
  for (std::size_t i = 0; i < std::max(la.size(), lb.size()); ++i) {
    if (i < la.size() && i < lb.size() && la[i].second == lb[i].second) continue;
    if (difference) {
      const std::string x = i < la.size() ? "`" + la[i].second + "`" : "(end of file)";
      const std::string y = i < lb.size() ? "`" + lb[i].second + "`" : "(end of file)";
      *difference = "line " + std::to_string(i < la.size() ? la[i].first : la.empty() ? 0 : la.back().first + 1) +
                    ": " + x + " there, " + y + " in the sweep";
    }
    return false;
  }
  return true;
}

namespace {

// Whether scene text `want` is scene text `have` with a larger run.strain
// and nothing else changed.
bool raises_strain_only(const std::string& have, const std::string& want, const std::string& origin) {
  Scene a, b;
  try {
    a = parse_scene(have, origin);
    b = parse_scene(want, origin);
  } catch (const InputError&) {
    return false;
  }
  if (!(b.run.strain > a.run.strain)) return false;
  a.run.strain = b.run.strain;
  return same_scene_text(to_toml(a), to_toml(b), nullptr);
}


}  // namespace

SweepPrepared prepare_sweep_dir(const SweepPlan& plan, const std::string& dir_s, const std::string& binary,
                                const std::string& scripts_dir) {
  const fs::path dir = dir_s;
  const fs::path runs = dir / "runs";
  SweepPrepared res;
  // Check everything before writing anything.
  std::vector<std::string> problems;
  std::set<std::string> ours, extend;
  for (const SweepRun& r : plan.runs) {
    ours.insert(r.name);
    const fs::path d = runs / r.name;
    const fs::path scene = d / "scene.toml";
    std::error_code ec;
    if (fs::exists(scene, ec)) {
      bool ok = false;
      const std::string have = read_text(scene, ok);
      if (!ok) throw IoError("cannot read " + scene.string());
      std::string diff;
      if (!same_scene_text(have, r.scene_toml, &diff)) {
        if (raises_strain_only(have, r.scene_toml, scene.string()))
          extend.insert(r.name);
        else
          problems.push_back(scene.string() + ": " + diff);
      }
    } else if (fs::exists(d, ec) && !fs::is_empty(d, ec)) {
      problems.push_back(d.string() + ": holds files but no scene.toml");
    }
  }
  if (!problems.empty()) {
    std::string msg = plan.source + ": " + std::to_string(problems.size()) + " of " +
                      std::to_string(plan.runs.size()) + " run directories in " + runs.string() +
                      " hold a different scene than this sweep asks for; refusing to mix results:";
    for (std::size_t i = 0; i < problems.size() && i < 5; ++i) msg += "\n  " + problems[i];
    if (problems.size() > 5) msg += "\n  ... and " + std::to_string(problems.size() - 5) + " more";
    msg += "\nuse another --out directory, or remove those run directories to recompute them";
    throw InputError(msg);
  }
  std::error_code ec;
  if (fs::is_directory(runs, ec))
    for (const auto& e : fs::directory_iterator(runs))
      if (e.is_directory() && !ours.count(e.path().filename().string()))
        res.foreign.push_back(e.path().filename().string());
  std::sort(res.foreign.begin(), res.foreign.end());

  for (const SweepRun& r : plan.runs) {
    const fs::path d = runs / r.name;
    if (extend.count(r.name)) {
      write_text_atomic(d / "scene.toml", r.scene_toml);
      ++res.extended;
      continue;
    }
    if (fs::exists(d / "scene.toml")) {
      ++res.unchanged;
      continue;
    }
    fs::create_directories(d, ec);
    if (ec) throw IoError("cannot create " + d.string() + ": " + ec.message());
    write_text_atomic(d / "scene.toml", r.scene_toml);
    ++res.created;
  }

  // The Snakemake config; rewritten only when it changes.
  nlohmann::ordered_json cfg;
  cfg["spheroshear"] = binary;
  cfg["python"] = "/usr/bin/python3";
  cfg["scripts"] = scripts_dir;
  cfg["sweep_file"] = fs::absolute(plan.source).lexically_normal().string();
  cfg["base"] = plan.base.empty() ? "" : fs::absolute(plan.base).lexically_normal().string();
  cfg["keys"] = plan.keys;
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const SweepRun& r : plan.runs) {
    nlohmann::ordered_json j;
    j["name"] = r.name;
    nlohmann::ordered_json params;
    for (const SweepParam& p : r.params) params[p.key] = nlohmann::ordered_json::parse(p.json_value);
    j["params"] = params;
    // The run rule resumes to this strain (a raised run.strain extends a run).
    j["strain"] = parse_scene(r.scene_toml, "runs/" + r.name + "/scene.toml").run.strain;
    list.push_back(j);
  }
  cfg["runs"] = list;
  const std::string text = cfg.dump(2) + "\n";
  bool ok = false;
  if (read_text(dir / "sweep.json", ok) != text || !ok) write_text_atomic(dir / "sweep.json", text);
  return res;
}

// -------------------------------------------------------------- running ---

namespace {

volatile sig_atomic_t g_child = 0;
volatile sig_atomic_t g_signalled = 0;
// SIGINT or SIGTERM goes on to the whole group as SIGINT, a terminal's Ctrl-C:
// the one signal on which Snakemake stops scheduling, lets its jobs
// checkpoint and removes its locks (SIGTERM would end it with its locks left).
void forward(int sig) {
  g_signalled = sig;
  if (g_child > 0) kill(-static_cast<pid_t>(g_child), SIGINT);
}

std::string find_in_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::stringstream ss(path ? path : "/usr/bin:/bin");
  for (std::string d; std::getline(ss, d, ':');) {
    const fs::path p = fs::path(d.empty() ? "." : d) / name;
    if (access(p.c_str(), X_OK) == 0) return p.string();
  }
  return "";
}

}  // namespace

int run_sweep(const SweepRequest& req) {
  const SweepPlan plan = load_sweep(req.sweep_file);
  const std::string dir =
      req.out_dir.empty() ? "sweep-" + fs::path(req.sweep_file).stem().string() : req.out_dir;
  const fs::path scripts = fs::absolute(req.scripts_dir).lexically_normal();
  const fs::path snakefile = scripts / "sweep" / "Snakefile";
  if (!fs::exists(snakefile))
    throw InputError(snakefile.string() + " not found (set SPHEROSHEAR_SCRIPTS to the scripts directory)");
  const std::string snakemake = find_in_path("snakemake");
  if (snakemake.empty())
    throw InputError("snakemake not found in PATH; spheroshear sweep runs its scenes with Snakemake "
                     "(Debian: apt-get install snakemake, or scripts/setup-deps)");
  const std::string binary = self_exe_path();
  if (binary.empty()) throw IoError("cannot read /proc/self/exe (the path of this spheroshear binary)");

  const SweepPrepared prep = prepare_sweep_dir(plan, dir, binary, scripts.string());
  std::fprintf(stderr, "spheroshear: sweep %s: %zu runs in %s/runs (%d new, %d already there%s)\n",
               req.sweep_file.c_str(), plan.runs.size(), dir.c_str(), prep.created, prep.unchanged,
               prep.extended ? (", " + std::to_string(prep.extended) + " extended to a larger run.strain").c_str()
                             : "");
  if (!prep.foreign.empty())
    std::fprintf(stderr,
                 "spheroshear: note: %zu directories in %s/runs are not part of this sweep (e.g. %s); "
                 "they are left alone and not aggregated\n",
                 prep.foreign.size(), dir.c_str(), prep.foreign.front().c_str());

  const fs::path adir = fs::absolute(dir).lexically_normal();
  std::vector<std::string> args = {snakemake,
                                   "--snakefile", snakefile.string(),
                                   "--directory", adir.string(),
                                   "--configfile", (adir / "sweep.json").string(),
                                   "--rerun-incomplete",
                                   "--rerun-triggers", "mtime",
                                   "--keep-going"};
  int cores = req.cores;
  if (cores <= 0 && req.profile.empty())
    cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (cores > 0) {
    args.push_back("--cores");
    args.push_back(std::to_string(cores));
  }
  if (!req.profile.empty()) {
    args.push_back("--profile");
    args.push_back(fs::absolute(req.profile).lexically_normal().string());
  }
  if (req.dry_run) args.push_back("--dry-run");
  args.insert(args.end(), req.snakemake_args.begin(), req.snakemake_args.end());

  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::fflush(nullptr);
  g_signalled = 0;
  const pid_t pid = fork();
  if (pid < 0) throw IoError("cannot start snakemake: fork failed");
  if (pid == 0) {
    // A process group of its own: a signal to `spheroshear sweep` reaches
    // Snakemake and every job's processes at once, wherever it came from.
    setpgid(0, 0);
    // A sweep started in the background by a script (`cmd &`, nohup, a batch
    // job) inherits SIGINT ignored, and an ignored signal stays ignored across
    // exec: Snakemake would not hear the forwarded Ctrl-C and would go on
    // starting runs while the running ones stop.
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    execv(snakemake.c_str(), argv.data());
    std::perror("spheroshear: exec snakemake");
    _exit(127);
  }
  // SIGINT/SIGTERM to this process go on to Snakemake's process group:
  // Snakemake stops scheduling, every running spheroshear writes a checkpoint
  // and exits 130, and a rerun resumes them. (A SIGINT to the snakemake
  // process alone would let its running jobs finish first: snakemake 7's
  // local executor waits for them.)
  setpgid(pid, pid);
  g_child = pid;
  struct sigaction sa {};
  sa.sa_handler = forward;
  sigemptyset(&sa.sa_mask);
  struct sigaction old_int {}, old_term {};
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) break;
  g_child = 0;
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  if (code == 0) {
    if (!req.dry_run && req.snakemake_args.empty())
      std::fprintf(stderr, "spheroshear: sweep complete: %s/sweep.csv, %s/sweep.png\n", dir.c_str(), dir.c_str());
    return kExitOk;
  }
  if (g_signalled) {
    std::fprintf(stderr,
                 "spheroshear: sweep interrupted; the same command again continues it: finished runs are kept, "
                 "interrupted ones resume from their checkpoints\n");
    return kExitInterrupted;
  }
  // Snakemake drops its own locks when it stops, so locks left now belong to
  // another sweep in this directory or to one that was killed: say how to go on.
  std::error_code lock_ec;
  const fs::path locks = adir / ".snakemake" / "locks";
  if (fs::is_directory(locks, lock_ec) && !fs::is_empty(locks, lock_ec))
    std::fprintf(stderr,
                 "spheroshear: %s is locked by another sweep, or by one that was killed before it could unlock: "
                 "if none runs there now, `spheroshear sweep %s --out %s -- --unlock` clears the lock, then the "
                 "same command again continues the sweep\n",
                 dir.c_str(), req.sweep_file.c_str(), dir.c_str());
  const std::vector<FailedRun> failed = failed_runs(plan, dir);
  for (const FailedRun& f : failed)
    std::fprintf(stderr, "spheroshear: run %s failed (exit %d%s): %s\n  log: %s\n", f.name.c_str(), f.exit_code,
                 f.exit_code == kExitBadInput     ? ", bad input"
                 : f.exit_code == kExitNumerical  ? ", numerical failure"
                 : f.exit_code == kExitIo         ? ", I/O failure"
                 : f.exit_code == kExitInterrupted ? ", interrupted after a checkpoint"
                                                   : "",
                 f.message.empty() ? "(no message in its log)" : f.message.c_str(), f.log.c_str());
  std::fprintf(stderr,
               "spheroshear: snakemake failed (exit %d); %zu of %zu runs failed%s; see the messages above and the "
               "run logs in %s/logs; finished runs are kept\n",
               code, failed.size(), plan.runs.size(), failed.empty() ? " in their last attempt" : "", dir.c_str());
  return code;
}

std::vector<FailedRun> failed_runs(const SweepPlan& plan, const std::string& dir) {
  std::vector<FailedRun> out;
  for (const SweepRun& r : plan.runs) {
    if (fs::exists(fs::path(dir) / "runs" / r.name / "summary.json")) continue;
    const fs::path log = fs::path(dir) / "logs" / (r.name + ".log");
    std::ifstream in(log);
    if (!in) continue;
    // The last attempt: from its "== TIME run|resume" line to its "== TIME exit CODE".
    FailedRun f;
    bool ended = false;
    for (std::string line; std::getline(in, line);) {
      if (line.rfind("== ", 0) == 0) {
        const auto e = line.find(" exit ");
        if (e != std::string::npos) {
          f.exit_code = std::atoi(line.c_str() + e + 6);
          ended = true;
        } else {
          f.message.clear();
          ended = false;
        }
      } else if (!ended && line.rfind("spheroshear: ", 0) == 0 && line.find("warning") == std::string::npos) {
        f.message = line.substr(13);
      }
    }
    if (!ended || f.exit_code == 0) continue;
    f.name = r.name;
    f.log = log.string();
    out.push_back(f);
  }
  return out;
}

}  // namespace spheroshear
