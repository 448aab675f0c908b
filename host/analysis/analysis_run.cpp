// `spheroshear analyze RUN_DIR`: the offline driver of the analysis.
//
// Reads the run's resolved scene, decides which observables the trajectory
// can support (velocities only exist where output.per_particle asked for
// them), feeds every frame to an Analyzer in one pass (the same code as the
// online analysis; the x' and y' cuts follow the ensemble director that the
// Analyzer finds from its own sums at results()) and writes RUN_DIR/analysis/. The strain-window averages come
// from timeseries.csv, which is sampled far more often than the trajectory.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "host/analysis/analysis.hpp"
#include "host/base/errors.hpp"
#include "host/io/gsd.hpp"
#include "host/scene/scene.hpp"

namespace spheroshear {

namespace {

namespace fs = std::filesystem;

bool has(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

void read_csv(const fs::path& path, std::vector<std::string>& names, std::vector<std::vector<double>>& cols) {
  std::ifstream in(path);
  if (!in) throw InputError("cannot read " + path.string());
  std::string line;
  std::getline(in, line);
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) names.push_back(c);
  cols.assign(names.size(), {});
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::vector<double> v;
    for (std::string c; std::getline(ss, c, ',');) v.push_back(c == "nan" ? std::nan("") : std::stod(c));
    if (v.size() != names.size()) continue;  // a torn last line of a killed run
    for (std::size_t k = 0; k < v.size(); ++k) cols[k].push_back(v[k]);
  }
}

}  // namespace

std::vector<std::string> analyze_run(const AnalyzeRequest& req) {
  const fs::path dir = req.run_dir;
  const fs::path scene_path = dir / "scene.toml";
  if (!fs::exists(scene_path)) throw InputError(req.run_dir + ": no scene.toml; is this a spheroshear run directory?");
  const Scene scene = load_scene(scene_path.string());
  AnalysisOptions opt = default_analysis_options(scene);
  if (req.from_strain) opt.from_strain = *req.from_strain;
  if (req.bin_width) opt.bin_width = *req.bin_width;
  if (req.window) opt.window = *req.window;
  if (req.r_max) opt.r_max = *req.r_max;
  if (req.strip_width) opt.strip_width = *req.strip_width;
  if (req.strain_window) opt.strain_window = *req.strain_window;
  if (req.grid) opt.grid = *req.grid;

  const std::vector<std::string>& known = analysis_observables();
  const bool all = req.what.empty() || (req.what.size() == 1 && req.what[0] == "all");
  std::vector<std::string> what = all ? known : req.what;
  for (const std::string& w : what)
    if (!has(known, w)) {
      std::string list;
      for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
      throw InputError("--what: unknown observable \"" + w + "\"; known: " + list + ", all");
    }

  // Observables the trajectory cannot support: an error when asked for by
  // name, skipped with a note under --what all.
  nlohmann::ordered_json skipped = nlohmann::ordered_json::object();
  const auto& pp = scene.output.per_particle;
  auto require = [&](const std::string& obs, const std::string& entry) {
    if (!has(what, obs) || has(pp, entry)) return;
    const std::string why = obs + " needs " + entry + " in the trajectory; this run's scene has output.per_particle = [" +
                            [&] {
                              std::string s;
                              for (const std::string& p : pp) s += (s.empty() ? "\"" : ", \"") + p + "\"";
                              return s;
                            }() +
                            "]: add \"" + entry + "\" and rerun";
    if (!all) throw InputError(why);
    skipped[obs] = why;
    what.erase(std::find(what.begin(), what.end(), obs));
  };
  require("flow_profile", "velocity");
  require("velocity_correlation", "velocity");
  require("angular_velocity_correlation", "angular_velocity");

  const fs::path out = dir / "analysis";
  AnalysisResults res;
  const bool frames_needed = std::any_of(what.begin(), what.end(), [](const std::string& w) { return w != "strain_windows"; });
  if (frames_needed) {
    const fs::path gsd = dir / "trajectory.gsd";
    if (!fs::exists(gsd))
      throw InputError(req.run_dir + ": no trajectory.gsd; set output.trajectory_every_strain > 0 in the scene");
    const std::int64_t frames = static_cast<std::int64_t>(gsd_frame_count(gsd.string()));
    opt.what = what;
    std::erase(opt.what, std::string("strain_windows"));
    Analyzer an(opt, analysis_system(scene));
    for (std::int64_t k = 0; k < frames; ++k) {
      an.add_frame(read_gsd_frame(gsd.string(), k));
      if (!req.quiet && (k + 1) % 100 == 0)
        std::fprintf(stderr, "spheroshear: analyzed %lld of %lld frames\n", static_cast<long long>(k + 1),
                     static_cast<long long>(frames));
    }
    res = an.results();
  }
  if (has(what, "strain_windows")) {
    std::vector<std::string> names;
    std::vector<std::vector<double>> cols;
    read_csv(dir / "timeseries.csv", names, cols);
    res.tables["strain_windows"] =
        strain_window_table(names, cols, opt.strain_window, {"pressure", "S2", "theta2", "Z_bs_over_Z"});
  }
  for (const auto& [k, v] : skipped.items()) res.summary["skipped"][k] = v;
  res.summary["run_dir"] = req.run_dir;
  res.summary["observables_requested"] = what;
  res.summary["strain_window"] = opt.strain_window;
  res.summary["error_methods"] = {
      {"ensemble averages",
       "jackknife over up to 64 contiguous blocks of frames (block length doubles as the run grows); ratios such "
       "as pair sums over pair counts are formed inside the jackknife"},
      {"flow_profile windows", "none (mean over the frames of the window)"},
      {"strain_windows", "block averaging (Flyvbjerg-Petersen) of the timeseries samples in each window"},
      {"correlation_lengths",
       "peaks: weighted least squares of ln C vs r; direct: weighted nonlinear least squares of C vs r; "
       "covariance scaled by max(1, chi2_red)"}};
  std::vector<std::string> files = write_results(res, out.string());
  if (!req.quiet)
    for (const auto& [k, v] : skipped.items())
      std::fprintf(stderr, "spheroshear: skipped %s: %s\n", k.c_str(), v.get<std::string>().c_str());
  return files;
}

}  // namespace spheroshear
