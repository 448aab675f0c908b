// From a scene to a ready engine: sizes, box, initial configuration and the
// engine parameters. Owns the mapping from scene vocabulary to EngineParams;
// knows nothing about output.
#pragma once

#include <cstdint>
#include <string>

#include "host/io/checkpoint.hpp"
#include "host/engine/engine.hpp"
#include "host/setup/init.hpp"
#include "host/scene/scene.hpp"

namespace spheroshear {

struct SimulationSetup {
  EngineParams params;
  ParticleState state;
  SystemLayout layout;  // sizes and shape constants (positions unused)
};

// Builds the initial state of a scene (random or from a file). Throws
// InputError for impossible scenes (packing unreachable, box too small).
SimulationSetup setup_simulation(const Scene& scene, int threads);
EngineParams engine_params(const Scene& scene, const SystemLayout& layout, int threads);

// The step counts of the scene's strain schedule (strain / (rate dt), or
// time / dt when unsheared), rounded to whole steps.
struct Schedule {
  std::int64_t total_steps = 0;
  std::int64_t discard_steps = 0;
  std::int64_t sample_every = 1;
  std::int64_t frame_every = 0;  // 0 = no trajectory
  std::int64_t checkpoint_every = 1;
  double strain_per_step = 0;   // shear_rate * dt, or dt when unsheared
};
Schedule make_schedule(const Scene& scene);

// Engine state <-> checkpoint.
Checkpoint make_checkpoint(const Engine& engine, const std::string& scene_toml);
Engine engine_from_checkpoint(const Scene& scene, const Checkpoint& cp, int threads,
                              Backend backend = default_backend());

}  // namespace spheroshear
