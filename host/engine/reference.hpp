// Serial brute-force reference: O(N^2) over all pairs, no neighbor list, no
// cells, theta integrated directly with cos/sin. The fast engine is tested
// against it (tests/equivalence_*). It shares only the contact law
// (kernels/contact.hpp, kernels/laws.hpp), which has its own tests against
// brute-force sampling and the formulas (tests/unit_laws.cpp), and the
// dispatches that pick a law and a method (with_contact_law, with_method).
#pragma once

#include <vector>

#include "host/engine/engine.hpp"

namespace spheroshear {

struct ReferenceResult {
  std::vector<double> fx, fy, tau;
  double energy = 0;
  double wxx = 0, wxy = 0, wyx = 0, wyy = 0;
  long contacts = 0;
};

// Forces, torques, energy and virial of `s` (orientations from theta) in the
// box at strain coordinate gamma.
ReferenceResult reference_forces(const ParticleState& s, const EngineParams& p, double gamma);

// One whole step (Euler or Heun, per p.method) from step index `step`,
// returning the new state with positions wrapped as the engine wraps them.
ParticleState reference_step(const ParticleState& s, const EngineParams& p, std::int64_t step);

// The Lees-Edwards strain coordinate at a step, computed independently.
double reference_gamma(const EngineParams& p, std::int64_t step);

}  // namespace spheroshear
