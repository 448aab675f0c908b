// Scene: what to simulate, as read from a TOML file (docs/scene.md).
//
// Owns parsing, defaults, validation and the resolved-scene writer. It knows
// nothing about arrays or kernels (it takes ContactLaw from kernels/laws.hpp,
// where each law has its name, and the engine's Method and Precision from
// host/engine/types.hpp): host/setup/simulation.cpp turns a Scene into state. Every error names the key and, where the file has one, the line.
// The fields below hold each key's type and default; the rest of a key (its
// range, unit, meaning, TOML name) is declared once in scene_keys()
// (host/scene/schema.hpp), which also lists the keys at run time.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/engine/types.hpp"  // Method, with_method, Precision: the engine's choices
#include "host/scene/toml_format.hpp"  // shortest(), for the callers that name numbers
#include "kernels/laws.hpp"  // ContactLaw, kAllContactLaws: the enum lives with its laws

namespace spheroshear {

enum class Dispersity { Monodisperse, Bidisperse };
// Random and File: docs/scene.md; the others are the ordered starts of the
// seed's Sec. V (host/setup/ordered.hpp, docs/initial.md).
enum class InitialKind {
  Random,
  File,
  BidisperseStacks,
  PhaseSeparated,
  SingleSizeRows,
  Lattice,
  LatticeDefect,
  LatticeRowShifts,
  LatticeColumnShifts,
};

struct SystemSpec {
  std::int64_t n = 1024;
  // Exactly one of packing_fraction / box is given; the other is derived.
  std::optional<double> packing_fraction = 0.905;
  std::optional<std::array<double, 2>> box;  // [Lx, Ly]
  double aspect_ratio_xy = 1.0;              // Lx / Ly when packing_fraction is given
  double asphericity = 4.0;                  // alpha = A / R
  Dispersity dispersity = Dispersity::Bidisperse;
  double size_ratio = 1.4;  // R_b / R_s (bidisperse only)
  std::uint64_t seed = 1;
};

struct InitialSpec {
  InitialKind kind = InitialKind::Random;
  std::string file;            // kind = "file": a checkpoint or a GSD file
  std::int64_t frame = -1;     // GSD frame index, -1 = last
  std::int64_t max_attempts = 1000000;  // tries per particle (placement, displacement)
  // Ordered starts (docs/initial.md): dimensions of the arrangement; unset
  // means derived from system.n (columns: 10 for the bidisperse row kinds).
  std::optional<std::int64_t> rows, columns;
  bool displacement = true;  // random displacement within the Voronoi cell
};

struct PhysicsSpec {
  double shear_rate = 1e-5;  // gamma dot, in units of 1/t0
  ContactLaw contact = ContactLaw::Harmonic;
  Precision precision = Precision::Double;
};

struct IntegratorSpec {
  Method method = Method::Heun;
  // Fixed methods: the step. Adaptive: the first step and the unit of the
  // sampling schedule (sample, frame, checkpoint and analysis times are whole
  // multiples of it and are landed on exactly).
  double dt = 0.02;
  // Adaptive Heun-Euler only (docs/scene.md): the largest local error per
  // step, absolute, in units of the small diameter 2 R_s (positions; angles
  // count times A + R, the particle's outer extent), and the step bounds.
  double tolerance = 1e-3;
  double dt_min = 1e-6;
  double dt_max = 0.1;
};

struct NeighborSpec {
  double skin = 0.3;  // Verlet skin on the spine-spine distance, units of 2 R_s
};

struct RunSpec {
  double strain = 10.0;          // total strain of the run
  double discard_strain = 2.0;   // transient left out of summary.json
  double checkpoint_every_strain = 1.0;
};

struct OutputSpec {
  double timeseries_every_strain = 0.01;
  double trajectory_every_strain = 0.0;  // 0 = no trajectory frames
  // Float64 per-particle extras in trajectory.gsd under log/particles/...:
  // any of "force", "torque", "velocity", "angular_velocity".
  std::vector<std::string> per_particle;
};

// What the run analyses online (host/analysis/analysis.hpp), at every sample, with
// the same code as `spheroshear analyze`; results in RUN_DIR/analysis/.
struct SampleSpec {
  std::vector<std::string> observables;  // names of analysis_observables() (host/scene/observables.hpp), or "all"; empty = none
  double every_strain = 0;               // 0 = output.timeseries_every_strain
  std::optional<double> from_strain;     // ensemble averages from here; default run.discard_strain
  double bin_width = 0.2;                // C_n bins (paper: 0.1 for alpha = 0.01, 0.2 for alpha = 4)
  double window = 0.5;                   // square window width of the correlation functions
  double strip_width = 1.0;              // flow-profile strips
  double strain_window = 5.0;            // Delta gamma of windowed averages
  std::int64_t grid = 12;                // local nematic field: grid x grid cells
};

struct Scene {
  SystemSpec system;
  InitialSpec initial;
  PhysicsSpec physics;
  IntegratorSpec integrator;
  NeighborSpec neighbor;
  RunSpec run;
  OutputSpec output;
  SampleSpec sample;
  std::string source = "<built-in>";  // file the scene came from
};

// Parses a scene from TOML text. `origin` names the file in error messages.
// Applies `overrides` ("section.key=value", TOML value syntax; a bare word is
// taken as a string) before validation. Throws InputError naming the key and
// line for unknown keys, wrong types and impossible values.
Scene parse_scene(const std::string& toml_text, const std::string& origin,
                  const std::vector<std::string>& overrides = {});
Scene load_scene(const std::string& path, const std::vector<std::string>& overrides = {});

// The built-in default scene (bidisperse, alpha = 4; about a minute here).
std::string default_scene_toml();

// The resolved scene: every key with its value, defaults included; parsing it
// again gives the same Scene.
std::string to_toml(const Scene& scene);

// The source named in the header of a to_toml() text (the file the scene
// first came from), or "" when the text has no such header.
std::string resolved_source(const std::string& resolved_toml);

// Validation that needs only the scene (ranges, consistency). Throws InputError.
void validate(const Scene& scene);

// Names used in TOML for the enums.
const char* to_string(Dispersity d);
const char* to_string(ContactLaw c);
const char* to_string(Precision p);
const char* to_string(Method m);
const char* to_string(InitialKind k);

}  // namespace spheroshear
