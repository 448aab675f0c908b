// The scene's keys, each declared once (scene_keys() in schema.cpp): the
// field of Scene it fills (whose C++ type is the key's TOML type and whose
// initializer in scene.hpp is its default), its allowed range or values, unit
// and meaning, the conditions under which it applies, and its line in the
// built-in default scene. The parser and --set (scene.cpp), the type and
// range checks (scene_validate.cpp), the resolved writer and the built-in
// scene (scene_write.cpp) and docs/scene.md's key tables (checked by
// tests/unit_scene_doc.cpp) are loops over this list; so is any caller that
// lists the keys with their documentation.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "host/scene/scene.hpp"

namespace spheroshear {

// The field of Scene that a key fills.
template <class T>
using SceneField = T& (*)(Scene&);

// An enum field, as the index of its TOML name (the names are in enum order).
struct ChoiceField {
  std::span<const std::string_view> names;
  std::size_t (*get)(const Scene&);  // names.size() for a value without a name
  void (*set)(Scene&, std::size_t);
};

// The field of a key; its alternative is the key's type (key_type_name()).
using FieldRef =
    std::variant<SceneField<std::int64_t>, SceneField<std::optional<std::int64_t>>, SceneField<std::uint64_t>,
                 SceneField<double>, SceneField<std::optional<double>>,
                 SceneField<std::optional<std::array<double, 2>>>, SceneField<bool>, SceneField<std::string>,
                 SceneField<std::vector<std::string>>, ChoiceField>;

// The names an array of strings may hold, each at most once.
struct NameList {
  std::vector<std::string_view> (*names)();
  std::string_view noun;   // "unknown <noun> \"x\""
  std::string_view label;  // "; <label>: \"a\", \"b\" ..."
};

struct SceneKey {
  std::string_view dotted;         // "section.key"
  std::string_view section, name;  // the two halves of dotted
  FieldRef field;

  // Numbers: the range (a float key is finite besides; an array of floats:
  // each entry). Floats: lo / hi, open or closed; integers: min / max, closed.
  std::optional<double> lo, hi;
  bool lo_open = false, hi_open = false;
  std::optional<std::int64_t> min, max;
  std::string_view max_note;            // said after the bound ("the largest TOML integer")
  std::optional<NameList> entries;      // arrays of strings: the allowed names
  std::string_view form;                // an array of floats: what its entries are ("[Lx, Ly]")

  std::string_view unit;                // "" when the value has none
  std::string_view meaning;             // one line (a cell of docs/scene.md's table)
  // Conditions that involve other keys, for the docs (scene_validate.cpp checks them).
  std::string_view condition;
  // The docs' allowed values, where the values are documented elsewhere
  // (physics.contact: docs/model.md's table of laws); "" = made from the range.
  std::string_view allowed_doc;
  std::string_view unset_doc;           // optional keys: what an unset value means

  // A key given (or, optional, set) where it does not apply: the message;
  // nullopt where it applies. The resolved scene leaves such a key out.
  std::optional<std::string> (*inapplicable)(const Scene&) = nullptr;
  // A comment for the key's line in the resolved scene ("" = none).
  std::string_view (*resolved_note)(const Scene&) = nullptr;

  // The key's line in the built-in default scene: its value as TOML text and
  // a comment; an empty value leaves the key out of it.
  std::string_view builtin_value, builtin_comment;
};

// Every key, in the order of the sections and of the resolved scene.
const std::vector<SceneKey>& scene_keys();
// The sections, in order.
const std::vector<std::string_view>& scene_sections();
// The key "section.key", or nullptr.
const SceneKey* find_scene_key(std::string_view dotted);

// Whether the key's field may be unset (std::optional: derived, or excluded by another key).
bool is_optional(const SceneKey& key);
// Whether the key's field holds a value (false only for an unset optional).
bool is_set(const SceneKey& key, const Scene& scene);
// The value as TOML text (as the resolved scene writes it); nullopt when unset.
std::optional<std::string> value_toml(const SceneKey& key, const Scene& scene);

// For the docs: "integer", "float", "boolean", "string", "array of strings",
// "array of 2 floats".
std::string key_type_name(const SceneKey& key);
// The default (the value in Scene{}) in backticks, or unset_doc.
std::string key_default_doc(const SceneKey& key);
// The allowed values, from the range or names, then the condition.
std::string key_allowed_doc(const SceneKey& key);

}  // namespace spheroshear
