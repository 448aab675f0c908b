#include "host/app/run.hpp"

#include <omp.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "host/analysis/analysis.hpp"
#include "host/io/checkpoint.hpp"
#include "host/app/columns.hpp"
#include "host/app/cpu_target.hpp"
#include "host/engine/device_array.hpp"
#include "host/base/errors.hpp"
#include "host/base/files.hpp"
#include "host/base/version.hpp"
#include "host/io/gsd.hpp"
#include "host/setup/simulation.hpp"
#include "host/app/summary.hpp"
#include "host/app/tuning.hpp"
#include "kernels/box.hpp"


namespace spheroshear {

namespace fs = std::filesystem;

namespace {

volatile std::sig_atomic_t g_interrupted = 0;
void on_signal(int) { g_interrupted = 1; }

std::string now_iso() {
  const std::time_t t = std::time(nullptr);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

bool all_finite(const ParticleState& s) {
  for (int i = 0; i < s.size(); ++i)
    if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]) || !std::isfinite(s.theta[i]) ||
        !std::isfinite(s.ux[i]))
      return false;
  return true;
}

class Timeseries {
 public:
  Timeseries(const fs::path& path, bool append) : path_(path) {
    f_ = std::fopen(path.c_str(), append ? "ab" : "wb");
    if (!f_) throw IoError("cannot open " + path.string() + " for writing");
    if (!append) {
      for (std::size_t c = 0; c < std::size(kColumns); ++c)
        std::fprintf(f_, c ? ",%.*s" : "%.*s", static_cast<int>(kColumns[c].name.size()), kColumns[c].name.data());
      std::fprintf(f_, "\n");
      flush();
    }
  }
  ~Timeseries() {
    if (f_) std::fclose(f_);
  }
  void row(const std::vector<double>& v) {
    for (std::size_t c = 0; c < v.size(); ++c) {
      if (c) std::fputc(',', f_);
      if (std::isnan(v[c])) std::fputs("nan", f_);
      else std::fprintf(f_, "%.17g", v[c]);
    }
    std::fputc('\n', f_);
    flush();
  }

 private:
  void flush() {
    if (std::fflush(f_) != 0) throw IoError("cannot write " + path_.string() + " (disk full?)");
  }
  fs::path path_;
  std::FILE* f_ = nullptr;
};

// Stability probe for the fixed-step methods. Contact forces are bounded
// (they saturate with the overlap), so a dt beyond the stability limit never
// overflows: the stiffest contact modes flip sign and grow every step until
// the contacts break, and the run would end with exit code 0 and
// meaningless numbers. Euler and Heun are both stable exactly when
// dt * lambda_max <= 2, lambda_max the largest eigenvalue of the linearised
// overdamped dynamics -dF/dx (mobility 1 in these units). This estimates it
// by power iteration with finite-difference Jacobian products on a copy of
// the state (the run's engine is not touched, so the trajectory does not
// change). The Rayleigh quotient never exceeds lambda_max, so a flag is never
// a false alarm of the estimate itself. Translations only: the torque of a
// near-parallel contact jumps with the sign of the relative angle, a
// discontinuity of the model that chatters at any dt (bounded, see
// docs/accuracy.md) and has no linear limit.
double stiffest_rate(const Engine& e) {
  const int n = e.state().size();
  Engine probe(e.params(), e.state(), e.step_count());
  probe.compute_forces();
  const std::vector<double> f0x = probe.forces_x(), f0y = probe.forces_y();
  const std::vector<double> x0 = e.state().x, y0 = e.state().y;
  const LeesEdwardsBox box = LeesEdwardsBox::make(e.params().lx, e.params().ly, e.gamma());
  // Power iteration on J - shift: a fixed start vector with a component
  // along every mode, so the probe is a function of the state alone.
  auto iterate = [&](double shift) {
    std::vector<double> vx(n), vy(n);
    for (int i = 0; i < n; ++i) {
      vx[i] = std::sin(1.0 + 12.9898 * i);
      vy[i] = std::cos(2.0 + 78.233 * i);
    }
    constexpr double kEps = 1e-7;  // largest displacement: linear, far above rounding
    double rq = 0;
    for (int it = 0; it < 16; ++it) {
      double norm = 0;
      for (int i = 0; i < n; ++i) norm += vx[i] * vx[i] + vy[i] * vy[i];
      norm = std::sqrt(norm);
      if (!(norm > 0)) return shift;  // J v = shift v exactly: no contacts
      ParticleState& s = probe.mutable_state();
      for (int i = 0; i < n; ++i) {
        vx[i] /= norm;
        vy[i] /= norm;
        double x = x0[i] + kEps * vx[i], y = y0[i] + kEps * vy[i];
        box.wrap(x, y);
        s.x[i] = x;
        s.y[i] = y;
      }
      probe.compute_forces();
      rq = 0;
      for (int i = 0; i < n; ++i) {
        const double jx = -(probe.forces_x()[i] - f0x[i]) / kEps - shift * vx[i];
        const double jy = -(probe.forces_y()[i] - f0y[i]) / kEps - shift * vy[i];
        rq += vx[i] * jx + vy[i] * jy;
        vx[i] = jx;
        vy[i] = jy;
      }
    }
    return rq + shift;
  };
  // Overlapping pairs under compression add negative curvature; when that
  // dominates, the first pass finds the most negative eigenvalue mu, and a
  // pass on J - mu (spectrum >= 0) finds lambda_max.
  const double mu = iterate(0);
  return mu >= 0 ? mu : iterate(mu);
}

