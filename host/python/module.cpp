// spheroshear._core: the engine, its scenes and the run loop of host/app
// for Python (the package around it is host/python/spheroshear/). Nothing
// here is a second implementation: a Scene is parsed and checked by
// host/scene (the CLI's --set), a Simulation is an app Run and runs on its
// trigger loop, so a run with a directory writes the CLI's bytes.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "host/analysis/analysis.hpp"
#include "host/app/columns.hpp"
#include "host/app/run.hpp"
#include "host/app/triggers.hpp"
#include "host/base/errors.hpp"
#include "host/base/version.hpp"
#include "host/scene/scene.hpp"
#include "host/scene/toml_format.hpp"
#include "host/setup/simulation.hpp"
#include "kernels/box.hpp"

namespace py = pybind11;

namespace spheroshear {
namespace {

// ---- Scene -----------------------------------------------------------------

// A scene as the CLI sees it: a TOML text, where it came from, and the
// --set overrides applied to it in order; every change parses it again, so
// every check and message is host/scene's.
struct PyScene {
  std::string text, origin;
  std::vector<std::string> overrides;
  Scene scene;

  void reparse() { scene = parse_scene(text, origin, overrides); }
};

// A Python value as the TOML value text of an override.
std::string toml_value(const py::handle& v, const std::string& key) {
  if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::int_>(v)) return py::str(v).cast<std::string>();
  if (py::isinstance<py::float_>(v)) return toml_float(v.cast<double>());
  if (py::isinstance<py::str>(v)) return toml_string(v.cast<std::string>());
  if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v) ||
      py::isinstance(v, py::module_::import("numpy").attr("ndarray"))) {
    std::string out = "[";
    bool first = true;
    for (const py::handle& e : v) {
      if (!first) out += ", ";
      first = false;
      py::object item = py::reinterpret_borrow<py::object>(e);
      if (py::hasattr(item, "item") && !py::isinstance<py::str>(item)) item = item.attr("item")();  // numpy scalars
      out += toml_value(item, key);
    }
    return out + "]";
  }
  if (py::hasattr(v, "item")) return toml_value(v.attr("item")(), key);  // a numpy scalar
  throw InputError(key + ": cannot set a value of Python type " +
                   py::str(v.get_type().attr("__name__")).cast<std::string>() +
                   " (bool, int, float, str or a list of them)");
}

void flatten(const py::dict& d, const std::string& prefix, std::vector<std::string>& out) {
  for (const auto& [k, v] : d) {
    const std::string key = prefix + py::str(k).cast<std::string>();
    if (py::isinstance<py::dict>(v)) flatten(v.cast<py::dict>(), key + ".", out);
    else out.push_back(key + "=" + toml_value(v, key));
  }
}

PyScene scene_from_dict(const py::dict& d) {
  PyScene s;
  s.origin = "<dict>";
  flatten(d, "", s.overrides);
  s.reparse();
  return s;
}

PyScene scene_load(const std::string& path, const std::vector<std::string>& set) {
  // (a path object arrives here as its string: the bindings take std::filesystem::path)
  PyScene s;
  s.scene = load_scene(path, set);  // the CLI's messages for a missing file or a bad key
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  s.text = text.str();
  s.origin = path;
  s.overrides = set;
  return s;
}

PyScene scene_of(const py::object& o) {
  if (py::isinstance<PyScene>(o)) return o.cast<PyScene>();
  if (py::isinstance<py::dict>(o)) return scene_from_dict(o.cast<py::dict>());
  if (py::isinstance<py::str>(o) || py::hasattr(o, "__fspath__"))
    return scene_load(py::module_::import("os").attr("fspath")(o).cast<std::string>(), {});
  throw InputError("a scene is a spheroshear.Scene, a dict of sections or the path of a TOML file");
}

// ---- State -----------------------------------------------------------------

class PySimulation;

// What identifies one state of a simulation: a step, a tick, an edit.
struct StateKey {
  std::int64_t step = -1, tick = -1, edits = -1;
  bool operator==(const StateKey&) const = default;
};

