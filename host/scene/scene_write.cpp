// The resolved-scene writer, the built-in default scene and the TOML names
// of the enums (host/scene/scene.hpp).
#include "host/scene/scene.hpp"

#include <sstream>
#include <string>
#include <string_view>

#include "host/scene/scene_detail.hpp"
#include "host/scene/toml_format.hpp"

namespace spheroshear {

using scene_detail::is_bidisperse_ordered;
using scene_detail::is_lattice;
using scene_detail::kInitialKinds;

const char* to_string(Dispersity d) {
  switch (d) {
    case Dispersity::Monodisperse: return "monodisperse";
    case Dispersity::Bidisperse: return "bidisperse";
  }
  return "invalid";
}

// The law's own name (kernels/laws.hpp), so a new law needs no edit here.
const char* to_string(ContactLaw c) {
  for (const ContactLaw l : kAllContactLaws)
    if (l == c) return with_contact_law(c, [](auto law) { return decltype(law)::name; });
  return "invalid";
}

const char* to_string(Precision p) {
  switch (p) {
    case Precision::Double: return "double";
    case Precision::Mixed: return "mixed";
  }
  return "invalid";
}

const char* to_string(Method m) {
  switch (m) {
    case Method::Euler: return "euler";
    case Method::Heun: return "heun";
    case Method::Adaptive: return "adaptive";
  }
  return "invalid";
}

const char* to_string(InitialKind k) {
  for (const auto& [name, kind] : kInitialKinds)
    if (kind == k) return name.data();  // the literals are NUL-terminated
  return "invalid";
}

std::string default_scene_toml() {
  return R"(# spheroshear built-in default scene (docs/scene.md).
# Units: 2 R_s = 1 (length), k_e = 1 (energy), k_d * area = 1, t0 = 1 (time).

[system]
n = 512                      # number of spherocylinders (even: half big, half small)
packing_fraction = 0.85      # phi; the box is square (aspect_ratio_xy = 1)
aspect_ratio_xy = 1.0        # Lx / Ly
asphericity = 4.0            # alpha = A / R (spine half-length over cap radius)
dispersity = "bidisperse"    # equal numbers of big and small particles
size_ratio = 1.4             # R_b / R_s
seed = 1                     # random initial configuration

[initial]
kind = "random"              # random placement without spine-spine crossings
max_attempts = 1000000       # tries per particle before giving up

[physics]
shear_rate = 2e-3            # gamma dot, in 1/t0 (the paper: 1e-5 .. 1e-6, for production)
contact = "harmonic"         # F = (k_e / d) (1 - r / d)

[integrator]
method = "heun"              # two-stage Heun
dt = 0.02                    # step, in t0

[neighbor]
skin = 0.3                   # Verlet skin on the spine-spine distance

[run]
strain = 20.0                # total strain gamma of the run
discard_strain = 4.0         # transient left out of the averages
checkpoint_every_strain = 1.0

[output]
timeseries_every_strain = 0.02
trajectory_every_strain = 0.5
per_particle = []            # any of "force", "torque", "velocity", "angular_velocity"

[sample]
observables = []             # online analysis into RUN_DIR/analysis (docs/analysis.md); [] = none
)";
}

namespace {
constexpr std::string_view kSourcePrefix = "# Source: ";
}  // namespace

std::string resolved_source(const std::string& resolved_toml) {
  std::istringstream in(resolved_toml);
  std::string line;
  for (int k = 0; k < 3 && std::getline(in, line); ++k)
    if (line.starts_with(kSourcePrefix)) return line.substr(kSourcePrefix.size());
  return "";
}

