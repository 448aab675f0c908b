// Initial configurations: particle sizes and box from the scene, and the
// paper's random placement (seed Sec. II): particles placed one by one at
// random positions and orientations, rejecting any placement whose spine
// would cross another's (cap overlaps are allowed). Seeded and reproducible
// across compilers: the generator is std::mt19937_64 and its output is
// turned into doubles by this file, not by std:: distributions.
#pragma once

#include <cstdint>
#include <random>

#include "host/model.hpp"
#include "host/scene.hpp"

namespace spheroshear {

struct SystemLayout {
  ParticleState state;  // sizes, types, inertia; positions zero
  double lx = 0, ly = 0;
  ShapeConstants small, big;
  double total_area = 0;
};

// Sizes (bidisperse: equal numbers, i even small, i odd big; R_s = 0.5,
// R_b = size_ratio R_s) and the box from packing_fraction or box.
SystemLayout make_layout(const Scene& scene);

// Fills positions and orientations at random. Throws InputError naming
// system.packing_fraction when a particle cannot be placed.
void place_random(SystemLayout& layout, const Scene& scene);

// Uniform double in [0, 1) from 53 random bits.
inline double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

}  // namespace spheroshear