// One state's arrays: the engine's own particle-order arrays (what
// Engine::state(), forces_x() and the outputs read) and the run's
// velocities of the state, handed out by State as read-only numpy views on
// that memory. Nothing is copied for Python; the engine rewrites those
// arrays in place when a later state is published, so a view is valid until
// the next step, and the State object refuses to hand out more once the
// simulation has moved on. The views are made at each access, with the
// Simulation as their base (it owns the memory): kept here, they would make
// a cycle the Simulation could never be freed from.
struct StateSnapshot {
  StateKey key;
  const std::vector<double>*x = nullptr, *y = nullptr, *theta = nullptr, *fx = nullptr, *fy = nullptr,
                             *tau = nullptr, *vx = nullptr, *vy = nullptr, *w = nullptr;
  py::array box;                         // owned: values, not the engine's
  std::optional<py::array> zero_torque;  // the same: disks' torque
  double strain = 0, time = 0;
  std::int64_t step = 0;
};

py::array readonly(py::array a) {
  a.attr("flags").attr("writeable") = false;
  return a;
}

// One engine array as a 1-D view.
py::array view(const std::vector<double>& a, py::handle owner) {
  return readonly(py::array_t<double>({static_cast<py::ssize_t>(a.size())}, {py::ssize_t{sizeof(double)}},
                                      a.data(), owner));
}

// Two engine arrays of one vector quantity as one (n, 2) view: the engine
// keeps the components in separate arrays (structure of arrays), so the
// second axis steps from the first array to the second, a byte offset that
// numpy accepts as a stride. Element (i, c) is exactly a[i] or b[i].
py::array pair_view(const std::vector<double>& a, const std::vector<double>& b, py::handle owner) {
  const auto n = static_cast<py::ssize_t>(a.size());
  if (b.size() != a.size()) throw std::logic_error("pair_view: components of different lengths");
  const auto offset = static_cast<py::ssize_t>(reinterpret_cast<std::uintptr_t>(b.data()) -
                                               reinterpret_cast<std::uintptr_t>(a.data()));
  return readonly(py::array_t<double>({n, py::ssize_t{2}}, {py::ssize_t{sizeof(double)}, offset}, a.data(), owner));
}

// A small array of values (the box) or constant zeros: owned by the snapshot.
py::array owned(const std::vector<double>& a) {
  py::array_t<double> out(static_cast<py::ssize_t>(a.size()));
  std::copy(a.begin(), a.end(), out.mutable_data());
  return readonly(out);
}

struct StaleStateError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// ---- Simulation --------------------------------------------------------------

struct Callback {
  int id;
  std::int64_t every;  // ticks
  py::function call;
};

class PySimulation {
 public:
  PySimulation(std::unique_ptr<Run> run) : run_(std::move(run)) {}

  // threads as the CLI's --threads (an upper bound the run tunes below, on
  // the measured speed, also while it runs), fixed_threads as --fixed-threads;
  // neither: tuned up to all cores.
  static RunOptions options(std::optional<int> threads, std::optional<int> fixed_threads, const char* what) {
    if (threads && fixed_threads)
      throw InputError("threads and fixed_threads exclude each other: give one of them");
    for (const auto& [name, v] : {std::pair{"threads", threads}, std::pair{"fixed_threads", fixed_threads}})
      if (v && *v < 0) throw InputError(std::string(name) + " = " + std::to_string(*v) + ": must be >= 0");
    RunOptions opt;
    opt.threads = fixed_threads ? *fixed_threads : threads ? *threads : -1;
    opt.threads_at_most = !fixed_threads;
    opt.quiet = false;
    opt.command_line = what;
    return opt;
  }
  static std::unique_ptr<PySimulation> create(const py::object& scene, std::optional<int> threads,
                                              std::optional<int> fixed_threads) {
    const PyScene s = scene_of(scene);
    const RunOptions opt = options(threads, fixed_threads, "python: spheroshear.Simulation");
    std::unique_ptr<Run> run;
    {
      py::gil_scoped_release nogil;  // a random placement of many particles takes a while
      run = std::make_unique<Run>(s.scene, opt);
    }
    return std::make_unique<PySimulation>(std::move(run));
  }
  static std::unique_ptr<PySimulation> resume(const std::filesystem::path& dir, std::optional<int> threads,
                                              std::optional<int> fixed_threads) {
    const RunOptions opt = options(threads, fixed_threads, "python: spheroshear.Simulation.resume");
    return std::make_unique<PySimulation>(Run::resume(dir.string(), opt));
  }

