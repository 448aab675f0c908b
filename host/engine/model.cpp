#include "host/engine/model.hpp"

#include <cmath>
#include <numbers>

namespace spheroshear {

ShapeConstants shape_constants(double radius, double asphericity) {
  constexpr double pi = std::numbers::pi;
  const double r = radius, a = asphericity * radius;
  ShapeConstants c;
  c.radius = r;
  c.half_length = a;
  c.area = 4 * a * r + pi * r * r;
  const double r2 = r * r, r4 = r2 * r2;
  const double sxx = 4 * a * a * a * r / 3 + pi * a * a * r2 + 8 * a * r2 * r / 3 + pi * r4 / 4;
  const double syy = 4 * a * r2 * r / 3 + pi * r4 / 4;
  c.inertia = (sxx + syy) / c.area;
  c.dI_over_I = (sxx - syy) / (sxx + syy);
  return c;
}

void ParticleState::resize(int n) {
  each_array([n](const char*, auto& v) { v.assign(n, 0); }, *this);
}

}  // namespace spheroshear