std::vector<double> sample_row(Engine& e) {
  const Measurement m = e.measure();
  const EngineParams& p = e.params();
  const Sample s{m, e, static_cast<double>(e.state().size()), p.lx * p.ly};
  std::vector<double> row;
  row.reserve(std::size(kColumns));
  for (const Column& c : kColumns) row.push_back(column_value(c, s));
  return row;
}

// A frame of the current state with the per-particle extras in `want`.
GsdFrame make_frame(Engine& e, const Scene& scene, const SystemLayout& layout,
                    const std::vector<std::string>& want) {
  GsdFrame f;
  const ParticleState& s = e.state();
  f.step = static_cast<std::uint64_t>(e.step_count());
  f.lx = e.params().lx;
  f.ly = e.params().ly;
  f.xy = e.gamma();
  f.x = s.x;
  f.y = s.y;
  f.theta = s.theta;
  f.type_id.assign(s.type_id.begin(), s.type_id.end());
  if (scene.system.dispersity == Dispersity::Bidisperse) {
    f.types = {"small", "big"};
    f.type_radius = {layout.small.radius, layout.big.radius};
    f.type_half_length = {layout.small.half_length, layout.big.half_length};
  } else {
    f.types = {"rod"};
    f.type_radius = {layout.small.radius};
    f.type_half_length = {layout.small.half_length};
  }
  if (!want.empty()) {
    e.compute_forces();
    std::vector<double> vx, vy, w;
    e.velocities(vx, vy, w);
    const int n = s.size();
    for (const std::string& name : want) {
      std::vector<double> v;
      if (name == "force" || name == "velocity") {
        const auto& a = name == "force" ? e.forces_x() : vx;
        const auto& b = name == "force" ? e.forces_y() : vy;
        v.resize(2 * static_cast<std::size_t>(n));
        for (int i = 0; i < n; ++i) {
          v[2 * i] = a[i];
          v[2 * i + 1] = b[i];
        }
      } else if (name == "torque") {
        v = e.params().rods ? e.torques() : std::vector<double>(n, 0.0);
      } else if (name == "angular_velocity") {
        v = w;
      }
      f.extras.emplace_back(name, std::move(v));
    }
  }
  f.log_scalars = {{"strain", e.strain()}, {"time", e.time()}};
  return f;
}