  StateKey key() {
    Engine& e = run_->engine();
    return {e.step_count(), e.tick(), edits_};
  }
  Engine& engine() { return run_->engine(); }
  Run& run() { return *run_; }

  void run_to(std::optional<double> strain, std::optional<std::filesystem::path> out_path, bool force,
              const py::object& progress) {
    const std::optional<std::string> out = out_path ? std::optional<std::string>(out_path->string()) : std::nullopt;
    if (running_) throw std::runtime_error("Simulation.run: already running (called from a callback?)");
    if (out) {
      if (run_->dir().empty()) {
        if (strain) run_->set_total_strain(*strain);
        run_->open_dir(*out, force);
      } else if (std::error_code ec; !std::filesystem::equivalent(*out, run_->dir(), ec)) {
        throw InputError("out " + *out + ": this simulation writes " + run_->dir() + " (one directory per simulation)");
      } else if (strain) {
        run_->set_total_strain(*strain);
      }
    } else if (strain) {
      run_->set_total_strain(*strain);
    }
    // Progress: a callable gets a dict per chunk; True, the package's printer.
    py::object show = py::none();
    if (py::isinstance<py::bool_>(progress)) {
      if (progress.cast<bool>()) show = py::module_::import("spheroshear._progress").attr("Printer")();
    } else if (!progress.is_none()) {
      show = progress;
    }
    if (show.is_none()) {
      run_->set_progress([](const ProgressInfo&) {});
    } else {
      // Held through a shared_ptr: the loop copies its functions without
      // the GIL, and a copy of a Python object would touch its refcount.
      auto held = std::make_shared<py::object>(show);
      run_->set_progress([held](const ProgressInfo& p) {
        py::gil_scoped_acquire gil;
        const py::object& show = *held;
        py::dict d;
        d["step"] = p.step;
        d["strain"] = p.strain;
        d["fraction"] = p.fraction;
        d["steps_per_second"] = p.steps_per_second;
        d["eta_seconds"] = p.eta_seconds;
        d["last"] = p.last;
        show(d);
      });
    }
    // Ctrl-C: Python's handler only sets a flag while the engine runs
    // without the GIL; the loop asks at every chunk end.
    // A KeyboardInterrupt raised in a callback waits for the same poll, so
    // that it too stops the run with a checkpoint of the state it is in.
    std::optional<py::error_already_set> interrupt;
    run_->set_interrupt([&interrupt] {
      py::gil_scoped_acquire gil;
      if (interrupt) return true;
      if (PyErr_CheckSignals() == 0) return false;
      interrupt.emplace();  // takes the pending KeyboardInterrupt (or what the handler raised)
      return true;
    });
    run_->clear_triggers();
    for (const Callback& c : callbacks_) {
      Trigger t;
      t.name = "callback " + std::to_string(c.id);
      t.every = c.every;
      auto f = std::make_shared<py::function>(c.call);  // as the progress function above
      t.fire = [this, f, &interrupt](Tick&) -> std::optional<Stop> {
        py::gil_scoped_acquire gil;
        try {
          (*f)(py::cast(this, py::return_value_policy::reference));
        } catch (py::error_already_set& err) {
          if (!err.matches(PyExc_KeyboardInterrupt)) throw;
          interrupt.emplace(std::move(err));
        }
        return std::nullopt;
      };
      run_->add_trigger(std::move(t));
    }
    // What the loop holds of this call (references to its locals, Python
    // objects) is dropped however it ends, with the GIL held.
    auto release = [this] {
      running_ = false;
      run_->clear_triggers();
      run_->set_interrupt([] { return false; });
      run_->set_progress([](const ProgressInfo&) {});
    };
    Stop s;
    running_ = true;
    try {
      py::gil_scoped_release nogil;
      s = run_->advance();
    } catch (...) {
      release();
      throw;
    }
    release();
    if (interrupt) throw *interrupt;
    if (s.code == kExitNumerical) throw NumericalError(s.message);
    if (s.code != kExitOk) throw std::runtime_error(s.message);
  }

