#include "host/setup/simulation.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <type_traits>

#include "host/base/errors.hpp"
#include "host/io/gsd.hpp"
#include "host/setup/ordered.hpp"

namespace spheroshear {

namespace {

// f(state array, checkpoint section) for every ParticleState array the
// checkpoint stores, joined by name (inv_inertia is not stored: it follows
// from the scene; type_id is int in the state, int32 in the file). A section
// no state array fills would be written empty, so it is refused here, on the
// first checkpoint any run or test writes or resumes from.
template <class S, class C, class F>
void for_each_stored_array(S& s, C& cp, F&& f) {
  int joined = 0, sections = 0;
  Checkpoint::each_particle_array([&](const char*, auto&) { ++sections; }, cp);
  ParticleState::each_array([&](std::string_view name, auto& a) {
    Checkpoint::each_particle_array([&](std::string_view section, auto& b) {
      using A = typename std::decay_t<decltype(a)>::value_type;
      using B = typename std::decay_t<decltype(b)>::value_type;
      if constexpr (std::is_floating_point_v<A> == std::is_floating_point_v<B>) {
        if (section == name) {
          f(a, b);
          ++joined;
        }
      } else if (section == name) {
        throw std::logic_error("checkpoint section " + std::string(section) + " has another type than its state array");
      }
    }, cp);
  }, s);
  if (joined != sections) throw std::logic_error("a checkpoint section matches no ParticleState array");
}

// f(reference field, checkpoint field) for every field of the Verlet list
// reference, the one list make_checkpoint and engine_from_checkpoint copy
// along in opposite directions. The structured binding stops the build when
// NeighborReference gains a field this list does not name. The checkpoint
// file holds ref_time only with the adaptive state (host/io/checkpoint.cpp),
// the only integrator whose list build reads it.
template <class R, class C, class F>
void each_reference_field(R& ref, C& cp, F&& f) {
  auto& [x, y, ux, uy, step, time, valid, pending] = ref;
  f(valid, cp.ref_valid);
  f(pending, cp.ref_pending);
  f(step, cp.ref_step);
  f(time, cp.ref_time);
  f(x, cp.ref_x);
  f(y, cp.ref_y);
  f(ux, cp.ref_ux);
  f(uy, cp.ref_uy);
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Positions, orientations and box of `initial.file` into the layout, whose
// sizes come from the scene; the file must describe the same particles.
void load_initial_file(const Scene& scene, SystemLayout& L) {
  const std::string& path = scene.initial.file;
  std::vector<double> x, y, theta, radius, half_length;
  double lx, ly;
  if (ends_with(path, ".gsd")) {
    const GsdFrame f = read_gsd_frame(path, scene.initial.frame);
    x = f.x;
    y = f.y;
    theta = f.theta;
    lx = f.lx;
    ly = f.ly;
    for (std::uint32_t t : f.type_id) {
      if (t >= f.type_radius.size())
        throw InputError("initial.file = " + path + ": typeid out of range of particles/types");
      radius.push_back(f.type_radius[t]);
      half_length.push_back(f.type_half_length[t]);
    }
  } else {
    const Checkpoint cp = read_checkpoint(path);
    validate_checkpoint(cp, path);
    x = cp.x;
    y = cp.y;
    theta = cp.theta;
    radius = cp.radius;
    half_length = cp.half_length;
    lx = cp.lx;
    ly = cp.ly;
  }
  ParticleState& s = L.state;
  if (x.size() != static_cast<std::size_t>(s.size())) {
    std::ostringstream m;
    m << "initial.file = " << path << ": holds " << x.size() << " particles but system.n = " << s.size();
    throw InputError(m.str());
  }
  for (int i = 0; i < s.size(); ++i) {
    if (std::fabs(radius[i] - s.radius[i]) > 1e-6 * s.radius[i] ||
        std::fabs(half_length[i] - s.half_length[i]) > 1e-6 * (s.half_length[i] + s.radius[i])) {
      std::ostringstream m;
      m << "initial.file = " << path << ": particle " << i << " has R = " << radius[i]
        << ", A = " << half_length[i] << " but the scene's system section gives R = " << s.radius[i]
        << ", A = " << s.half_length[i];
      throw InputError(m.str());
    }
    s.x[i] = x[i];
    s.y[i] = y[i];
    s.theta[i] = theta[i];
  }
  L.lx = lx;
  L.ly = ly;
}

}  // namespace

EngineParams engine_params(const Scene& scene, const SystemLayout& layout, int threads) {
  EngineParams p;
  p.method = scene.integrator.method;
  p.law = scene.physics.contact;
  p.precision = scene.physics.precision;
  p.shear_rate = scene.physics.shear_rate;
  p.dt = scene.integrator.dt;
  p.tolerance = scene.integrator.tolerance;
  p.dt_min = scene.integrator.dt_min;
  p.dt_max = scene.integrator.dt_max;
  p.skin = scene.neighbor.skin;
  p.lx = layout.lx;
  p.ly = layout.ly;
  p.gamma0 = 0;
  p.dI_over_I = layout.small.dI_over_I;
  p.rods = scene.system.asphericity > 0;
  p.mono = scene.system.dispersity == Dispersity::Monodisperse;
  p.threads = threads;
  return p;
}

SimulationSetup setup_simulation(const Scene& scene, int threads) {
  SimulationSetup out;
  out.layout = make_layout(scene);
  SystemLayout& L = out.layout;
  // File and ordered starts set the box; the random start fills the box
  // checked below.
  if (scene.initial.kind == InitialKind::File) {
    load_initial_file(scene, L);
  } else if (is_ordered(scene.initial.kind)) {
    place_ordered(L, scene);
  }
  const double need = minimum_box_side(L.state, scene.neighbor.skin);
  if (std::min(L.lx, L.ly) < need) {
    std::ostringstream m;
    m << (scene.system.box ? "system.box" : "system.n")
      << ": box " << L.lx << " x " << L.ly << " is smaller than twice the neighbor reach (" << need
      << " = 2 (2 A_max + 2 R_max + skin)); use more particles, a lower packing fraction or a "
         "smaller neighbor.skin";
    throw InputError(m.str());
  }
  if (scene.initial.kind == InitialKind::Random) place_random(L, scene);
  out.params = engine_params(scene, L, threads);
  out.state = L.state;
  return out;
}

Schedule make_schedule(const Scene& scene) {
  Schedule s;
  const double rate = scene.physics.shear_rate;
  s.strain_per_step = rate > 0 ? rate * scene.integrator.dt : scene.integrator.dt;
  auto steps = [&](double strain) {
    return static_cast<std::int64_t>(std::llround(strain / s.strain_per_step));
  };
  s.total_steps = std::max<std::int64_t>(1, steps(scene.run.strain));
  s.discard_steps = steps(scene.run.discard_strain);
  s.sample_every = std::max<std::int64_t>(1, steps(scene.output.timeseries_every_strain));
  s.frame_every = scene.output.trajectory_every_strain > 0
                      ? std::max<std::int64_t>(1, steps(scene.output.trajectory_every_strain))
                      : 0;
  s.checkpoint_every = std::max<std::int64_t>(1, steps(scene.run.checkpoint_every_strain));
  return s;
}

Checkpoint make_checkpoint(const Engine& e, const std::string& scene_toml) {
  Checkpoint cp;
  const ParticleState& s = e.state();
  cp.scene_toml = scene_toml;
  cp.step = e.step_count();
  cp.time = e.time();
  cp.strain_total = e.strain();
  cp.strain_offset = e.gamma();
  cp.lx = e.params().lx;
  cp.ly = e.params().ly;
  for_each_stored_array(s, cp, [](const auto& from, auto& to) { to.assign(from.begin(), from.end()); });
  cp.crossing_events = e.crossing_events();
  cp.neighbor_rebuilds = e.rebuilds();
  const NeighborReference ref = e.reference();
  each_reference_field(ref, cp, [](const auto& from, auto& to) { to = from; });
  if (e.params().method == Method::Adaptive) {
    const AdaptiveState a = e.adaptive_state();
    cp.has_adaptive = true;
    cp.adaptive_tick = a.tick;
    cp.adaptive_dt = a.dt;
    cp.adaptive_rejected = a.rejected;
    cp.adaptive_dt_min_accepts = a.dt_min_accepts;
  }
  return cp;
}

Engine engine_from_checkpoint(const Scene& scene, const Checkpoint& cp, int threads, Backend backend) {
  SimulationSetup setup;
  setup.layout = make_layout(scene);
  ParticleState& s = setup.layout.state;
  if (cp.x.size() != static_cast<std::size_t>(s.size()))
    throw InputError("checkpoint holds " + std::to_string(cp.x.size()) +
                     " particles but its scene says system.n = " + std::to_string(s.size()));
  // The sizes follow from the scene (the box may come from initial.file); one that disagrees
  // was edited or pairs with another scene, and resuming it would mix the two.
  auto close = [](double a, double b) { return std::abs(a - b) <= 1e-12 * std::max(std::abs(a), std::abs(b)); };
  for (std::size_t i = 0; i < cp.x.size(); ++i) {
    if (cp.type_id[i] != s.type_id[i] || !close(cp.radius[i], s.radius[i]) ||
        !close(cp.half_length[i], s.half_length[i]))
      throw InputError("checkpoint particle " + std::to_string(i) + " (type " + std::to_string(cp.type_id[i]) +
                       ", radius " + std::to_string(cp.radius[i]) + ", half_length " +
                       std::to_string(cp.half_length[i]) + ") does not match its scene (type " +
                       std::to_string(s.type_id[i]) + ", radius " + std::to_string(s.radius[i]) +
                       ", half_length " + std::to_string(s.half_length[i]) + ")");
  }
  for_each_stored_array(s, cp, [](auto& to, const auto& from) { to.assign(from.begin(), from.end()); });
  setup.layout.lx = cp.lx;
  setup.layout.ly = cp.ly;
  EngineParams params = engine_params(scene, setup.layout, threads);
  params.backend = backend;
  Engine e(params, s, cp.step);
  // The engine derives u from theta; the checkpoint's u is the exact state.
  e.mutable_state().ux = cp.ux;
  e.mutable_state().uy = cp.uy;
  e.set_crossing_events(cp.crossing_events);
  if (params.method == Method::Adaptive) {
    if (!cp.has_adaptive)
      throw InputError("checkpoint has no adaptive-integrator state but its scene says integrator.method = "
                       "\"adaptive\"");
    e.set_adaptive_state({cp.time, cp.adaptive_tick, cp.adaptive_dt, cp.adaptive_rejected,
                          cp.adaptive_dt_min_accepts});
  }
  NeighborReference ref;
  each_reference_field(ref, cp, [](auto& to, const auto& from) { to = from; });
  e.restore_reference(ref);
  e.set_rebuilds(cp.neighbor_rebuilds);
  return e;
}

}  // namespace spheroshear
