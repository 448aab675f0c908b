// The run directory's files when a run starts or resumes: the refusal of a
// directory that already holds a run, the cut of timeseries.csv and
// trajectory.gsd back to the checkpoint, and whether a run has finished.
#include "host/app/run_dir.hpp"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <system_error>

#include "host/base/errors.hpp"
#include "host/base/files.hpp"
#include "host/io/gsd.hpp"

namespace spheroshear {

namespace fs = std::filesystem;

// Keeps the header and the first `rows` data rows of a CSV file.
void truncate_csv(const fs::path& path, std::int64_t rows) {
  std::ifstream in(path);
  if (!in) throw IoError("cannot read " + path.string());
  std::ostringstream kept;
  std::string line;
  std::int64_t n = -1;
  while (n < rows && std::getline(in, line)) {
    kept << line << '\n';
    ++n;
  }
  if (n < rows)
    throw InputError(path.string() + ": holds " + std::to_string(n) + " rows but the checkpoint recorded " +
                     std::to_string(rows));
  in.close();
  write_text_atomic(path, kept.str());
}

// Keeps the first `frames` frames of a GSD file (frames written after the
// checkpoint are recomputed identically by the resumed run).
void truncate_gsd(const fs::path& path, std::int64_t frames) {
  if (!fs::exists(path)) {
    if (frames == 0) return;
    throw InputError(path.string() + ": missing, but the checkpoint recorded " + std::to_string(frames) +
                     " frames");
  }
  const std::uint64_t have = gsd_frame_count(path.string());
  if (have == static_cast<std::uint64_t>(frames)) return;
  if (have < static_cast<std::uint64_t>(frames))
    throw InputError(path.string() + ": holds " + std::to_string(have) + " frames but the checkpoint recorded " +
                     std::to_string(frames));
  const fs::path tmp = path.string() + ".resume";
  {
    GsdWriter w(tmp.string(), true);
    for (std::int64_t k = 0; k < frames; ++k) w.write_frame(read_gsd_frame(path.string(), k));
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw IoError("cannot replace " + path.string() + ": " + ec.message());
}

// The run in `dir` ended normally at the step of `cp` and the total strain
// its scene asks for: summary.json is there and run.json's last invocation
// says done at that step and strain (a total raised by `--strain` and then
// interrupted is not finished).
bool finished_with(const fs::path& dir, const Checkpoint& cp, double total_strain) {
  if (!fs::exists(dir / "summary.json")) return false;
  std::ifstream in(dir / "run.json");
  if (!in) return false;
  try {
    const nlohmann::ordered_json j = nlohmann::ordered_json::parse(in);
    return j.value("status", "") == "done" && j.value("end_step", std::int64_t{-1}) == cp.step &&
           j.value("total_strain", -1.0) == total_strain;
  } catch (const std::exception&) {
    return false;
  }
}

// Refuses a directory that holds a run, unless force.
void check_out_dir(const fs::path& dir, bool force) {
  if (fs::exists(dir / "timeseries.csv") || fs::exists(dir / "checkpoint.bin")) {
    if (!force)
      throw InputError("--out " + dir.string() +
                       ": directory already holds a run; resume it with `spheroshear resume " +
                       dir.string() + "`, choose another directory, or pass --force to overwrite");
  }
}

}  // namespace spheroshear