std::string to_toml(const Scene& sc) {
  std::string src;
  // The file name goes into a comment: no control characters, and UTF-8 only
  // (a file name need not be either).
  const bool utf8 = valid_utf8(sc.source);
  for (const char c : sc.source) {
    const auto u = static_cast<unsigned char>(c);
    src += (u < 0x20 || u == 0x7f || (!utf8 && u >= 0x80)) ? '?' : c;
  }
  std::ostringstream o;
  o << "# spheroshear resolved scene: every key with its value, defaults included.\n"
    << kSourcePrefix << src << "\n"
    << "# Units: 2 R_s = 1, k_e = 1, k_d * area = 1, t0 = 1 (docs/scene.md).\n";
  const SystemSpec& sys = sc.system;
  o << "\n[system]\n"
    << "n = " << sys.n << "\n";
  if (sys.box) {
    o << "box = [" << toml_float((*sys.box)[0]) << ", " << toml_float((*sys.box)[1]) << "]\n"
      << "aspect_ratio_xy = " << toml_float(sys.aspect_ratio_xy)
      << "  # not used: the box is given\n";
  } else {
    if (sys.packing_fraction)
      o << "packing_fraction = " << toml_float(*sys.packing_fraction) << "\n";
    o << "aspect_ratio_xy = " << toml_float(sys.aspect_ratio_xy);
    // Ordered starts take Lx/Ly from their arrangement; the aspect only picks
    // the lattice when neither rows nor columns is given.
    const InitialSpec& ini = sc.initial;
    const bool picks_lattice = is_lattice(ini.kind) && !ini.rows && !ini.columns;
    if (is_bidisperse_ordered(ini.kind) || (is_lattice(ini.kind) && !picks_lattice))
      o << "  # not used: the arrangement sets Lx / Ly";
    o << "\n";
  }
  o << "asphericity = " << toml_float(sys.asphericity) << "\n"
    << "dispersity = " << toml_string(to_string(sys.dispersity)) << "\n"
    << "size_ratio = " << toml_float(sys.size_ratio) << "\n"
    << "seed = " << sys.seed << "\n";

  const InitialSpec& ini = sc.initial;
  o << "\n[initial]\n"
    << "kind = " << toml_string(to_string(ini.kind)) << "\n"
    << "file = " << toml_string(ini.file) << "\n"
    << "frame = " << ini.frame << "\n"
    << "max_attempts = " << ini.max_attempts << "\n";
  // Unset dimensions are derived from system.n (docs/initial.md).
  if (ini.rows) o << "rows = " << *ini.rows << "\n";
  if (ini.columns) o << "columns = " << *ini.columns << "\n";
  o << "displacement = " << (ini.displacement ? "true" : "false") << "\n";

  o << "\n[physics]\n"
    << "shear_rate = " << toml_float(sc.physics.shear_rate) << "\n"
    << "contact = " << toml_string(to_string(sc.physics.contact)) << "\n"
    << "precision = " << toml_string(to_string(sc.physics.precision)) << "\n";

  o << "\n[integrator]\n"
    << "method = " << toml_string(to_string(sc.integrator.method)) << "\n"
    << "dt = " << toml_float(sc.integrator.dt) << "\n";
  if (sc.integrator.method == Method::Adaptive)
    o << "tolerance = " << toml_float(sc.integrator.tolerance) << "\n"
      << "dt_min = " << toml_float(sc.integrator.dt_min) << "\n"
      << "dt_max = " << toml_float(sc.integrator.dt_max) << "\n";

  o << "\n[neighbor]\n"
    << "skin = " << toml_float(sc.neighbor.skin) << "\n";

  o << "\n[run]\n"
    << "strain = " << toml_float(sc.run.strain) << "\n"
    << "discard_strain = " << toml_float(sc.run.discard_strain) << "\n"
    << "checkpoint_every_strain = " << toml_float(sc.run.checkpoint_every_strain) << "\n";

  o << "\n[output]\n"
    << "timeseries_every_strain = " << toml_float(sc.output.timeseries_every_strain) << "\n"
    << "trajectory_every_strain = " << toml_float(sc.output.trajectory_every_strain) << "\n"
    << "per_particle = [";
  for (std::size_t i = 0; i < sc.output.per_particle.size(); ++i)
    o << (i ? ", " : "") << toml_string(sc.output.per_particle[i]);
  o << "]\n";

  const SampleSpec& smp = sc.sample;
  o << "\n[sample]\n"
    << "observables = [";
  for (std::size_t i = 0; i < smp.observables.size(); ++i)
    o << (i ? ", " : "") << toml_string(smp.observables[i]);
  o << "]\n"
    << "every_strain = " << toml_float(smp.every_strain) << "\n";
  // Unset: run.discard_strain (sample_analysis_options in host/analysis/analysis.hpp).
  if (smp.from_strain) o << "from_strain = " << toml_float(*smp.from_strain) << "\n";
  o << "bin_width = " << toml_float(smp.bin_width) << "\n"
    << "window = " << toml_float(smp.window) << "\n"
    << "strip_width = " << toml_float(smp.strip_width) << "\n"
    << "strain_window = " << toml_float(smp.strain_window) << "\n"
    << "grid = " << smp.grid << "\n";
  return o.str();
}

}  // namespace spheroshear
