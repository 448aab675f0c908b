// spheroshear command line: run, validate, resume, analyze, render, plot,
// accuracy (the last three run scripts/render.py, scripts/plot.py and
// scripts/accuracy.py), sweep (Snakemake, host/app/sweep.hpp). Maps the host layer's
// error types to exit codes (host/base/errors.hpp): 0 done, 2 bad input,
// 3 numerical failure, 4 I/O failure, 130 interrupted after a checkpoint.
#include <execinfo.h>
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

// A fatal signal (a fault of this process, or SIGSEGV, SIGBUS, SIGFPE or
// SIGILL sent to it) says which, where or from whom, and the call stack on
// stderr, then dies of the same signal, so that a batch log, where the exit
// status may be all else that is left, tells what ended the run. Only async-signal-safe calls; the frames are symbolised by
// glibc from the dynamic symbol table (addr2line on the addresses for more).
void on_fault(int sig, siginfo_t* info, void*) {
  char buf[160];
  const char* name = sig == SIGSEGV ? "SIGSEGV" : sig == SIGBUS ? "SIGBUS" : sig == SIGFPE ? "SIGFPE" : "SIGILL";
  // si_code <= 0: sent (kill, raise), so si_addr holds no address.
  const int len = info && info->si_code <= 0
                      ? std::snprintf(buf, sizeof buf, "spheroshear: fatal %s sent by process %d; call stack:\n",
                                      name, static_cast<int>(info->si_pid))
                      : std::snprintf(buf, sizeof buf, "spheroshear: fatal %s (si_code %d) at address %p; call stack:\n",
                                      name, info ? info->si_code : 0, info ? info->si_addr : nullptr);
  if (len > 0) (void)!write(STDERR_FILENO, buf, static_cast<std::size_t>(len));
  void* frames[64];
  backtrace_symbols_fd(frames, backtrace(frames, 64), STDERR_FILENO);
  signal(sig, SIG_DFL);
  raise(sig);
}

// Sanitizer builds keep the sanitizer's own, richer report.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SPHEROSHEAR_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define SPHEROSHEAR_SANITIZED 1
#endif
#endif

void report_faults() {
#ifdef SPHEROSHEAR_SANITIZED
  return;
#endif
  // Its own stack, so that a stack overflow is reported too.
  static char alt[1 << 16];
  stack_t ss{};
  ss.ss_sp = alt;
  ss.ss_size = sizeof alt;
  sigaltstack(&ss, nullptr);
  void* warm[1];
  backtrace(warm, 1);  // loads libgcc now, not inside the handler
  struct sigaction sa {};
  sa.sa_sigaction = on_fault;
  sa.sa_flags = SA_SIGINFO | SA_ONSTACK | SA_RESETHAND;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL}) sigaction(sig, &sa, nullptr);
}

// The command line's values, bound to CLI11 options: set up once in main
// and never moved, since the options hold pointers into it.
struct Commands {
  std::string scene_path, out_dir, resume_dir;
  std::vector<std::string> sets;
  int threads = -1;        // --threads: the most threads the tuner may pick; -1: none given
  int fixed_threads = -1;  // --fixed-threads: exactly this count, never tuned; -1: none given
  std::string backend_name = to_string(default_backend());
  bool force = false, quiet = false;
  double resume_strain = 0;
  CLI::Option* resume_strain_opt = nullptr;
  std::string summarize_dir, summarize_discard, summarize_out;
  AnalyzeRequest analyze_req;
  std::string analyze_what = "all";
  SweepRequest sweep_req;
  CLI::App *run = nullptr, *validate = nullptr, *resume = nullptr, *summarize = nullptr, *analyze = nullptr,
           *render = nullptr, *plot = nullptr, *accuracy = nullptr, *sweep = nullptr;
};