  int every(std::optional<double> strain, std::optional<std::int64_t> steps, const py::function& call) {
    if (strain.has_value() == steps.has_value())
      throw InputError("every: give one of strain= or steps= (got " + std::string(strain ? "both" : "neither") + ")");
    std::int64_t ticks = 0;
    if (strain) {
      if (!std::isfinite(*strain) || !(*strain > 0))
        throw InputError("every: strain = " + shortest(*strain) + ": must be a positive number");
      ticks = std::max<std::int64_t>(1, std::llround(*strain / run_->strain_per_tick()));
    } else {
      if (*steps < 1) throw InputError("every: steps = " + std::to_string(*steps) + ": must be >= 1");
      ticks = *steps;
    }
    callbacks_.push_back({next_id_, ticks, call});
    return next_id_++;
  }
  void remove_callback(int id) {
    const auto n = callbacks_.size();
    std::erase_if(callbacks_, [id](const Callback& c) { return c.id == id; });
    if (callbacks_.size() == n) throw InputError("remove_callback: no callback " + std::to_string(id));
  }

  py::dict measure() {
    const std::vector<double> row = run_->sample_row();
    py::dict d;
    for (std::size_t c = 0; c < std::size(kColumns); ++c) d[py::str(std::string(kColumns[c].name))] = row[c];
    return d;
  }

  std::shared_ptr<StateSnapshot> snapshot() {
    const StateKey k = key();
    if (snap_ && snap_->key == k) return snap_;
    auto s = std::make_shared<StateSnapshot>();
    s->key = k;
    Engine& e = engine();
    StateCache& cache = run_->cache();
    const StateCache::Velocities& v = cache.velocities();  // the forces come with them
    const ParticleState& st = e.state();
    s->x = &st.x;
    s->y = &st.y;
    s->theta = &st.theta;
    s->fx = &e.forces_x();
    s->fy = &e.forces_y();
    s->tau = &e.torques();
    s->vx = &v.vx;
    s->vy = &v.vy;
    s->w = &v.w;
    // Disks have no torque: zeros of their own rather than the engine's unused array.
    if (!e.params().rods) s->zero_torque = owned(std::vector<double>(st.size(), 0.0));
    s->box = owned({e.params().lx, e.params().ly, e.gamma()});
    s->strain = e.strain();
    s->time = e.time();
    s->step = e.step_count();
    snap_ = s;
    return s;
  }

  // Positions and angles set by the caller: checked, folded into the box,
  // and the neighbor list rebuilt before the next force evaluation.
  void set_state(const std::optional<py::array_t<double, py::array::c_style | py::array::forcecast>>& position,
                 const std::optional<py::array_t<double, py::array::c_style | py::array::forcecast>>& theta) {
    if (running_) throw std::runtime_error("Simulation.set_state: not from a callback of a running run()");
    Engine& e = engine();
    const int n = e.state().size();
    if (position && (position->ndim() != 2 || position->shape(0) != py::ssize_t{n} || position->shape(1) != 2))
      throw InputError("set_state: position must have shape (" + std::to_string(n) + ", 2), got " +
                       py::str(position->attr("shape")).cast<std::string>());
    if (theta && (theta->ndim() != 1 || theta->shape(0) != py::ssize_t{n}))
      throw InputError("set_state: theta must have shape (" + std::to_string(n) + ",), got " +
                       py::str(theta->attr("shape")).cast<std::string>());
    if (!position && !theta) return;
    const double* p = position ? position->data() : nullptr;
    const double* t = theta ? theta->data() : nullptr;
    for (int i = 0; i < n; ++i) {
      if (p && !(std::isfinite(p[2 * i]) && std::isfinite(p[2 * i + 1])))
        throw InputError("set_state: position of particle " + std::to_string(i) + " is not finite");
      if (t && !std::isfinite(t[i]))
        throw InputError("set_state: theta of particle " + std::to_string(i) + " is not finite");
    }
    const LeesEdwardsBox box = LeesEdwardsBox::make(e.params().lx, e.params().ly, e.gamma());
    ParticleState& s = e.mutable_state();
    for (int i = 0; i < n; ++i) {
      if (p) {
        double x = p[2 * i], y = p[2 * i + 1];
        box.wrap(x, y);
        s.x[i] = x;
        s.y[i] = y;
      }
      if (t) {
        // Into (-pi, pi], as the engine keeps it.
        double a = std::remainder(t[i], 2 * std::numbers::pi);
        if (a <= -std::numbers::pi) a += 2 * std::numbers::pi;
        s.theta[i] = a;
        s.ux[i] = std::cos(a);
        s.uy[i] = std::sin(a);
      }
    }
    e.request_rebuild();
    run_->cache().invalidate();
    ++edits_;
  }

