// spheroshear command line: run, validate, resume, analyze, render, plot,
// accuracy (the last three run scripts/render.py, scripts/plot.py and
// scripts/accuracy.py), sweep (Snakemake, host/app/sweep.hpp). Maps the host layer's
// error types to exit codes (host/base/errors.hpp): 0 done, 2 bad input,
// 3 numerical failure, 4 I/O failure, 130 interrupted after a checkpoint.
#include <omp.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "host/analysis/analysis.hpp"
#include "host/engine/device_array.hpp"
#include "host/base/errors.hpp"
#include "host/base/files.hpp"
#include "host/app/install_paths.hpp"
#include "host/base/version.hpp"
#include "host/app/run.hpp"
#include "host/scene/scene.hpp"
#include "host/setup/simulation.hpp"
#include "host/app/summary.hpp"
#include "host/app/sweep.hpp"


using namespace spheroshear;

namespace {

// The scripts directory (host/app/install_paths.hpp): $SPHEROSHEAR_SCRIPTS; for
// the build tree's binary the source tree's scripts/; for an installed one
// share/spheroshear/scripts beside its bin/.
std::string scripts_dir() {
  return resolve_scripts_dir(self_exe_path(), std::getenv("SPHEROSHEAR_SCRIPTS"), SPHEROSHEAR_BUILD_DIR,
                             SPHEROSHEAR_SCRIPTS_DIR, SPHEROSHEAR_INSTALLED_SCRIPTS);
}

// Runs /usr/bin/python3 SCRIPTS/<script> ARGS and returns its exit code; 2
// when the script or the interpreter is missing.
int run_script(const std::string& script, const std::vector<std::string>& args) {
  const std::string path = scripts_dir() + "/" + script;
  const char* python = "/usr/bin/python3";
  if (!std::filesystem::exists(path)) {
    std::fprintf(stderr, "spheroshear: error: %s not found (set SPHEROSHEAR_SCRIPTS to the scripts directory)\n",
                 path.c_str());
    return kExitBadInput;
  }
  if (access(python, X_OK) != 0) {
    std::fprintf(stderr, "spheroshear: error: %s not found; %s needs Debian's python3 with matplotlib and gsd\n",
                 python, script.c_str());
    return kExitBadInput;
  }
  std::vector<std::string> all = {python, path};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid < 0) {
    std::perror("spheroshear: fork");
    return kExitIo;
  }
  if (pid == 0) {
    execv(python, argv.data());
    std::perror("spheroshear: exec /usr/bin/python3");
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return kExitIo;
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return WIFSIGNALED(status) ? 128 + WTERMSIG(status) : 1;
}

}  // namespace

