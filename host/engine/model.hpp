// Particle shapes and the derived constants of the model (seed Sec. II).
//
// Units: 2 R_s = 1, k_e = 1, k_d A_i = 1. For cap radius R and spine
// half-length A = alpha R:
//   area  a = 4 A R + pi R^2
//   S_xx  = 4A^3R/3 + pi A^2 R^2 + 8AR^3/3 + pi R^4/4   (second moments of area,
//   S_yy  = 4AR^3/3 + pi R^4/4                           body frame)
//   I     = (S_xx + S_yy) / a        (trace of the inertia tensor per unit area)
//   dI/I  = (S_xx - S_yy) / (S_xx + S_yy)   (depends on alpha only)
#pragma once

#include <cstdint>
#include <vector>

namespace spheroshear {

struct ShapeConstants {
  double radius = 0.5;
  double half_length = 0;
  double area = 0;
  double inertia = 0;  // I per unit area
  double dI_over_I = 0;
};

ShapeConstants shape_constants(double radius, double asphericity);

// Host-side structure of arrays: the dynamical state and per-particle constants.
struct ParticleState {
  std::vector<double> x, y;    // centre, wrapped into [0, Lx) x [0, Ly)
  std::vector<double> theta;   // spine angle to x, in (-pi, pi]
  std::vector<double> ux, uy;  // unit spine vector (cos theta, sin theta)
  std::vector<double> radius, half_length, inv_inertia;
  std::vector<int> type_id;    // 0 small, 1 big
  int size() const { return static_cast<int>(x.size()); }
  void resize(int n);

  // f(name, s.array...) for every array above, in that order: the engine's
  // copies and registry (host/engine/engine_data.hpp) and the checkpoint
  // mapping (host/setup/simulation.cpp) loop over it. The dynamical arrays
  // change every step; the constants are set once.
  template <class F, class... S>
  static void each_array(F&& f, S&... s) {
    each_dynamic(f, s...);
    each_constant(f, s...);
  }
  template <class F, class... S>
  static void each_dynamic(F&& f, S&... s) {
    f("x", s.x...);
    f("y", s.y...);
    f("theta", s.theta...);
    f("ux", s.ux...);
    f("uy", s.uy...);
  }
  template <class F, class... S>
  static void each_constant(F&& f, S&... s) {
    f("radius", s.radius...);
    f("half_length", s.half_length...);
    f("inv_inertia", s.inv_inertia...);
    f("type_id", s.type_id...);
  }
};
// An array declared in ParticleState but missing from each_array fails here.
static_assert(sizeof(ParticleState) == 9 * sizeof(std::vector<double>) && sizeof(std::vector<int>) == sizeof(std::vector<double>),
              "ParticleState::each_array must list every array");

}  // namespace spheroshear
