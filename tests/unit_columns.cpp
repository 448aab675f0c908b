// The timeseries columns of host/app/columns.hpp against the files that
// show them: docs/model.md's table of measurements (name, unit, meaning, row
// by row, in CSV order), the header of a run's timeseries.csv and the keys of
// its summary.json. A column added to the code but not to the doc, or the
// reverse, fails here.
//
// Rewrite the doc's table from kColumns (after an intended change) with
//   SPHEROSHEAR_REGENERATE=1 ctest -R unit_columns
// and review the diff before committing.
#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>
#include <string>
#include <vector>

#include "cli_support.hpp"
#include "host/app/columns.hpp"

using namespace spheroshear;
using namespace spheroshear::test;
namespace fs = std::filesystem;

namespace {

const char* const kHeader = "| column | unit | meaning |";

std::string doc_row(const Column& c) {
  std::string row = "| `" + std::string(c.name) + "` | " + std::string(c.unit) + " | " + std::string(c.meaning);
  if (c.rods_only) row += "; `nan` for disks";
  return row + " |";
}

std::vector<std::string> expected_table() {
  std::vector<std::string> rows = {kHeader, "|---|---|---|"};
  for (const Column& c : kColumns) rows.push_back(doc_row(c));
  return rows;
}

// The table under kHeader: its lines up to the first that is not a table row.
struct DocTable {
  std::vector<std::string> lines;  // the whole file
  std::size_t begin = 0, end = 0;  // the table's lines [begin, end); begin == end: none
};

DocTable read_doc(const fs::path& file) {
  DocTable d;
  std::stringstream ss(slurp(file));
  std::string line;
  while (std::getline(ss, line)) d.lines.push_back(line);
  for (std::size_t i = 0; i < d.lines.size(); ++i)
    if (d.lines[i] == kHeader) {
      d.begin = i;
      d.end = i;
      while (d.end < d.lines.size() && !d.lines[d.end].empty() && d.lines[d.end][0] == '|') ++d.end;
      break;
    }
  return d;
}

}  // namespace

TEST(Columns, MeaningsFitOneTableCell) {
  for (const Column& c : kColumns) {
    EXPECT_EQ(c.meaning.find('|'), std::string_view::npos) << c.name << ": a '|' would split the doc's cell";
    EXPECT_EQ(c.meaning.find('\n'), std::string_view::npos) << c.name;
    EXPECT_FALSE(c.unit.empty()) << c.name;
  }
}

TEST(Columns, DocTableIsTheTable) {
  const fs::path file = fs::path(SPHEROSHEAR_SOURCE_DIR) / "docs" / "model.md";
  DocTable d = read_doc(file);
  ASSERT_NE(d.begin, d.end) << file << " has no line '" << kHeader << "'";
  const std::vector<std::string> want = expected_table();
  if (std::getenv("SPHEROSHEAR_REGENERATE")) {
    d.lines.erase(d.lines.begin() + static_cast<std::ptrdiff_t>(d.begin),
                  d.lines.begin() + static_cast<std::ptrdiff_t>(d.end));
    d.lines.insert(d.lines.begin() + static_cast<std::ptrdiff_t>(d.begin), want.begin(), want.end());
    std::string text;
    for (const std::string& l : d.lines) text += l + "\n";
    write_file(file, text);
    GTEST_SKIP() << "regenerated the table of " << file;
  }
  const std::vector<std::string> got(d.lines.begin() + static_cast<std::ptrdiff_t>(d.begin),
                                     d.lines.begin() + static_cast<std::ptrdiff_t>(d.end));
  if (got == want) return;
  // The rows that differ, then the table the doc should have.
  std::string why;
  for (const std::string& w : want)
    if (std::find(got.begin(), got.end(), w) == got.end()) why += "  code, not doc: " + w + "\n";
  for (const std::string& g : got)
    if (std::find(want.begin(), want.end(), g) == want.end()) why += "  doc, not code: " + g + "\n";
  if (why.empty()) why = "  the same rows in another order\n";
  std::string table;
  for (const std::string& l : want) table += l + "\n";
  ADD_FAILURE() << file << " and host/app/columns.hpp kColumns differ:\n" << why << "the doc's table should read (SPHEROSHEAR_REGENERATE=1 writes it):\n" << table;
}

TEST(Columns, RunWritesTheTable) {
  const fs::path d = fresh_dir("columns_run");
  const Result r = run_cli("run --out out --threads 1 --quiet --set run.strain=0.02 "
                           "--set output.timeseries_every_strain=0.005 --set run.discard_strain=0",
                           d);
  ASSERT_EQ(r.code, 0) << r.output;
  std::stringstream ss(slurp(d / "out" / "timeseries.csv"));
  std::string header, row;
  std::getline(ss, header);
  std::getline(ss, row);
  std::string want;
  for (const Column& c : kColumns) {
    if (!want.empty()) want += ',';
    want += c.name;
  }
  EXPECT_EQ(header, want);
  EXPECT_EQ(std::count(row.begin(), row.end(), ',') + 1, static_cast<long>(std::size(kColumns)));
  // The built-in scene is of rods: every ranked column has its summary entry.
  const nlohmann::json s = read_json(d / "out" / "summary.json");
  for (const Column& c : kColumns) {
    const std::string name(c.name);
    if (c.mean == SummaryMean::Block) {
      EXPECT_TRUE(s["observables"].contains(name)) << name;
    }
    if (c.mean == SummaryMean::Nematic) {
      EXPECT_TRUE(s["observables"].contains(name + "_instantaneous")) << name;
    }
    if (c.steady_rank > 0) {
      EXPECT_TRUE(s["steady_state"]["observables"].contains(name)) << name;
    }
  }
}