// run, validate and resume: the commands that build a simulation.
void add_simulation_commands(CLI::App& app, Commands& c) {
  const std::vector<std::string> backends = {to_string(Backend::Serial), to_string(Backend::OpenMP),
                                             to_string(Backend::Kokkos), to_string(Backend::Offload)};
  const char* threads_help =
      "At most N OpenMP threads: the count is picked by measurement (1 to N) and picked again while the run "
      "runs, every 30 s and when its steps take twice as long; 1 = one thread, 0 = serial launcher "
      "(default: 1 below 1024 particles, else at most all cores)";
  const char* fixed_help = "Exactly N OpenMP threads, never re-tuned (benchmarks; 0 = serial launcher)";
  const char* backend_help = "Kernel launcher: serial, openmp, kokkos or offload (a Kokkos or offload build)";

  c.run = app.add_subcommand("run", "Run a scene (the built-in default scene when none is given)");
  c.run->add_option("scene", c.scene_path, "Scene file (TOML)")->check(CLI::ExistingFile);
  c.run->add_option("--out,-o", c.out_dir, "Run directory (default: the first free run-<scene name>[-k])");
  CLI::Option* run_threads =
      c.run->add_option("--threads,-t", c.threads, threads_help)->check(CLI::Range(0, 4096).description("0 to 4096"));
  c.run->add_option("--fixed-threads", c.fixed_threads, fixed_help)
      ->check(CLI::Range(0, 4096).description("0 to 4096"))
      ->excludes(run_threads);
  c.run->add_option("--backend", c.backend_name, backend_help)->check(CLI::IsMember(backends));
  c.run->add_option("--set", c.sets, "Override a scene key: section.key=value (repeatable)");
  c.run->add_flag("--force", c.force, "Overwrite a run directory that already holds a run");
  c.run->add_flag("--quiet,-q", c.quiet, "No progress lines");

  c.validate = app.add_subcommand("validate", "Check a scene and print it resolved, with all defaults");
  c.validate->add_option("scene", c.scene_path, "Scene file (TOML)")->required()->check(CLI::ExistingFile);
  c.validate->add_option("--set", c.sets, "Override a scene key: section.key=value (repeatable)");

  c.resume = app.add_subcommand(
      "resume", "Continue a run from its last checkpoint to its total strain (or a raised one: --strain)");
  c.resume->add_option("dir", c.resume_dir, "Run directory")->required()->check(CLI::ExistingDirectory);
  CLI::Option* resume_threads =
      c.resume->add_option("--threads,-t", c.threads, threads_help)->check(CLI::Range(0, 4096).description("0 to 4096"));
  c.resume->add_option("--fixed-threads", c.fixed_threads, fixed_help)
      ->check(CLI::Range(0, 4096).description("0 to 4096"))
      ->excludes(resume_threads);
  c.resume->add_flag("--quiet,-q", c.quiet, "No progress lines");
  c.resume->add_option("--backend", c.backend_name, backend_help)->check(CLI::IsMember(backends));
  c.resume_strain_opt = c.resume->add_option(
      "--strain", c.resume_strain,
      "Raise the run's total strain to this value (the outputs equal those of a run asked for it from the start)");
}

// summarize, analyze, and the script-backed render, plot and accuracy.
void add_analysis_commands(CLI::App& app, Commands& c) {
  c.summarize = app.add_subcommand(
      "summarize", "Steady-state means and errors of a run's timeseries.csv from another discarded strain");
  c.summarize->add_option("dir", c.summarize_dir, "Run directory")->required()->check(CLI::ExistingDirectory);
  c.summarize->add_option("--discard-strain", c.summarize_discard,
                          "Strain to discard, or auto: where the steady-state test (MSER-5) puts the end of the "
                          "transient (default: the scene's run.discard_strain)");
  c.summarize->add_option("--out,-o", c.summarize_out, "Write the JSON here (default: standard output)");

  AnalyzeRequest& a = c.analyze_req;
  c.analyze = app.add_subcommand("analyze", "Compute the observables of a run directory into RUN_DIR/analysis");
  c.analyze->add_option("dir", a.run_dir, "Run directory")->required()->check(CLI::ExistingDirectory);
  c.analyze->add_option("--what", c.analyze_what, "Observables, comma separated, or all (docs/analysis.md)");
  c.analyze->add_option("--from-strain", a.from_strain,
                        "Ensemble averages from this strain (default: run.discard_strain)");
  c.analyze->add_option("--bin-width", a.bin_width,
                        "C_n bin width and cut spacing (default 0.1 for alpha < 1, else 0.2)");
  c.analyze->add_option("--window", a.window, "Width of the window function Delta (default 0.5)");
  c.analyze->add_option("--r-max", a.r_max, "Largest separation of maps and cuts (default min(30, L/2 - margin))");
  c.analyze->add_option("--strip-width", a.strip_width, "Flow profile strip width (default 1.0)");
  c.analyze->add_option("--strain-window", a.strain_window, "Strain window Delta gamma (default 5)");
  c.analyze->add_option("--grid", a.grid, "nematic_field cells per side (default 12)");
  c.analyze->add_flag("--quiet,-q", a.quiet, "No progress lines");

  // render and plot hand everything after the subcommand to their script.
  c.render = app.add_subcommand("render", "Snapshots (PNG) and animations (GIF, MP4) of a run: scripts/render.py");
  c.plot = app.add_subcommand("plot", "Figures of RUN_DIR/analysis into RUN_DIR/plots: scripts/plot.py");
  c.accuracy = app.add_subcommand(
      "accuracy", "Accuracy-versus-cost study of a scene (docs/accuracy.md): scripts/accuracy.py");
  for (CLI::App* sub : {c.render, c.plot, c.accuracy}) {
    sub->allow_extras();
    sub->set_help_flag();  // --help goes to the script
    sub->footer("Arguments after the subcommand go to the script; --help shows them.");
  }
}