  PyScene scene() const {
    PyScene s;
    s.text = to_toml(run_->scene());
    s.origin = run_->scene().source;
    s.scene = run_->scene();
    return s;
  }
  bool running() const { return running_; }

 private:
  std::unique_ptr<Run> run_;
  std::vector<Callback> callbacks_;
  int next_id_ = 1;
  std::int64_t edits_ = 0;
  bool running_ = false;
  std::shared_ptr<StateSnapshot> snap_;
};

// sim.state: the arrays of the state it was taken of; once the simulation
// has stepped (or its state was set) every access raises StaleStateError.
class PyState {
 public:
  PyState(PySimulation& sim, std::shared_ptr<StateSnapshot> s, py::object owner)
      : sim_(&sim), s_(std::move(s)), owner_(std::move(owner)) {}
  const StateSnapshot& get() const {
    if (!(sim_->key() == s_->key))
      throw StaleStateError("this State is of step " + std::to_string(s_->key.step) +
                            "; the simulation has moved on (now step " + std::to_string(sim_->key().step) +
                            "): take sim.state again");
    return *s_;
  }
  bool valid() const { return sim_->key() == s_->key; }
  py::array one(const std::vector<double>* StateSnapshot::*a) const { return view(*(get().*a), owner_); }
  py::array two(const std::vector<double>* StateSnapshot::*a, const std::vector<double>* StateSnapshot::*b) const {
    return pair_view(*(get().*a), *(get().*b), owner_);
  }
  py::array torque() const {
    const StateSnapshot& s = get();
    return s.zero_torque ? *s.zero_torque : view(*s.tau, owner_);
  }

 private:
  PySimulation* sim_;
  std::shared_ptr<StateSnapshot> s_;
  py::object owner_;  // keeps the simulation alive
};

}  // namespace
}  // namespace spheroshear