class Progress {
 public:
  Progress(std::int64_t start, std::int64_t total, bool quiet)
      : start_(start), total_(total), quiet_(quiet), tty_(isatty(2) != 0), t0_(clock::now()) {}
  void update(std::int64_t step, double strain, bool force_line = false) {
    if (quiet_) return;
    const double el = seconds();
    const double rate = el > 0 ? static_cast<double>(step - start_) / el : 0;
    const double frac = total_ > 0 ? static_cast<double>(step) / static_cast<double>(total_) : 1;
    const double eta = rate > 0 ? static_cast<double>(total_ - step) / rate : 0;
    if (tty_) {
      if (el - last_ < 0.2 && !force_line) return;
      std::fprintf(stderr, "\r[%5.1f%%] strain %.4g  %.0f steps/s  ETA %s   ", 100 * frac, strain, rate,
                   hms(eta).c_str());
      if (force_line) std::fprintf(stderr, "\n");
    } else {
      if (el - last_ < 30 && !force_line && frac < next_frac_) return;
      next_frac_ = std::floor(frac * 10 + 1) / 10;
      std::fprintf(stderr, "progress %.1f%% step %lld strain %.6g steps/s %.0f eta_s %.0f\n", 100 * frac,
                   static_cast<long long>(step), strain, rate, eta);
    }
    last_ = el;
    last_step_ = step;
  }
  // The closing line, unless the last line already showed the final step.
  void finish(std::int64_t step, double strain) {
    if (tty_ || step != last_step_) update(step, strain, true);
  }
  double seconds() const { return std::chrono::duration<double>(clock::now() - t0_).count(); }