void add_sweep_command(CLI::App& app, Commands& c) {
  SweepRequest& r = c.sweep_req;
  r.scripts_dir = scripts_dir();
  c.sweep = app.add_subcommand("sweep", "Expand a parameter sweep into run directories and run them with "
                                        "Snakemake (docs/operations.md)");
  c.sweep->add_option("sweep", r.sweep_file, "Sweep file (TOML)")->required()->check(CLI::ExistingFile);
  c.sweep->add_option("snakemake_args", r.snakemake_args, "Further snakemake arguments, after --");
  c.sweep->add_option("--out,-o", r.out_dir, "Sweep directory (default: sweep-<sweep file name>)");
  c.sweep->add_option("--cores,-j", r.cores, "Runs at a time on this machine (default: all cores)")
      ->check(CLI::PositiveNumber);
  c.sweep->add_option("--profile", r.profile, "Snakemake profile directory (Slurm: scripts/sweep/profiles/slurm)")
      ->check(CLI::ExistingDirectory);
  c.sweep->add_flag("--dry-run,-n", r.dry_run, "Expand and show what would run; run nothing");
}

RunOptions run_options(const Commands& c, const std::string& command_line) {
  RunOptions opt;
  opt.threads = c.fixed_threads >= 0 ? c.fixed_threads : c.threads;
  opt.threads_at_most = c.fixed_threads < 0;
  opt.force = c.force;
  opt.quiet = c.quiet;
  opt.command_line = command_line;
  opt.backend = *backend_from_name(c.backend_name);  // CLI::IsMember(backends) checked the name
  if (!backend_available(opt.backend))
    throw InputError("--backend " + c.backend_name + ": not in this build (configure with -DSPHEROSHEAR_ENABLE_" +
                     (opt.backend == Backend::Offload ? "OFFLOAD" : "KOKKOS") + "=ON)");
  if (opt.backend == Backend::Offload && (*c.run || *c.resume) && opt.threads != 0) {
    // The offload start-up check before any file is written: exit 2 when
    // OMP_TARGET_OFFLOAD=MANDATORY and no device works (host/engine/device_array.hpp).
    const OffloadReport& o = offload_self_check();
    if (!o.ok && !c.quiet)
      std::fprintf(stderr, "spheroshear: warning: offload self-check: %s; running on the host\n", o.message.c_str());
  }
  return opt;
}

int run_command(const Commands& c, RunOptions opt) {
  const Scene scene = c.scene_path.empty() ? parse_scene(default_scene_toml(), "<built-in default scene>", c.sets)
                                           : load_scene(c.scene_path, c.sets);
  const std::string stem = c.scene_path.empty() ? "default" : std::filesystem::path(c.scene_path).stem().string();
  opt.out_dir = c.out_dir;
  if (opt.out_dir.empty()) {
    // Never reuse a directory that holds results: run-<stem>, run-<stem>-2, ...
    opt.out_dir = "run-" + stem;
    for (int k = 2; std::filesystem::exists(opt.out_dir); ++k) opt.out_dir = "run-" + stem + "-" + std::to_string(k);
  }
  if (!c.quiet) {
    const std::string how =
        tunes_threads(opt, scene.system.n)
            ? std::string("the thread count tuned by measurement") +
                  (opt.threads > 0 ? " (at most " + std::to_string(opt.threads) + ")" : std::string())
            : std::to_string(opt.threads < 0 ? auto_threads(scene.system.n) : opt.threads) + " thread(s)";
    std::fprintf(stderr, "spheroshear: running %s into %s with %s\n", scene.source.c_str(), opt.out_dir.c_str(),
                 how.c_str());
  }
  return run_scene(scene, opt);
}

