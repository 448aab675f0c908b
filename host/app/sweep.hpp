// Parameter sweeps (docs/operations.md, "Sweeps"): a sweep file names a base
// scene and lists of values for scene keys; their product is a grid of runs,
// one run directory each, run and aggregated by Snakemake
// (scripts/sweep/Snakefile).
//
//   base = "scene.toml"              # relative to the sweep file, or inline:
//   [base.system]                    #   [base.<section>] tables of scene keys
//   n = 256
//   [sweep]                          # dotted scene keys -> arrays of values
//   "system.packing_fraction" = [0.80, 0.85]
//   "physics.shear_rate" = [1e-5, 4e-5]
//
// Every expanded scene goes through parse_scene() with the swept values as
// "section.key=value" overrides (the mechanism of --set), so it is checked as
// a whole with the engine's own messages; messages about a swept or inline
// base key are re-addressed to the sweep file's line.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace spheroshear {

struct SweepParam {
  std::string key;         // dotted scene key, e.g. "system.packing_fraction"
  std::string toml_value;  // the value as TOML text (what --set would be given)
  std::string label;       // the value in the run's name (sanitized)
  std::string json_value;  // the value as JSON (numbers stay numbers) for the Snakemake config
  std::size_t line = 0;    // line of the value in the sweep file
};

struct SweepRun {
  std::string name;                // directory name under DIR/runs/
  std::vector<SweepParam> params;  // one per swept key, in key order
  std::string scene_toml;          // the resolved scene (to_toml)
};

struct SweepPlan {
  std::string source;              // the sweep file, as given
  std::string base;                // the base scene file, or "" for an inline base
  std::vector<std::string> keys;   // swept keys, in file order
  std::vector<SweepRun> runs;      // the grid, first key varying slowest
};

// Expands a sweep file's text. `origin` names it in messages; a `base` file
// name is taken relative to `base_dir`. Throws InputError naming the file,
// line and key.
SweepPlan parse_sweep(const std::string& text, const std::string& origin, const std::string& base_dir);
SweepPlan load_sweep(const std::string& path);

// "packing_fraction=0.8,shear_rate=1e-05": the swept keys' last components
// (the whole key where two share one) and the values' labels.
std::string run_name(const std::vector<std::string>& keys, const std::vector<SweepParam>& params);

// A value as a file-name component: letters, digits and . _ + - are kept,
// anything else becomes '_'; never empty, never starting with '.'.
std::string sanitize_label(const std::string& text);

struct SweepPrepared {
  int created = 0;    // scene.toml written
  int unchanged = 0;  // scene.toml already there and identical
  int extended = 0;   // scene.toml there with a lower run.strain, now raised
  std::vector<std::string> foreign;  // DIR/runs/* directories not in this sweep
};

// Writes DIR/runs/NAME/scene.toml for every run that has none and
// DIR/sweep.json (the Snakemake config). Before writing anything, checks every
// existing run directory: one whose scene.toml differs from the sweep's scene
// (comment lines aside), or that holds files but no scene.toml, is an
// InputError naming it and the first differing line: results are never mixed.
// The one difference allowed is a larger run.strain in the sweep: that run
// is extended (its scene.toml is rewritten, so Snakemake reruns it, and the
// run rule resumes it with --strain: the outputs of a run asked for the
// larger strain from the start).
SweepPrepared prepare_sweep_dir(const SweepPlan& plan, const std::string& dir, const std::string& binary,
                                const std::string& scripts_dir);

// True when two resolved scenes are the same scene (full-line comments aside);
// otherwise `difference` describes the first differing line.
bool same_scene_text(const std::string& a, const std::string& b, std::string* difference = nullptr);

struct SweepRequest {
  std::string sweep_file;
  std::string out_dir;             // "" = sweep-<stem of the sweep file>
  int cores = 0;                   // 0 = all cores (local), none passed with a profile
  std::string profile;             // Snakemake profile directory (Slurm: scripts/sweep/profiles/slurm)
  bool dry_run = false;
  std::vector<std::string> snakemake_args;  // passed on after ours
  std::string scripts_dir;         // holds sweep/Snakefile (host/app/install_paths.hpp)
};

// A run whose last attempt failed, from DIR/logs/<name>.log (the Snakefile
// writes "== TIME run|resume ..." before and "== TIME exit CODE" after each
// attempt): its exit code and the program's last message in that attempt.
struct FailedRun {
  std::string name;
  int exit_code = 0;
  std::string message;  // e.g. "error: system.n: box ... is smaller than ..."
  std::string log;
};
// The runs of the plan without summary.json whose last attempt ended nonzero.
std::vector<FailedRun> failed_runs(const SweepPlan& plan, const std::string& dir);

// `spheroshear sweep`: expands, prepares DIR and runs Snakemake on it.
// Returns the exit code: 0, 2 for bad input (or no snakemake), 130 when
// interrupted, else Snakemake's own nonzero code.
int run_sweep(const SweepRequest& request);

}  // namespace spheroshear
