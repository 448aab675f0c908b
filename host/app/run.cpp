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
#include <functional>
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
#include "host/app/run_dir.hpp"
#include "host/app/triggers.hpp"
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
double stiffest_rate(StateCache& cache) {
  Engine& e = cache.engine();
  const int n = e.state().size();
  Engine probe(e.params(), e.state(), e.step_count());
  cache.forces();  // the state's own forces: those the samples of this tick take too
  const std::vector<double> f0x = e.forces_x(), f0y = e.forces_y();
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

std::vector<double> sample_values(StateCache& cache) {
  const Measurement& m = cache.measurement();
  Engine& e = cache.engine();
  const EngineParams& p = e.params();
  const Sample s{m, e, static_cast<double>(e.state().size()), p.lx * p.ly};
  std::vector<double> row;
  row.reserve(std::size(kColumns));
  for (const Column& c : kColumns) row.push_back(column_value(c, s));
  return row;
}

// A frame of the current state with the per-particle extras in `want`.
GsdFrame make_frame(StateCache& cache, const Scene& scene, const SystemLayout& layout,
                    const std::vector<std::string>& want) {
  Engine& e = cache.engine();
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
    const StateCache::Velocities& vel = cache.velocities();  // the forces of the state with them
    const std::vector<double>&vx = vel.vx, &vy = vel.vy, &w = vel.w;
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
  // show: where the reports go (every chunk end, no rate limit); null: the
  // CLI's lines on stderr, limited as below.
  Progress(std::int64_t start, std::int64_t total, bool quiet,
           std::function<void(const ProgressInfo&)> show = nullptr)
      : start_(start), total_(total), quiet_(quiet), tty_(isatty(2) != 0), t0_(clock::now()),
        show_(std::move(show)) {}
  void update(std::int64_t step, double strain, bool force_line = false) {
    if (quiet_) return;
    const double el = seconds();
    const double rate = el > 0 ? static_cast<double>(step - start_) / el : 0;
    const double frac = total_ > 0 ? static_cast<double>(step) / static_cast<double>(total_) : 1;
    const double eta = rate > 0 ? static_cast<double>(total_ - step) / rate : 0;
    if (show_) {
      show_(ProgressInfo{step, strain, frac, rate, eta, force_line});
      last_step_ = step;
      return;
    }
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
    if (show_ || tty_ || step != last_step_) update(step, strain, true);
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
  std::function<void(const ProgressInfo&)> show_;
  double last_ = -1e9, next_frac_ = 0.1;
  std::int64_t last_step_ = -1;
};

void write_run_json(const fs::path& dir, const RunOptions& opt, const Scene& scene, const Engine& e,
                    std::int64_t start_step, double wall, const Stop& r, const std::string& started,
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
    // Every trial phase, what led to it and what it chose (docs/operations.md, "Threads").
    nlohmann::ordered_json retunes = nlohmann::ordered_json::array();
    for (const ThreadTuner::Retune& r : t.retunes) {
      nlohmann::ordered_json x;
      x["step"] = r.step;
      x["reason"] = r.reason;
      x["threads_before"] = r.threads_before;
      if (r.reason == "period") x["stepping_seconds"] = r.stepping_seconds;
      if (r.reason == "slowdown") {
        x["reference_us_per_step"] = r.reference_us_per_step;
        x["slow_us_per_step"] = r.slow_us_per_step;
      }
      nlohmann::ordered_json trial = nlohmann::ordered_json::object();
      for (const auto& [k, v] : r.trial_us_per_step) trial[std::to_string(k)] = v;
      x["trial_us_per_step"] = trial;
      x["decided_step"] = r.decided_step >= 0 ? nlohmann::ordered_json(r.decided_step) : nlohmann::ordered_json();
      x["chosen"] = r.chosen >= 0 ? nlohmann::ordered_json(r.chosen) : nlohmann::ordered_json();
      retunes.push_back(std::move(x));
    }
    j["thread_tuning"] = {{"candidates", t.candidates}, {"trial_phases", t.trial_phases},
                          {"chosen", t.chosen},         {"steps_by_threads", steps},
                          {"last_trial_us_per_step", us}, {"retunes", retunes}};
    if (t.retunes_dropped > 0) j["thread_tuning"]["retunes_dropped"] = t.retunes_dropped;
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


void install_signals() {
  g_interrupted = 0;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
}

// The tuner of a run whose options ask for one (tunes_threads), else null;
// sets opt.threads to the count the run starts with.
std::unique_ptr<ThreadTuner> start_threads(RunOptions& opt, std::int64_t n) {
  std::unique_ptr<ThreadTuner> t;
  if (tunes_threads(opt, n)) {
    ThreadTuning tuning{thread_candidates(opt.threads < 0 ? omp_get_num_procs() : opt.threads)};
    tuning.injected = slowdown_rules_from_env();
    t = std::make_unique<ThreadTuner>(std::move(tuning));
    opt.threads = t->threads();
  } else if (opt.threads < 0) {
    opt.threads = auto_threads(n);
  }
  return t;
}

// Sets run.strain to `to` for `resume --strain`. Refuses a total below the
// strain the run has reached (its samples would be dropped) and one that the
// scene's own rules reject (e.g. not above run.discard_strain).
// reached_tick: in schedule ticks; step and strain: for the message.
void raise_strain(Scene& scene, std::int64_t reached_tick, std::int64_t step, double strain, double to) {
  if (!std::isfinite(to) || !(to > 0)) throw InputError("--strain " + shortest(to) + ": must be a positive number");
  Scene raised = scene;
  raised.run.strain = to;
  const Schedule sch = make_schedule(raised);
  if (sch.total_steps < reached_tick)
    throw InputError("--strain " + shortest(to) + ": the run has already reached strain " + shortest(strain) +
                     " (step " + std::to_string(step) + "); a lower total would drop computed samples");
  try {
    validate(raised);
  } catch (const InputError& err) {
    throw InputError("--strain " + shortest(to) + ": " + err.what());
  }
  scene = raised;
}
void raise_strain(Scene& scene, const Checkpoint& cp, double to) {
  raise_strain(scene, cp.has_adaptive ? cp.adaptive_tick : cp.step, cp.step, cp.strain_total, to);
}

}  // namespace

// All cores from 1024 particles, one thread below: on the 2-core test machine
// two threads won every run at N = 1024 and 2048 and lost most at N <= 512
// (docs/performance.md, "Two threads on this machine"). Any thread count gives
// the same bits, so the default changes speed only. Where tunes_threads, the
// tuner's first chunk runs all cores and its trials pick the count.
int auto_threads(std::int64_t n) { return n < 1024 ? 1 : std::max(1, omp_get_num_procs()); }

bool tunes_threads(const RunOptions& opt, std::int64_t n) {
  if (opt.backend != Backend::OpenMP) return false;
  if (opt.threads < 0) return auto_threads(n) > 1;
  return opt.threads_at_most && opt.threads > 1;
}


struct Run::Impl {
  Scene scene;
  RunOptions opt;
  std::unique_ptr<ThreadTuner> tuner;
  SystemLayout layout;
  std::unique_ptr<Engine> e;
  std::unique_ptr<StateCache> cache;
  std::vector<Trigger> user;
  std::function<bool()> interrupt = [] { return g_interrupted != 0; };
  std::function<void(const ProgressInfo&)> show;
  bool finished = false;

  // The run directory ("" without one) and what its files have taken so far.
  fs::path dir;
  bool fresh = false;  // the next advance starts it (scene.toml only so far)
  std::unique_ptr<Timeseries> ts;
  std::unique_ptr<GsdWriter> gsd;
  std::unique_ptr<Analyzer> online;
  std::int64_t samples = 0, frames = 0, checkpointed_step = -1;
  std::string analysis_state;          // the resumed checkpoint's, until the analyzer is made
  std::optional<Checkpoint> resumed;   // while nothing has run since resume
  std::string started;                 // of the next run.json entry
  double strain_before = 0;            // run.strain when this invocation started
  int probes = 0, unstable_probes = 0;

  Engine& engine() { return *e; }
  void checkpoint(const std::string& scene_toml) {
    Checkpoint cp = make_checkpoint(*e, scene_toml);
    cp.samples_written = samples;
    cp.frames_written = frames;
    if (online) cp.analysis_state = online->save_state();
    write_checkpoint((dir / "checkpoint.bin").string(), cp, /*keep_previous=*/true);
    checkpointed_step = cp.step;
  }
  // The writers of the directory, opened at the first advance.
  void open_files(const Schedule& sch) {
    if (ts) return;
    ts = std::make_unique<Timeseries>(dir / "timeseries.csv", !fresh);
    if (sch.frame_every > 0) gsd = std::make_unique<GsdWriter>((dir / "trajectory.gsd").string(), fresh);
    // Online analysis: the same code as `spheroshear analyze`, fed the state
    // with velocities at every analysis sample; its accumulators travel in the
    // checkpoint so a resumed run ends with the same results.
    if (!scene.sample.observables.empty()) {
      online = std::make_unique<Analyzer>(sample_analysis_options(scene), analysis_system(scene));
      if (!fresh && !analysis_state.empty()) online->restore_state(analysis_state);
    }
    analysis_state.clear();
  }
  std::int64_t analysis_every(const Schedule& sch) const {
    if (scene.sample.every_strain > 0)
      return std::max<std::int64_t>(1, std::llround(scene.sample.every_strain / sch.strain_per_step));
    return sch.sample_every;
  }
  std::vector<Trigger> triggers(const Schedule& sch, Progress& progress);
};

// The run's own triggers, in the order they fire at a tick: the finite
// check, the stability probe, sample, frame, online analysis, checkpoint,
// the user's, progress, the interrupt poll.
std::vector<Trigger> Run::Impl::triggers(const Schedule& sch, Progress& progress) {
  std::vector<Trigger> t;
  using Start = Trigger::Start;
  const std::string scene_toml = to_toml(scene);
  const bool has_dir = !dir.empty();
  t.push_back({"finite", 0, Start::No, false, true, false, false, [this](Tick& k) -> std::optional<Stop> {
                 if (all_finite(k.engine().state())) return std::nullopt;
                 std::ostringstream dtm;
                 dtm << "integrator.dt = " << scene.integrator.dt;
                 if (scene.integrator.method == Method::Adaptive)
                   dtm << " (adaptive, dt_min = " << scene.integrator.dt_min
                       << ", dt_max = " << scene.integrator.dt_max << ")";
                 std::string msg = "non-finite particle state at step " + std::to_string(k.tick) + " (strain " +
                                   std::to_string(k.engine().strain()) + "); " + dtm.str() +
                                   " may be too large for this packing.";
                 if (!dir.empty()) msg += " The last checkpoint is intact: " + (dir / "checkpoint.bin").string();
                 return Stop{kExitNumerical, "numerical failure", msg};
               }});
  // Every sample at first (a too large dt shows within a few), then at
  // every checkpoint: ~33 force evaluations and a list build each.
  if (scene.integrator.method != Method::Adaptive && e->state().size() > 0)
    t.push_back({"stability probe", sch.sample_every, Start::No, false, false, false, false,
                 [this, &sch](Tick& k) -> std::optional<Stop> {
                   if (!(++probes <= 10 || k.tick % sch.checkpoint_every == 0)) return std::nullopt;
                   const double z = scene.integrator.dt * stiffest_rate(k.cache);
                   unstable_probes = z > 2 ? unstable_probes + 1 : 0;
                   if (unstable_probes < 2) return std::nullopt;
                   std::ostringstream m;
                   m << "integrator.dt = " << scene.integrator.dt
                     << " is beyond the stability limit of this packing: "
                     << "dt * lambda_max = " << z << " (stable: <= 2) at step " << k.tick << " (strain "
                     << k.engine().strain() << "), so the stiffest contact modes grow every step. The limit estimated "
                     << "here is dt < " << 2 * scene.integrator.dt / z
                     << " (from a lower bound of lambda_max, so choose at most half of it)"
                     << " or use method = \"adaptive\".";
                   if (!dir.empty()) m << " The checkpoint in " << dir.string() << " is from step " << checkpointed_step;
                   return Stop{kExitNumerical, "numerical failure", m.str()};
                 }});
  const std::int64_t a_every = analysis_every(sch);
  if (has_dir) {
    t.push_back({"sample", sch.sample_every, Start::OnPeriod, false, false, false, true,
                 [this](Tick& k) -> std::optional<Stop> {
                   ts->row(sample_values(k.cache));
                   ++samples;
                   return std::nullopt;
                 }});
    if (gsd)
      t.push_back({"frame", sch.frame_every, Start::OnPeriod, false, false, false, false,
                   [this](Tick& k) -> std::optional<Stop> {
                     gsd->write_frame(make_frame(k.cache, scene, layout, scene.output.per_particle));
                     ++frames;
                     return std::nullopt;
                   }});
    if (online) {
      t.push_back({"analysis", a_every, Start::OnPeriod, false, false, false, false,
                   [this](Tick& k) -> std::optional<Stop> {
                     static const std::vector<std::string> extras = {"velocity", "angular_velocity"};
                     online->add_frame(make_frame(k.cache, scene, layout, extras));
                     return std::nullopt;
                   }});
    }
    t.push_back({"checkpoint", sch.checkpoint_every, Start::Always, true, false, false, false,
                 [this, scene_toml](Tick&) -> std::optional<Stop> {
                   checkpoint(scene_toml);
                   return std::nullopt;
                 }});
  } else {
    // No files, but the chunks end where the CLI's do, so that an adaptive
    // run (which lands on every chunk end) takes the CLI's steps.
    auto none = [](Tick&) -> std::optional<Stop> { return std::nullopt; };
    t.push_back({"sample ticks", sch.sample_every, Start::No, false, false, false, false, none});
    if (sch.frame_every > 0) t.push_back({"frame ticks", sch.frame_every, Start::No, false, false, false, false, none});
    if (!scene.sample.observables.empty())
      t.push_back({"analysis ticks", a_every, Start::No, false, false, false, false, none});
    t.push_back({"checkpoint ticks", sch.checkpoint_every, Start::No, false, false, false, false, none});
  }
  for (const Trigger& u : user) t.push_back(u);
  t.push_back({"progress", 0, Start::No, false, true, true, false, [&progress](Tick& k) -> std::optional<Stop> {
                 if (k.done) progress.finish(k.tick, k.engine().strain());
                 else progress.update(k.tick, k.engine().strain());
                 return std::nullopt;
               }});
  t.push_back({"interrupt", 0, Start::No, false, true, false, false,
               [this, scene_toml](Tick& k) -> std::optional<Stop> {
                 if (!interrupt()) return std::nullopt;
                 std::string msg = "interrupted at step " + std::to_string(k.tick);
                 if (!dir.empty()) {
                   checkpoint(scene_toml);
                   msg += "; checkpoint written, continue with `spheroshear resume " + dir.string() + "`";
                 }
                 return Stop{kExitInterrupted, "interrupted", msg};
               }});
  // After the closing progress line, as the analysis tables always were.
  if (online)
    t.push_back({"analysis tables", 0, Start::No, false, false, true, false, [this](Tick&) -> std::optional<Stop> {
                   online->write((dir / "analysis").string());
                   return std::nullopt;
                 }});
  return t;
}

Run::Run(std::unique_ptr<Impl> d) : d_(std::move(d)) {}

Run::Run(const Scene& scene, const RunOptions& options) : d_(std::make_unique<Impl>()) {
  Impl& d = *d_;
  d.scene = scene;
  d.opt = options;
  d.tuner = start_threads(d.opt, scene.system.n);
  SimulationSetup setup = setup_simulation(scene, d.opt.threads);
  setup.params.backend = d.opt.backend;
  d.layout = setup.layout;
  d.e = std::make_unique<Engine>(setup.params, std::move(setup.state));
  d.cache = std::make_unique<StateCache>(*d.e);
  d.strain_before = scene.run.strain;
}

Run::~Run() = default;

std::unique_ptr<Run> Run::resume(const std::string& dir_s, const RunOptions& options) {
  auto d = std::make_unique<Impl>();
  d->opt = options;
  RunOptions& opt = d->opt;
  const fs::path dir = dir_s;
  const fs::path ck = dir / "checkpoint.bin";
  if (!fs::exists(ck) && !fs::exists(previous_checkpoint_path(ck.string())))
    throw InputError(dir_s + ": no checkpoint.bin; is this a spheroshear run directory?");
  d->started = now_iso();
  const CheckpointChoice choice = read_checkpoint_or_previous(ck.string());
  Checkpoint cp = choice.checkpoint;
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
  Scene& scene = d->scene;
  scene = parse_scene(cp.scene_toml, ck.string() + " (embedded scene)");
  // Keep the scene's first source, so the checkpoints and scene.toml this
  // invocation writes hold the text of a run that was never interrupted.
  if (std::string src = resolved_source(cp.scene_toml); !src.empty()) scene.source = src;
  d->strain_before = scene.run.strain;
  d->dir = dir;
  // Finished work is never rewritten: a workflow that reruns a job it had
  // marked incomplete (a sweep interrupted as the run ended) finds it done.
  d->finished = (!opt.strain || *opt.strain == scene.run.strain) && finished_with(dir, cp, scene.run.strain);
  if (!d->finished) {
    if (opt.strain) raise_strain(scene, cp, *opt.strain);
    truncate_csv(dir / "timeseries.csv", cp.samples_written);
    if (opt.strain && scene.run.strain != d->strain_before) {
      // The new total goes into scene.toml and the checkpoint at once, so a
      // plain `resume` after an interruption keeps heading for it.
      cp.scene_toml = to_toml(scene);
      write_checkpoint(ck.string(), cp, /*keep_previous=*/true);
      write_text_atomic(dir / "scene.toml", cp.scene_toml);
    }
    if (make_schedule(scene).frame_every > 0) truncate_gsd(dir / "trajectory.gsd", cp.frames_written);
  }
  d->tuner = start_threads(opt, scene.system.n);
  d->e = std::make_unique<Engine>(engine_from_checkpoint(scene, cp, opt.threads, opt.backend));
  d->cache = std::make_unique<StateCache>(*d->e);
  d->layout = make_layout(scene);
  d->samples = cp.samples_written;
  d->frames = cp.frames_written;
  d->analysis_state = cp.analysis_state;
  d->checkpointed_step = d->e->step_count();
  d->resumed = std::move(cp);
  return std::unique_ptr<Run>(new Run(std::move(d)));
}

void Run::open_dir(const std::string& dir_s, bool force) {
  Impl& d = *d_;
  if (!d.dir.empty()) throw InputError("out " + dir_s + ": this simulation already writes " + d.dir.string());
  validate(d.scene);
  const fs::path dir = dir_s;
  check_out_dir(dir, force);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw IoError("cannot create run directory " + dir.string() + ": " + ec.message());
  for (const char* f : {"timeseries.csv", "trajectory.gsd", "checkpoint.bin", "summary.json", "run.json"})
    fs::remove(dir / f, ec);
  d.started = now_iso();
  write_text_atomic(dir / "scene.toml", to_toml(d.scene));
  d.dir = dir;
  d.fresh = true;
  d.samples = d.frames = 0;
  d.checkpointed_step = -1;
  d.resumed.reset();
}

const std::string& Run::dir() const { return d_->dir.native(); }
bool Run::finished() const { return d_->finished; }

void Run::set_total_strain(double to) {
  Impl& d = *d_;
  if (to == d.scene.run.strain) return;
  Engine& e = *d.e;
  d.finished = false;
  if (d.dir.empty()) {
    if (!std::isfinite(to) || !(to > 0)) throw InputError("strain " + shortest(to) + ": must be a positive number");
    Scene raised = d.scene;
    raised.run.strain = to;
    if (make_schedule(raised).total_steps < e.tick())
      throw InputError("strain " + shortest(to) + ": the simulation has already reached strain " +
                       shortest(e.strain()) + " (step " + std::to_string(e.step_count()) + ")");
    d.scene = raised;
    return;
  }
  raise_strain(d.scene, e.tick(), e.step_count(), e.strain(), to);
  const std::string toml = to_toml(d.scene);
  if (d.fresh) {
    write_text_atomic(d.dir / "scene.toml", toml);
    return;
  }
  if (d.resumed) {
    // As `resume --strain`: the checkpoint resumed from, with the new total.
    d.resumed->scene_toml = toml;
    write_checkpoint((d.dir / "checkpoint.bin").string(), *d.resumed, /*keep_previous=*/true);
    d.checkpointed_step = d.resumed->step;
  } else {
    d.open_files(make_schedule(d.scene));
    d.checkpoint(toml);
  }
  write_text_atomic(d.dir / "scene.toml", toml);
}

Stop Run::advance() {
  Impl& d = *d_;
  Engine& e = *d.e;
  if (d.finished) return Stop{};  // finished work is never rewritten (resume)
  const Schedule sch = make_schedule(d.scene);
  if (d.started.empty()) d.started = now_iso();
  const std::int64_t start_step = e.step_count();
  Progress progress(e.tick(), sch.total_steps, d.opt.quiet, d.show);
  Stop r;
  const bool has_dir = !d.dir.empty();
  // A resumed run already at its total (interrupted at its last tick) runs nothing.
  if (d.fresh || e.tick() < sch.total_steps) {
    if (has_dir) d.open_files(sch);
    const std::vector<Trigger> t = d.triggers(sch, progress);
    const bool start = d.fresh;
    d.fresh = false;
    d.resumed.reset();
    // A failed write (disk full, quota, file-size limit) says what survives.
    try {
      r = run_triggers(*d.cache, t, sch.total_steps, start, d.tuner.get());
    } catch (const IoError& err) {
      std::string what = err.what();
      if (d.checkpointed_step >= 0)
        what += "\n  nothing before step " + std::to_string(d.checkpointed_step) + " is lost: the checkpoint in " +
                d.dir.string() + " is intact; after freeing space continue with `spheroshear resume " +
                d.dir.string() + "`";
      throw IoError(what);
    }
  }
  if (has_dir) {
    if (r.code == kExitOk) write_summary(d.dir.string(), d.scene);
    write_run_json(d.dir, d.opt, d.scene, e, start_step, progress.seconds(), r, d.started, d.tuner.get(),
                   d.strain_before);
  }
  d.started.clear();
  d.strain_before = d.scene.run.strain;
  return r;
}

int Run::report(const Stop& r) const {
  if (!r.message.empty()) std::fprintf(stderr, "spheroshear: %s\n", r.message.c_str());
  if (r.code == kExitOk && !d_->opt.quiet)
    std::fprintf(stderr, "spheroshear: run complete: %s (summary.json, timeseries.csv)\n", d_->dir.c_str());
  return r.code;
}

void Run::add_trigger(Trigger t) { d_->user.push_back(std::move(t)); }
void Run::clear_triggers() { d_->user.clear(); }
void Run::set_interrupt(std::function<bool()> poll) { d_->interrupt = std::move(poll); }
void Run::set_progress(std::function<void(const ProgressInfo&)> show) { d_->show = std::move(show); }
Engine& Run::engine() { return *d_->e; }
StateCache& Run::cache() { return *d_->cache; }
const Scene& Run::scene() const { return d_->scene; }
const SystemLayout& Run::layout() const { return d_->layout; }
double Run::strain_per_tick() const { return make_schedule(d_->scene).strain_per_step; }
std::vector<double> Run::sample_row() { return sample_values(*d_->cache); }

int run_scene(const Scene& scene, const RunOptions& options) {
  check_out_dir(options.out_dir, options.force);
  Run run(scene, options);
  run.open_dir(options.out_dir, /*force=*/true);
  install_signals();
  return run.report(run.advance());
}

int resume_run(const std::string& dir, const RunOptions& options) {
  const std::unique_ptr<Run> run = Run::resume(dir, options);
  if (run->finished()) {
    std::fprintf(stderr,
                 "spheroshear: %s finished at strain %s; nothing to resume (`--strain S` raises its total)\n",
                 dir.c_str(), shortest(run->scene().run.strain).c_str());
    return kExitOk;
  }
  install_signals();
  return run->report(run->advance());
}

}  // namespace spheroshear
