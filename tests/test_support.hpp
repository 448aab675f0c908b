// Shared helpers of the test programs: seeded configurations and engine
// parameters built the way the product builds them.
#pragma once

#include <cmath>
#include <random>

#include "host/engine/engine.hpp"
#include "host/setup/init.hpp"
#include "host/scene/scene.hpp"
#include "host/setup/simulation.hpp"

namespace spheroshear::test {

inline Scene scene_for(int n, double packing, double alpha, bool bidisperse = true,
                       std::uint64_t seed = 7) {
  Scene s;
  s.system.n = n;
  s.system.packing_fraction = packing;
  s.system.asphericity = alpha;
  s.system.dispersity = bidisperse ? Dispersity::Bidisperse : Dispersity::Monodisperse;
  s.system.seed = seed;
  s.physics.shear_rate = 1e-3;
  return s;
}

// A random configuration and its engine parameters (threads as given).
inline SimulationSetup random_setup(int n, double packing, double alpha, bool bidisperse = true,
                                    std::uint64_t seed = 7, int threads = 1) {
  return setup_simulation(scene_for(n, packing, alpha, bidisperse, seed), threads);
}

inline double max_abs_diff(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::fabs(a[i] - b[i]));
  return m;
}

inline double max_abs(const std::vector<double>& a) {
  double m = 0;
  for (double v : a) m = std::max(m, std::fabs(v));
  return m;
}

}  // namespace spheroshear::test