int main(int argc, char** argv) {
  // A file-size limit (ulimit -f, batch systems) then fails the write with
  // EFBIG, reported as an I/O error (exit 4) with the checkpoint intact,
  // instead of killing the process mid-write.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{"spheroshear: sheared 2D soft spherocylinders with Lees-Edwards boundaries"};
  app.set_version_flag("--version", std::string("spheroshear ") + SPHEROSHEAR_VERSION + " (" +
                                        SPHEROSHEAR_GIT_COMMIT + ")");
  app.require_subcommand(1);

  std::string scene_path, out_dir, resume_dir;
  std::vector<std::string> sets;
  int threads = -1;  // -1: auto_threads(n)
  std::string backend_name = to_string(default_backend());
  const std::vector<std::string> backends = {to_string(Backend::Serial), to_string(Backend::OpenMP),
                                             to_string(Backend::Kokkos), to_string(Backend::Offload)};
  bool force = false, quiet = false;

  auto* run = app.add_subcommand("run", "Run a scene (the built-in default scene when none is given)");
  run->add_option("scene", scene_path, "Scene file (TOML)")->check(CLI::ExistingFile);
  run->add_option("--out,-o", out_dir, "Run directory (default: the first free run-<scene name>[-k])");
  run->add_option("--threads,-t", threads,
                 "OpenMP threads (0 = serial launcher; default: 1 below 1024 particles, else tuned by measurement)")
      ->check(CLI::Range(0, 4096).description("0 to 4096"));
  run->add_option("--backend", backend_name, "Kernel launcher: serial, openmp, kokkos or offload (a Kokkos or offload build)")
      ->check(CLI::IsMember(backends));
  run->add_option("--set", sets, "Override a scene key: section.key=value (repeatable)");
  run->add_flag("--force", force, "Overwrite a run directory that already holds a run");
  run->add_flag("--quiet,-q", quiet, "No progress lines");

  auto* validate_cmd = app.add_subcommand("validate", "Check a scene and print it resolved, with all defaults");
  validate_cmd->add_option("scene", scene_path, "Scene file (TOML)")->required()->check(CLI::ExistingFile);
  validate_cmd->add_option("--set", sets, "Override a scene key: section.key=value (repeatable)");

  auto* resume = app.add_subcommand("resume", "Continue a run from its last checkpoint to its total strain (or a raised one: --strain)");
  resume->add_option("dir", resume_dir, "Run directory")->required()->check(CLI::ExistingDirectory);
  resume->add_option("--threads,-t", threads,
                    "OpenMP threads (0 = serial launcher; default: 1 below 1024 particles, else tuned by measurement)")
      ->check(CLI::Range(0, 4096).description("0 to 4096"));
  resume->add_flag("--quiet,-q", quiet, "No progress lines");
  resume->add_option("--backend", backend_name, "Kernel launcher: serial, openmp, kokkos or offload (a Kokkos or offload build)")
      ->check(CLI::IsMember(backends));
  double resume_strain = 0;
  auto* resume_strain_opt =
      resume->add_option("--strain", resume_strain,
                         "Raise the run's total strain to this value (the outputs equal those of a run asked for "
                         "it from the start)");

  std::string summarize_dir, summarize_discard, summarize_out;
  auto* summarize = app.add_subcommand(
      "summarize", "Steady-state means and errors of a run's timeseries.csv from another discarded strain");
  summarize->add_option("dir", summarize_dir, "Run directory")->required()->check(CLI::ExistingDirectory);
  summarize->add_option("--discard-strain", summarize_discard,
                        "Strain to discard, or auto: where the steady-state test (MSER-5) puts the end of the "
                        "transient (default: the scene's run.discard_strain)");
  summarize->add_option("--out,-o", summarize_out, "Write the JSON here (default: standard output)");

  AnalyzeRequest analyze_req;
  std::string analyze_what = "all";
  auto* analyze = app.add_subcommand("analyze", "Compute the observables of a run directory into RUN_DIR/analysis");
  analyze->add_option("dir", analyze_req.run_dir, "Run directory")->required()->check(CLI::ExistingDirectory);
  analyze->add_option("--what", analyze_what, "Observables, comma separated, or all (docs/analysis.md)");
  analyze->add_option("--from-strain", analyze_req.from_strain, "Ensemble averages from this strain (default: run.discard_strain)");
  analyze->add_option("--bin-width", analyze_req.bin_width, "C_n bin width and cut spacing (default 0.1 for alpha < 1, else 0.2)");
  analyze->add_option("--window", analyze_req.window, "Width of the window function Delta (default 0.5)");
  analyze->add_option("--r-max", analyze_req.r_max, "Largest separation of maps and cuts (default min(30, L/2 - margin))");
  analyze->add_option("--strip-width", analyze_req.strip_width, "Flow profile strip width (default 1.0)");
  analyze->add_option("--strain-window", analyze_req.strain_window, "Strain window Delta gamma (default 5)");
  analyze->add_option("--grid", analyze_req.grid, "nematic_field cells per side (default 12)");
  analyze->add_flag("--quiet,-q", analyze_req.quiet, "No progress lines");

  // render and plot hand everything after the subcommand to their script.
  auto* render = app.add_subcommand("render", "Snapshots (PNG) and animations (GIF, MP4) of a run: scripts/render.py");
  auto* plot = app.add_subcommand("plot", "Figures of RUN_DIR/analysis into RUN_DIR/plots: scripts/plot.py");
  auto* accuracy = app.add_subcommand(
      "accuracy", "Accuracy-versus-cost study of a scene (docs/accuracy.md): scripts/accuracy.py");
  for (CLI::App* sub : {render, plot, accuracy}) {
    sub->allow_extras();
    sub->set_help_flag();  // --help goes to the script
    sub->footer("Arguments after the subcommand go to the script; --help shows them.");
  }

  SweepRequest sweep_req;
  sweep_req.scripts_dir = scripts_dir();
  auto* sweep = app.add_subcommand("sweep", "Expand a parameter sweep into run directories and run them with "
                                            "Snakemake (docs/operations.md)");
  sweep->add_option("sweep", sweep_req.sweep_file, "Sweep file (TOML)")->required()->check(CLI::ExistingFile);
  sweep->add_option("snakemake_args", sweep_req.snakemake_args, "Further snakemake arguments, after --");
  sweep->add_option("--out,-o", sweep_req.out_dir, "Sweep directory (default: sweep-<sweep file name>)");
  sweep->add_option("--cores,-j", sweep_req.cores, "Runs at a time on this machine (default: all cores)")
      ->check(CLI::PositiveNumber);
  sweep->add_option("--profile", sweep_req.profile, "Snakemake profile directory (Slurm: scripts/sweep/profiles/slurm)")
      ->check(CLI::ExistingDirectory);
  sweep->add_flag("--dry-run,-n", sweep_req.dry_run, "Expand and show what would run; run nothing");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitBadInput;
  }

  std::string command_line;
  for (int i = 0; i < argc; ++i) command_line += (i ? " " : "") + std::string(argv[i]);

  try {
    RunOptions opt;
    opt.threads = threads;
    opt.force = force;
    opt.quiet = quiet;
    opt.command_line = command_line;
    opt.backend = *backend_from_name(backend_name);  // CLI::IsMember(backends) checked the name
    if (!backend_available(opt.backend))
      throw InputError("--backend " + backend_name + ": not in this build (configure with -DSPHEROSHEAR_ENABLE_" +
                       (opt.backend == Backend::Offload ? "OFFLOAD" : "KOKKOS") + "=ON)");
    if (opt.backend == Backend::Offload && (*run || *resume) && threads != 0) {
      // The offload start-up check before any file is written: exit 2 when
      // OMP_TARGET_OFFLOAD=MANDATORY and no device works (host/engine/device_array.hpp).
      const OffloadReport& o = offload_self_check();
      if (!o.ok && !quiet)
        std::fprintf(stderr, "spheroshear: warning: offload self-check: %s; running on the host\n",
                     o.message.c_str());
    }
    if (*run) {
      const Scene scene = scene_path.empty() ? parse_scene(default_scene_toml(), "<built-in default scene>", sets)
                                             : load_scene(scene_path, sets);
      const std::string stem =
          scene_path.empty() ? "default" : std::filesystem::path(scene_path).stem().string();
      if (out_dir.empty()) {
        // Never reuse a directory that holds results: run-<stem>, run-<stem>-2, ...
        out_dir = "run-" + stem;
        for (int k = 2; std::filesystem::exists(out_dir); ++k) out_dir = "run-" + stem + "-" + std::to_string(k);
      }
      opt.out_dir = out_dir;
      if (!quiet) {
        const std::string how = tunes_threads(opt, scene.system.n) ? std::string("the thread count tuned by measurement")
                                : std::to_string(threads < 0 ? auto_threads(scene.system.n) : threads) + " thread(s)";
        std::fprintf(stderr, "spheroshear: running %s into %s with %s\n", scene.source.c_str(),
                     opt.out_dir.c_str(), how.c_str());
      }
      return run_scene(scene, opt);
    }
    if (*validate_cmd) {
      const Scene scene = load_scene(scene_path, sets);
      // Building the initial state proves the packing is reachable.
      setup_simulation(scene, 1);
      std::printf("%s", to_toml(scene).c_str());
      std::fprintf(stderr, "spheroshear: %s is valid\n", scene_path.c_str());
      return kExitOk;
    }
    if (*resume) {
      if (*resume_strain_opt) opt.strain = resume_strain;
      return resume_run(resume_dir, opt);
    }
    if (*summarize) {
      std::optional<double> discard;
      if (summarize_discard == "auto") {
        discard = std::nan("");
      } else if (!summarize_discard.empty()) {
        double v = 0;
        const char* b = summarize_discard.data();
        const auto [end, ec] = std::from_chars(b, b + summarize_discard.size(), v);
        if (ec != std::errc() || end != b + summarize_discard.size() || !(v >= 0) || !std::isfinite(v))
          throw InputError("--discard-strain " + summarize_discard + ": must be a strain >= 0 or auto");
        discard = v;
      }
      const Scene scene = load_scene((std::filesystem::path(summarize_dir) / "scene.toml").string());
      const std::string text = summarize_run(summarize_dir, scene, discard).dump(2) + "\n";
      if (summarize_out.empty())
        std::fputs(text.c_str(), stdout);
      else
        write_text_atomic(summarize_out, text);
      return kExitOk;
    }
    if (*sweep) return run_sweep(sweep_req);
    if (*render) return run_script("render.py", render->remaining());
    if (*plot) return run_script("plot.py", plot->remaining());
    if (*accuracy) {
      // The study runs this very binary for every setting.
      std::vector<std::string> args = accuracy->remaining();
      const std::string self = self_exe_path();
      args.push_back("--binary");
      args.push_back(self.empty() ? std::string(argv[0]) : self);
      return run_script("accuracy.py", args);
    }
    if (*analyze) {
      std::stringstream names(analyze_what);
      for (std::string w; std::getline(names, w, ',');)
        if (!w.empty()) analyze_req.what.push_back(w);
      const std::vector<std::string> files = analyze_run(analyze_req);
      if (!analyze_req.quiet)
        std::fprintf(stderr, "spheroshear: analysis written: %zu files in %s/analysis\n", files.size(),
                     analyze_req.run_dir.c_str());
      return kExitOk;
    }
  } catch (const InputError& e) {
    std::fprintf(stderr, "spheroshear: error: %s\n", e.what());
    return kExitBadInput;
  } catch (const NumericalError& e) {
    std::fprintf(stderr, "spheroshear: numerical failure: %s\n", e.what());
    return kExitNumerical;
  } catch (const IoError& e) {
    std::fprintf(stderr, "spheroshear: I/O error: %s\n", e.what());
    return kExitIo;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "spheroshear: internal error: %s\n", e.what());
    return 1;
  }
  return kExitOk;
}