 private:
  using clock = std::chrono::steady_clock;
  static std::string hms(double s) {
    const long t = static_cast<long>(s);
    char b[32];
    std::snprintf(b, sizeof b, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
    return b;
  }
  std::int64_t start_, total_;
  bool quiet_, tty_;
  clock::time_point t0_;
  double last_ = -1e9, next_frac_ = 0.1;
  std::int64_t last_step_ = -1;
};

struct LoopResult {
  int code = kExitOk;
  std::string status = "done";
  std::string message;
};

// Where the time loop starts: a fresh run, or the counters of a checkpoint.
struct LoopStart {
  std::int64_t samples = 0, frames = 0;
  bool fresh = true;
  std::string analysis_state;
};

// tuner (may be null): picks each chunk's thread count and caps its length.
LoopResult time_loop(Engine& e, const Scene& scene, const SystemLayout& layout, const fs::path& dir,
                     const LoopStart& start, Progress& progress, ThreadTuner* tuner) {
  const Schedule sch = make_schedule(scene);
  const std::string scene_toml = to_toml(scene);
  std::int64_t samples = start.samples, frames = start.frames;
  const bool fresh = start.fresh;
  // Online analysis: the same code as `spheroshear analyze`, fed the state
  // with velocities at every analysis sample; its accumulators travel in the
  // checkpoint so a resumed run ends with the same results.
  std::unique_ptr<Analyzer> online;
  std::int64_t analysis_every = sch.sample_every;
  if (!scene.sample.observables.empty()) {
    online = std::make_unique<Analyzer>(sample_analysis_options(scene), analysis_system(scene));
    if (!fresh && !start.analysis_state.empty()) online->restore_state(start.analysis_state);
    if (scene.sample.every_strain > 0)
      analysis_every = std::max<std::int64_t>(1, std::llround(scene.sample.every_strain / sch.strain_per_step));
  }
  const std::vector<std::string> analysis_extras = {"velocity", "angular_velocity"};
  Timeseries ts(dir / "timeseries.csv", !fresh);
  std::unique_ptr<GsdWriter> gsd;
  if (sch.frame_every > 0) gsd = std::make_unique<GsdWriter>((dir / "trajectory.gsd").string(), fresh);
  std::int64_t checkpointed_step = start.fresh ? -1 : e.step_count();
  auto checkpoint = [&] {
    Checkpoint cp = make_checkpoint(e, scene_toml);
    cp.samples_written = samples;
    cp.frames_written = frames;
    if (online) cp.analysis_state = online->save_state();
    write_checkpoint((dir / "checkpoint.bin").string(), cp, /*keep_previous=*/true);
    checkpointed_step = cp.step;
  };
  auto outputs = [&](std::int64_t step) {
    if (step % sch.sample_every == 0) {
      ts.row(sample_row(e));
      ++samples;
    }
    if (gsd && step % sch.frame_every == 0) {
      gsd->write_frame(make_frame(e, scene, layout, scene.output.per_particle));
      ++frames;
    }
    if (online && step % analysis_every == 0) online->add_frame(make_frame(e, scene, layout, analysis_extras));
  };
  const bool probe_stability = scene.integrator.method != Method::Adaptive && e.state().size() > 0;
  int probes = 0, unstable_probes = 0;
  auto loop = [&]() -> LoopResult {
    if (fresh) {
      outputs(e.tick());
      checkpoint();
    }
    auto next = [](std::int64_t step, std::int64_t every) { return (step / every + 1) * every; };
    constexpr std::int64_t kChunk = 2000;  // steps between polls of signals and progress
    LoopResult res;
    // The schedule is in ticks of integrator.dt: steps for the fixed methods;
    // the adaptive method lands on each target tick exactly (Engine::advance_to).
    while (e.tick() < sch.total_steps) {
      const std::int64_t s = e.tick();
      std::int64_t target = std::min({sch.total_steps, next(s, sch.sample_every),
                                      next(s, sch.checkpoint_every), s + kChunk});
      if (sch.frame_every > 0) target = std::min(target, next(s, sch.frame_every));
      if (online) target = std::min(target, next(s, analysis_every));
      if (tuner) {
        if (tuner->threads() != e.params().threads) e.set_threads(tuner->threads());
        target = std::min(target, s + tuner->max_steps());
      }
      const auto chunk_start = std::chrono::steady_clock::now();
      const std::int64_t steps_before = e.step_count();
      e.advance_to(target);
      if (tuner)
        tuner->record(e.step_count() - steps_before,
                      std::chrono::duration<double>(std::chrono::steady_clock::now() - chunk_start).count());
      if (!all_finite(e.state())) {
        res.code = kExitNumerical;
        res.status = "numerical failure";
        std::ostringstream dtm;
        dtm << "integrator.dt = " << scene.integrator.dt;
        if (scene.integrator.method == Method::Adaptive)
          dtm << " (adaptive, dt_min = " << scene.integrator.dt_min << ", dt_max = " << scene.integrator.dt_max
              << ")";
        res.message = "non-finite particle state at step " + std::to_string(target) +
                      " (strain " + std::to_string(e.strain()) + "); " + dtm.str() +
                      " may be too large for this packing. The last checkpoint is "
                      "intact: " + (dir / "checkpoint.bin").string();
        return res;
      }
      // Every sample at first (a too large dt shows within a few), then at
      // every checkpoint: ~33 force evaluations and a list build each.
      if (probe_stability && target % sch.sample_every == 0 &&
          (++probes <= 10 || target % sch.checkpoint_every == 0)) {
        const double z = scene.integrator.dt * stiffest_rate(e);
        unstable_probes = z > 2 ? unstable_probes + 1 : 0;
        if (unstable_probes >= 2) {
          res.code = kExitNumerical;
          res.status = "numerical failure";
          std::ostringstream m;
          m << "integrator.dt = " << scene.integrator.dt << " is beyond the stability limit of this packing: "
            << "dt * lambda_max = " << z << " (stable: <= 2) at step " << target << " (strain " << e.strain()
            << "), so the stiffest contact modes grow every step. The limit estimated here is dt < "
            << 2 * scene.integrator.dt / z << " (from a lower bound of lambda_max, so choose at most half of it)"
            << " or use method = \"adaptive\". The checkpoint in " << dir.string() << " is from step "
            << checkpointed_step;
          res.message = m.str();
          return res;
        }
      }
      outputs(target);
      if (target % sch.checkpoint_every == 0 || target == sch.total_steps) checkpoint();
      progress.update(target, e.strain());
      if (g_interrupted) {
        checkpoint();
        res.code = kExitInterrupted;
        res.status = "interrupted";
        res.message = "interrupted at step " + std::to_string(target) + "; checkpoint written, continue with "
                      "`spheroshear resume " + dir.string() + "`";
        return res;
      }
    }
    progress.finish(e.tick(), e.strain());
    if (online) online->write((dir / "analysis").string());
    return res;
  };
  // A failed write (disk full, quota, file-size limit) says what survives.
  try {
    return loop();
  } catch (const IoError& err) {
    std::string what = err.what();
    if (checkpointed_step >= 0)
      what += "\n  nothing before step " + std::to_string(checkpointed_step) + " is lost: the checkpoint in " +
              dir.string() + " is intact; after freeing space continue with `spheroshear resume " + dir.string() +
              "`";
    throw IoError(what);
  }
}

void write_run_json(const fs::path& dir, const RunOptions& opt, const Scene& scene, const Engine& e,
                    std::int64_t start_step, double wall, const LoopResult& r, const std::string& started,
                    const ThreadTuner* tuner, double strain_before) {
  nlohmann::ordered_json j;
  j["program"] = "spheroshear";
  j["version"] = SPHEROSHEAR_VERSION;
  j["git_commit"] = SPHEROSHEAR_GIT_COMMIT;
  j["build_target"] = build_target_json();  // -march and CPU features (host/app/cpu_target.hpp)
  j["command_line"] = opt.command_line;
  j["threads"] = e.params().threads;  // the last count used
  if (tuner) {
    const ThreadTuner::Report t = tuner->report();
    nlohmann::ordered_json steps = nlohmann::ordered_json::object(), us = nlohmann::ordered_json::object();
    for (const auto& [k, v] : t.steps) steps[std::to_string(k)] = v;
    for (const auto& [k, v] : t.last_us_per_step) us[std::to_string(k)] = v;
    j["thread_tuning"] = {{"candidates", t.candidates}, {"trial_phases", t.trial_phases},
                          {"chosen", t.chosen},         {"steps_by_threads", steps},
                          {"last_trial_us_per_step", us}};
  }
  j["backend"] = opt.threads == 0 ? "serial" : to_string(opt.backend);
  if (opt.threads != 0 && opt.backend == Backend::Offload) {
    // The start-up check of this process (host/engine/device_array.hpp), as it ran.
    const OffloadReport& o = offload_self_check();
    j["offload"] = {{"ok", o.ok},          {"device", o.device},         {"devices", o.devices},
                    {"on_device", o.on_device}, {"round_trip", o.round_trip}, {"mandatory", o.mandatory},
                    {"check", o.message}};
  }
  j["started"] = started;
  j["finished"] = now_iso();
  j["status"] = r.status;
  j["exit_code"] = r.code;
  j["start_step"] = start_step;
  j["end_step"] = e.step_count();
  j["total_strain"] = scene.run.strain;
  if (strain_before != scene.run.strain) j["total_strain_raised_from"] = strain_before;
  const double steps = static_cast<double>(e.step_count() - start_step);
  j["wall_time_s"] = wall;
  j["steps_per_second"] = wall > 0 ? steps / wall : 0.0;
  j["particle_steps_per_second"] = wall > 0 ? steps * e.state().size() / wall : 0.0;
  j["neighbor_rebuilds"] = e.rebuilds();
  j["crossing_events"] = e.crossing_events();
  // Integrator cost and controller counters (force evaluations: this
  // invocation's; the adaptive counters: the run's, from its start).
  j["method"] = to_string(e.params().method);
  j["force_evaluations"] = e.force_evaluations();
  if (e.params().method == Method::Adaptive) {
    const AdaptiveState a = e.adaptive_state();
    j["adaptive_rejected"] = a.rejected;
    j["adaptive_dt_min_accepts"] = a.dt_min_accepts;
    j["adaptive_dt_next"] = a.dt;
    j["adaptive_mean_dt"] = e.step_count() > 0 ? a.time / static_cast<double>(e.step_count()) : 0.0;
  }
  // Append to the history of this run directory, one entry per invocation.
  nlohmann::ordered_json all = nlohmann::ordered_json::array();
  const fs::path path = dir / "run.json";
  if (fs::exists(path)) {
    std::ifstream in(path);
    try {
      nlohmann::ordered_json old = nlohmann::ordered_json::parse(in);
      if (old.contains("invocations")) all = old["invocations"];
    } catch (const std::exception&) {
    }
  }
  all.push_back(j);
  nlohmann::ordered_json top = j;
  top["invocations"] = all;
  write_text_atomic(path, top.dump(2) + "\n");
}

// strain_before: the total strain the scene asked for when this invocation
// started (differs from scene.run.strain after `resume --strain`).
int finish(const fs::path& dir, const RunOptions& opt, const Scene& scene, const Engine& e,
           std::int64_t start_step, Progress& progress, const LoopResult& r, const std::string& started,
           const ThreadTuner* tuner, double strain_before) {
  if (r.code == kExitOk) write_summary(dir.string(), scene);
  write_run_json(dir, opt, scene, e, start_step, progress.seconds(), r, started, tuner, strain_before);
  if (!r.message.empty()) std::fprintf(stderr, "spheroshear: %s\n", r.message.c_str());
  if (r.code == kExitOk && !opt.quiet)
    std::fprintf(stderr, "spheroshear: run complete: %s (summary.json, timeseries.csv)\n", dir.c_str());
  return r.code;
}

void install_signals() {
  g_interrupted = 0;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
}

// The tuner of a run whose options ask for one (tunes_threads), else null;
// sets opt.threads to the count the run starts with.
std::unique_ptr<ThreadTuner> start_threads(RunOptions& opt, std::int64_t n) {
  std::unique_ptr<ThreadTuner> t;
  if (tunes_threads(opt, n)) t = std::make_unique<ThreadTuner>(ThreadTuning{thread_candidates(omp_get_num_procs())});
  if (opt.threads < 0) opt.threads = t ? t->threads() : auto_threads(n);
  return t;
}

}  // namespace

