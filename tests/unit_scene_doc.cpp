// docs/scene.md's key tables against the declared keys (host/scene/schema.hpp):
// under each section's heading "### `[section]`", one row per key of that
// section, in order: name, type, default, allowed values, unit and meaning as
// scene_keys() has them. A key declared and not in the doc, or the reverse,
// or another type, default, range or meaning, fails here.
//
// Rewrite the tables from the declaration (after an intended change) with
//   SPHEROSHEAR_REGENERATE=1 ctest -R unit_scene_doc
// and review the diff before committing.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cli_support.hpp"
#include "host/scene/schema.hpp"

using namespace spheroshear;
using namespace spheroshear::test;
namespace fs = std::filesystem;

namespace {

const char* const kHeader = "| key | type | default | allowed | unit | meaning |";

std::string heading(std::string_view section) { return "### `[" + std::string(section) + "]`"; }

std::string doc_row(const SceneKey& k) {
  const std::string unit = k.unit.empty() ? "—" : std::string(k.unit);
  return "| `" + std::string(k.name) + "` | " + key_type_name(k) + " | " + key_default_doc(k) + " | " +
         key_allowed_doc(k) + " | " + unit + " | " + std::string(k.meaning) + " |";
}

std::vector<std::string> expected_table(std::string_view section) {
  std::vector<std::string> rows = {kHeader, "|---|---|---|---|---|---|"};
  for (const SceneKey& k : scene_keys())
    if (k.section == section) rows.push_back(doc_row(k));
  return rows;
}

struct Doc {
  std::vector<std::string> lines;
  // The key table under a heading: its lines [begin, end); begin == end: none.
  std::pair<std::size_t, std::size_t> table_under(const std::string& head) const {
    const auto h = std::find(lines.begin(), lines.end(), head);
    if (h == lines.end()) return {0, 0};
    for (std::size_t i = static_cast<std::size_t>(h - lines.begin()) + 1; i < lines.size(); ++i) {
      if (lines[i].starts_with("#")) break;  // the next heading: no table
      if (lines[i] != kHeader) continue;
      std::size_t end = i;
      while (end < lines.size() && lines[end].starts_with("|")) ++end;
      return {i, end};
    }
    return {0, 0};
  }
};

Doc read_doc(const fs::path& file) {
  Doc d;
  std::stringstream ss(slurp(file));
  std::string line;
  while (std::getline(ss, line)) d.lines.push_back(line);
  return d;
}

const fs::path kDocFile = fs::path(SPHEROSHEAR_SOURCE_DIR) / "docs" / "scene.md";

}  // namespace

TEST(SceneDoc, CellsFitTheTable) {
  for (const SceneKey& k : scene_keys()) {
    for (const std::string& cell : {std::string(k.meaning), key_allowed_doc(k), key_default_doc(k), std::string(k.unit)}) {
      EXPECT_EQ(cell.find('|'), std::string::npos) << k.dotted << ": a '|' would split the doc's cell: " << cell;
      EXPECT_EQ(cell.find('\n'), std::string::npos) << k.dotted << ": " << cell;
    }
    EXPECT_FALSE(k.meaning.empty()) << k.dotted;
  }
}

TEST(SceneDoc, EverySectionHasItsTable) {
  const Doc d = read_doc(kDocFile);
  for (const std::string_view section : scene_sections()) {
    const auto [b, e] = d.table_under(heading(section));
    EXPECT_NE(b, e) << kDocFile << ": no key table under '" << heading(section) << "'";
  }
  // A heading of a section that is not declared documents keys that do not exist.
  for (const std::string& line : d.lines) {
    if (!line.starts_with("### `[") || !line.ends_with("]`")) continue;
    const std::string section = line.substr(6, line.size() - 8);
    EXPECT_NE(std::find(scene_sections().begin(), scene_sections().end(), section), scene_sections().end())
        << kDocFile << ": '" << line << "' is no section of scene_keys()";
  }
}

TEST(SceneDoc, TablesAreTheDeclaration) {
  Doc d = read_doc(kDocFile);
  if (std::getenv("SPHEROSHEAR_REGENERATE")) {
    for (const std::string_view section : scene_sections()) {
      const auto [b, e] = d.table_under(heading(section));
      ASSERT_NE(b, e) << "no table under " << heading(section) << " to regenerate; add its header line first";
      const std::vector<std::string> want = expected_table(section);
      d.lines.erase(d.lines.begin() + static_cast<std::ptrdiff_t>(b), d.lines.begin() + static_cast<std::ptrdiff_t>(e));
      d.lines.insert(d.lines.begin() + static_cast<std::ptrdiff_t>(b), want.begin(), want.end());
    }
    std::string text;
    for (const std::string& l : d.lines) text += l + "\n";
    write_file(kDocFile, text);
    GTEST_SKIP() << "regenerated the key tables of " << kDocFile;
  }
  for (const std::string_view section : scene_sections()) {
    const auto [b, e] = d.table_under(heading(section));
    if (b == e) continue;  // EverySectionHasItsTable names it
    const std::vector<std::string> got(d.lines.begin() + static_cast<std::ptrdiff_t>(b),
                                       d.lines.begin() + static_cast<std::ptrdiff_t>(e));
    const std::vector<std::string> want = expected_table(section);
    if (got == want) continue;
    std::string why;
    for (const std::string& w : want)
      if (std::find(got.begin(), got.end(), w) == got.end()) why += "  declared, not in the doc: " + w + "\n";
    for (const std::string& g : got)
      if (std::find(want.begin(), want.end(), g) == want.end()) why += "  in the doc, not declared: " + g + "\n";
    if (why.empty()) why = "  the same rows in another order\n";
    std::string table;
    for (const std::string& l : want) table += l + "\n";
    ADD_FAILURE() << kDocFile << " " << heading(section) << " and scene_keys() differ:\n"
                  << why << "the doc's table should read (SPHEROSHEAR_REGENERATE=1 writes it):\n" << table;
  }
}

// The comparison can fail: the row holds the type, default and range, so a
// doc row with another range is not the declared one.
TEST(SceneDoc, ADifferentRowIsNoticed) {
  const SceneKey* dt = find_scene_key("integrator.dt");
  ASSERT_NE(dt, nullptr);
  const std::vector<std::string> want = expected_table("integrator");
  const std::string row = doc_row(*dt);
  EXPECT_NE(std::find(want.begin(), want.end(), row), want.end());
  SceneKey other_range = *dt;
  other_range.lo_open = false;  // >= 0 instead of > 0
  EXPECT_EQ(std::find(want.begin(), want.end(), doc_row(other_range)), want.end());
  EXPECT_NE(row.find("| float | `0.02` | > 0;"), std::string::npos) << row;
}