int summarize_command(const Commands& c) {
  std::optional<double> discard;
  if (c.summarize_discard == "auto") {
    discard = std::nan("");
  } else if (!c.summarize_discard.empty()) {
    double v = 0;
    const std::string& d = c.summarize_discard;
    const auto [end, ec] = std::from_chars(d.data(), d.data() + d.size(), v);
    if (ec != std::errc() || end != d.data() + d.size() || !(v >= 0) || !std::isfinite(v))
      throw InputError("--discard-strain " + d + ": must be a strain >= 0 or auto");
    discard = v;
  }
  const Scene scene = load_scene((std::filesystem::path(c.summarize_dir) / "scene.toml").string());
  const std::string text = summarize_run(c.summarize_dir, scene, discard).dump(2) + "\n";
  if (c.summarize_out.empty())
    std::fputs(text.c_str(), stdout);
  else
    write_text_atomic(c.summarize_out, text);
  return kExitOk;
}

int analyze_command(Commands& c) {
  std::stringstream names(c.analyze_what);
  for (std::string w; std::getline(names, w, ',');)
    if (!w.empty()) c.analyze_req.what.push_back(w);
  const std::vector<std::string> files = analyze_run(c.analyze_req);
  if (!c.analyze_req.quiet)
    std::fprintf(stderr, "spheroshear: analysis written: %zu files in %s/analysis\n", files.size(),
                 c.analyze_req.run_dir.c_str());
  return kExitOk;
}

// The parsed command, run; the host layer's errors become exit codes.
int dispatch(Commands& c, const std::string& command_line, const char* argv0) {
  try {
    const RunOptions opt = run_options(c, command_line);
    if (*c.run) return run_command(c, opt);
    if (*c.validate) {
      const Scene scene = load_scene(c.scene_path, c.sets);
      // Building the initial state proves the packing is reachable.
      setup_simulation(scene, 1);
      std::printf("%s", to_toml(scene).c_str());
      std::fprintf(stderr, "spheroshear: %s is valid\n", c.scene_path.c_str());
      return kExitOk;
    }
    if (*c.resume) {
      RunOptions r = opt;
      if (*c.resume_strain_opt) r.strain = c.resume_strain;
      return resume_run(c.resume_dir, r);
    }
    if (*c.summarize) return summarize_command(c);
    if (*c.sweep) return run_sweep(c.sweep_req);
    if (*c.render) return run_script("render.py", c.render->remaining());
    if (*c.plot) return run_script("plot.py", c.plot->remaining());
    if (*c.accuracy) {
      // The study runs this very binary for every setting.
      std::vector<std::string> args = c.accuracy->remaining();
      const std::string self = self_exe_path();
      args.push_back("--binary");
      args.push_back(self.empty() ? std::string(argv0) : self);
      return run_script("accuracy.py", args);
    }
    if (*c.analyze) return analyze_command(c);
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

}  // namespace

int main(int argc, char** argv) {
  // A file-size limit (ulimit -f, batch systems) then fails the write with
  // EFBIG, reported as an I/O error (exit 4) with the checkpoint intact,
  // instead of killing the process mid-write.
  std::signal(SIGXFSZ, SIG_IGN);
  report_faults();
  CLI::App app{"spheroshear: sheared 2D soft spherocylinders with Lees-Edwards boundaries"};
  app.set_version_flag("--version", std::string("spheroshear ") + SPHEROSHEAR_VERSION + " (" +
                                        SPHEROSHEAR_GIT_COMMIT + ")");
  app.require_subcommand(1);
  Commands c;
  add_simulation_commands(app, c);
  add_analysis_commands(app, c);
  add_sweep_command(app, c);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitBadInput;
  }
  std::string command_line;
  for (int i = 0; i < argc; ++i) command_line += (i ? " " : "") + std::string(argv[i]);
  return dispatch(c, command_line, argv[0]);
}