// All cores from 1024 particles, one thread below: on the 2-core test machine
// two threads won every run at N = 1024 and 2048 and lost most at N <= 512
// (docs/performance.md, "Two threads on this machine"). Any thread count gives
// the same bits, so the default changes speed only. Where tunes_threads, this
// is only the count of the tuner's first chunk.
int auto_threads(std::int64_t n) { return n < 1024 ? 1 : std::max(1, omp_get_num_procs()); }

bool tunes_threads(const RunOptions& opt, std::int64_t n) {
  return opt.threads < 0 && opt.backend == Backend::OpenMP && omp_get_num_procs() > 1 && n >= 1024;
}

int run_scene(const Scene& scene, const RunOptions& options) {
  RunOptions opt = options;
  const std::unique_ptr<ThreadTuner> tuner = start_threads(opt, scene.system.n);
  const fs::path dir = opt.out_dir;
  std::error_code ec;
  if (fs::exists(dir / "timeseries.csv") || fs::exists(dir / "checkpoint.bin")) {
    if (!opt.force)
      throw InputError("--out " + dir.string() +
                       ": directory already holds a run; resume it with `spheroshear resume " +
                       dir.string() + "`, choose another directory, or pass --force to overwrite");
  }
  fs::create_directories(dir, ec);
  if (ec) throw IoError("cannot create run directory " + dir.string() + ": " + ec.message());
  for (const char* f : {"timeseries.csv", "trajectory.gsd", "checkpoint.bin", "summary.json", "run.json"})
    fs::remove(dir / f, ec);
  const std::string started = now_iso();
  SimulationSetup setup = setup_simulation(scene, opt.threads);
  setup.params.backend = opt.backend;
  write_text_atomic(dir / "scene.toml", to_toml(scene));
  Engine e(setup.params, std::move(setup.state));
  install_signals();
  const Schedule sch = make_schedule(scene);
  Progress progress(0, sch.total_steps, opt.quiet);
  const LoopResult r = time_loop(e, scene, setup.layout, dir, LoopStart{}, progress, tuner.get());
  return finish(dir, opt, scene, e, 0, progress, r, started, tuner.get(), scene.run.strain);
}

