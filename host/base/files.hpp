// Files written whole: a reader (or a process killed mid-write) sees the old
// content or the new, never a part. The one writer of run.json, summary.json,
// scene.toml, sweep.json and the analysis tables; checkpoints and GSD files
// have their own (they also fsync and keep the previous copy).
#pragma once

#include <filesystem>
#include <string>

namespace spheroshear {

// Writes `text` to PATH.tmp and renames it over `path`; IoError naming the
// file when either step fails (the temporary is then removed).
void write_text_atomic(const std::filesystem::path& path, const std::string& text);

}  // namespace spheroshear