PYBIND11_MODULE(_core, m) {
  using namespace spheroshear;
  m.doc() = "spheroshear's engine, scenes and run loop (see the package spheroshear)";
  m.attr("__version__") = SPHEROSHEAR_VERSION;
  m.attr("git_commit") = SPHEROSHEAR_GIT_COMMIT;

  static py::exception<NumericalError> numerical(m, "NumericalError", PyExc_RuntimeError);
  static py::exception<StaleStateError> stale(m, "StaleStateError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const IoError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    } catch (const NumericalError& e) {
      numerical(e.what());
    } catch (const StaleStateError& e) {
      stale(e.what());
    }
  });

  py::class_<PyScene>(m, "Scene")
      .def(py::init([](const std::optional<py::dict>& d) { return d ? scene_from_dict(*d) : scene_from_dict(py::dict()); }),
           py::arg("sections") = py::none())
      .def_static("load",
                  [](const std::filesystem::path& path, const std::vector<std::string>& set) {
                    return scene_load(path.string(), set);
                  },
                  py::arg("path"), py::arg("set") = std::vector<std::string>{})
      .def("__setitem__",
           [](PyScene& s, const std::string& key, const py::object& v) {
             PyScene next = s;
             next.overrides.push_back(key + "=" + toml_value(v, key));
             next.reparse();  // InputError -> ValueError with the CLI's message
             s = std::move(next);
           })
      .def("update",
           [](PyScene& s, const py::dict& values) {
             PyScene next = s;
             flatten(values, "", next.overrides);
             next.reparse();  // all at once, as several --set: checked together
             s = std::move(next);
           },
           py::arg("values"))
      .def("to_toml", [](const PyScene& s) { return to_toml(s.scene); })
      .def_property_readonly("source", [](const PyScene& s) { return s.scene.source; })
      .def_property_readonly("overrides", [](const PyScene& s) { return s.overrides; })
      .def("__copy__", [](const PyScene& s) { return s; })
      .def("__deepcopy__", [](const PyScene& s, py::dict) { return s; });

  py::class_<PyState>(m, "State")
      .def_property_readonly("position", [](const PyState& s) { return s.two(&StateSnapshot::x, &StateSnapshot::y); })
      .def_property_readonly("theta", [](const PyState& s) { return s.one(&StateSnapshot::theta); })
      .def_property_readonly("force", [](const PyState& s) { return s.two(&StateSnapshot::fx, &StateSnapshot::fy); })
      .def_property_readonly("torque", &PyState::torque)
      .def_property_readonly("velocity", [](const PyState& s) { return s.two(&StateSnapshot::vx, &StateSnapshot::vy); })
      .def_property_readonly("angular_velocity", [](const PyState& s) { return s.one(&StateSnapshot::w); })
      .def_property_readonly("x", [](const PyState& s) { return s.one(&StateSnapshot::x); })
      .def_property_readonly("y", [](const PyState& s) { return s.one(&StateSnapshot::y); })
      .def_property_readonly("fx", [](const PyState& s) { return s.one(&StateSnapshot::fx); })
      .def_property_readonly("fy", [](const PyState& s) { return s.one(&StateSnapshot::fy); })
      .def_property_readonly("vx", [](const PyState& s) { return s.one(&StateSnapshot::vx); })
      .def_property_readonly("vy", [](const PyState& s) { return s.one(&StateSnapshot::vy); })
      .def_property_readonly("box", [](const PyState& s) { return s.get().box; })
      .def_property_readonly("strain", [](const PyState& s) { return s.get().strain; })
      .def_property_readonly("time", [](const PyState& s) { return s.get().time; })
      .def_property_readonly("step", [](const PyState& s) { return s.get().step; })
      .def_property_readonly("valid", &PyState::valid);

  py::class_<PySimulation>(m, "Simulation")
      .def(py::init(&PySimulation::create), py::arg("scene"), py::arg("threads") = py::none(),
           py::arg("fixed_threads") = py::none())
      .def_static("resume", &PySimulation::resume, py::arg("dir"), py::arg("threads") = py::none(),
                  py::arg("fixed_threads") = py::none())
      .def("run", &PySimulation::run_to, py::arg("strain") = py::none(), py::arg("out") = py::none(),
           py::arg("force") = false, py::arg("progress") = true)
      .def("every", &PySimulation::every, py::arg("strain") = py::none(), py::arg("steps") = py::none(),
           py::arg("call"))
      .def("remove_callback", &PySimulation::remove_callback, py::arg("id"))
      .def("measure", &PySimulation::measure)
      .def("set_state", &PySimulation::set_state, py::arg("position") = py::none(), py::arg("theta") = py::none())
      .def_property_readonly("state",
                             [](py::object self) {
                               PySimulation& sim = self.cast<PySimulation&>();
                               return PyState(sim, sim.snapshot(), self);
                             })
      .def_property_readonly("scene", &PySimulation::scene)
      .def_property_readonly("dir", [](PySimulation& s) -> py::object {
        if (s.run().dir().empty()) return py::none();
        return py::str(s.run().dir());
      })
      .def_property_readonly("step", [](PySimulation& s) { return s.engine().step_count(); })
      .def_property_readonly("tick", [](PySimulation& s) { return s.engine().tick(); })
      .def_property_readonly("strain", [](PySimulation& s) { return s.engine().strain(); })
      .def_property_readonly("time", [](PySimulation& s) { return s.engine().time(); })
      .def_property_readonly("n", [](PySimulation& s) { return s.engine().state().size(); })
      .def_property_readonly("threads", [](PySimulation& s) { return s.engine().params().threads; })
      .def_property_readonly("finished", [](PySimulation& s) { return s.run().finished(); })
      .def_property_readonly("_evaluations", [](PySimulation& s) { return s.run().cache().evaluations(); });

  m.def("_analyze_run",
        [](const std::filesystem::path& dir, const std::vector<std::string>& what, std::optional<double> from_strain) {
          AnalyzeRequest r;
          r.run_dir = dir.string();
          r.what = what;
          r.from_strain = from_strain;
          r.quiet = true;
          py::gil_scoped_release nogil;
          return analyze_run(r);
        },
        py::arg("dir"), py::arg("what"), py::arg("from_strain") = py::none());
  m.def("_columns", [] {
    std::vector<std::string> names;
    for (const Column& c : kColumns) names.emplace_back(c.name);
    return names;
  });
}