namespace {

// Sets run.strain to `to` for `resume --strain`. Refuses a total below the
// strain the checkpoint has reached (its samples would be dropped) and one
// that the scene's own rules reject (e.g. not above run.discard_strain).
void raise_strain(Scene& scene, const Checkpoint& cp, double to) {
  if (!std::isfinite(to) || !(to > 0)) throw InputError("--strain " + shortest(to) + ": must be a positive number");
  Scene raised = scene;
  raised.run.strain = to;
  const Schedule sch = make_schedule(raised);
  const std::int64_t reached = cp.has_adaptive ? cp.adaptive_tick : cp.step;  // in schedule ticks
  if (sch.total_steps < reached)
    throw InputError("--strain " + shortest(to) + ": the run has already reached strain " + shortest(cp.strain_total) +
                     " (step " + std::to_string(cp.step) + "); a lower total would drop computed samples");
  try {
    validate(raised);
  } catch (const InputError& err) {
    throw InputError("--strain " + shortest(to) + ": " + err.what());
  }
  scene = raised;
}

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

}  // namespace

int resume_run(const std::string& dir_s, const RunOptions& options) {
  RunOptions opt = options;
  const fs::path dir = dir_s;
  const fs::path ck = dir / "checkpoint.bin";
  if (!fs::exists(ck) && !fs::exists(previous_checkpoint_path(ck.string())))
    throw InputError(dir_s + ": no checkpoint.bin; is this a spheroshear run directory?");
  const std::string started = now_iso();
  const CheckpointChoice choice = read_checkpoint_or_previous(ck.string());
  const Checkpoint& cp = choice.checkpoint;
  if (!choice.problem.empty()) {
    // Set the bad file aside, never delete it: the next checkpoint written
    // must not demote it to "previous" over the good one it is resuming from.
    std::error_code ec;
    if (fs::exists(ck)) {
      const fs::path aside = dir / ("checkpoint.corrupt." + std::to_string(::time(nullptr)) + ".bin");
      fs::rename(ck, aside, ec);
      if (ec) throw IoError("cannot move the unusable " + ck.string() + " aside: " + ec.message());
      std::fprintf(stderr, "spheroshear: warning: %s\nspheroshear: moved it to %s; resuming from %s (step %lld)\n",
                   choice.problem.c_str(), aside.c_str(), choice.path.c_str(), static_cast<long long>(cp.step));
    } else {
      std::fprintf(stderr, "spheroshear: warning: %s; resuming from %s (step %lld)\n", choice.problem.c_str(),
                   choice.path.c_str(), static_cast<long long>(cp.step));
    }
  }
  Scene scene = parse_scene(cp.scene_toml, ck.string() + " (embedded scene)");
  // Keep the scene's first source, so the checkpoints and scene.toml this
  // invocation writes hold the text of a run that was never interrupted.
  if (std::string src = resolved_source(cp.scene_toml); !src.empty()) scene.source = src;
  const double strain_before = scene.run.strain;
  if ((!opt.strain || *opt.strain == scene.run.strain) && finished_with(dir, cp, scene.run.strain)) {
    // Finished work is never rewritten: a workflow that reruns a job it had
    // marked incomplete (a sweep interrupted as the run ended) finds it done.
    std::fprintf(stderr,
                 "spheroshear: %s finished at strain %s; nothing to resume (`--strain S` raises its total)\n",
                 dir_s.c_str(), shortest(scene.run.strain).c_str());
    return kExitOk;
  }
  if (opt.strain) raise_strain(scene, cp, *opt.strain);
  const std::unique_ptr<ThreadTuner> tuner = start_threads(opt, scene.system.n);
  truncate_csv(dir / "timeseries.csv", cp.samples_written);
  const Schedule sch = make_schedule(scene);
  if (opt.strain && scene.run.strain != strain_before) {
    // The new total goes into scene.toml and the checkpoint at once, so a
    // plain `resume` after an interruption keeps heading for it.
    Checkpoint raised = cp;
    raised.scene_toml = to_toml(scene);
    write_checkpoint(ck.string(), raised, /*keep_previous=*/true);
    write_text_atomic(dir / "scene.toml", raised.scene_toml);
  }
  if (sch.frame_every > 0) truncate_gsd(dir / "trajectory.gsd", cp.frames_written);
  Engine e = engine_from_checkpoint(scene, cp, opt.threads, opt.backend);
  const SystemLayout layout = make_layout(scene);
  install_signals();
  Progress progress(e.tick(), sch.total_steps, opt.quiet);
  LoopResult r;
  if (e.tick() < sch.total_steps)
    r = time_loop(e, scene, layout, dir, LoopStart{cp.samples_written, cp.frames_written, false, cp.analysis_state},
                  progress, tuner.get());
  return finish(dir, opt, scene, e, cp.step, progress, r, started, tuner.get(),
                strain_before);  // start_step: accepted steps
}

}  // namespace spheroshear
