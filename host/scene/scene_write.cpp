// The resolved-scene writer and the built-in default scene
// (host/scene/scene.hpp), both from the declared keys (host/scene/schema.hpp).
#include "host/scene/scene.hpp"

#include <algorithm>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>

#include "host/scene/schema.hpp"
#include "host/scene/toml_format.hpp"

namespace spheroshear {

// "key = value", padded so that a comment starts in this column.
constexpr std::size_t kCommentColumn = 29;

std::string default_scene_toml() {
  std::string o =
      "# spheroshear built-in default scene (docs/scene.md).\n"
      "# Units: 2 R_s = 1 (length), k_e = 1 (energy), k_d * area = 1, t0 = 1 (time).\n";
  for (const std::string_view section : scene_sections()) {
    bool header = false;
    for (const SceneKey& k : scene_keys()) {
      if (k.section != section || k.builtin_value.empty()) continue;
      if (!header) o += "\n[" + std::string(section) + "]\n";
      header = true;
      std::string line = std::string(k.name) + " = " + std::string(k.builtin_value);
      if (!k.builtin_comment.empty()) {
        line.resize(std::max(line.size() + 1, kCommentColumn), ' ');
        line += "# " + std::string(k.builtin_comment);
      }
      o += line + "\n";
    }
  }
  return o;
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
  for (const std::string_view section : scene_sections()) {
    o << "\n[" << section << "]\n";
    for (const SceneKey& k : scene_keys()) {
      if (k.section != section || (k.inapplicable && k.inapplicable(sc))) continue;
      const std::optional<std::string> value = value_toml(k, sc);
      if (!value) continue;  // unset: derived (docs/scene.md)
      o << k.name << " = " << *value;
      if (k.resolved_note)
        if (const std::string_view note = k.resolved_note(sc); !note.empty()) o << "  # " << note;
      o << "\n";
    }
  }
  return o.str();
}

}  // namespace spheroshear
