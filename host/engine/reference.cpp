#include "host/engine/reference.hpp"

#include <cmath>

#include "kernels/box.hpp"
#include "kernels/contact.hpp"

namespace spheroshear {

double reference_gamma(const EngineParams& p, std::int64_t step) {
  const double period = p.lx / p.ly;
  double g = p.gamma0 + static_cast<double>(step) * p.shear_rate * p.dt;
  // Reset by Lx/Ly until gamma is in (-Lx/2Ly, Lx/2Ly].
  while (g > 0.5 * period) g -= period;
  while (g <= -0.5 * period) g += period;
  return g;
}

namespace {

template <class Law>
ReferenceResult forces_with(const ParticleState& s, const EngineParams& p, double gamma) {
  const int n = s.size();
  ReferenceResult r;
  r.fx.assign(n, 0);
  r.fy.assign(n, 0);
  r.tau.assign(n, 0);
  const LeesEdwardsBox box = LeesEdwardsBox::make(p.lx, p.ly, gamma);
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      double dx = s.x[i] - s.x[j], dy = s.y[i] - s.y[j];
      box.min_image<true>(dx, dy);
      PairContact c;
      bool hit;
      if (p.rods) {
        const double uix = std::cos(s.theta[i]), uiy = std::sin(s.theta[i]);
        const double ujx = std::cos(s.theta[j]), ujy = std::sin(s.theta[j]);
        hit = rod_contact<Law>(dx, dy, uix, uiy, s.half_length[i], s.radius[i], ujx, ujy, s.half_length[j],
                               s.radius[j], c);
      } else {
        hit = disk_contact<Law>(dx, dy, s.radius[i], s.radius[j], c);
      }
      if (!hit) continue;
      r.fx[i] += c.fx;
      r.fy[i] += c.fy;
      r.fx[j] -= c.fx;
      r.fy[j] -= c.fy;
      r.tau[i] += c.tau_i;
      r.tau[j] += c.tau_j;
      r.energy += c.energy;
      r.wxx += dx * c.fx;
      r.wxy += dx * c.fy;
      r.wyx += dy * c.fx;
      r.wyy += dy * c.fy;
      ++r.contacts;
    }
  }
  return r;
}

}  // namespace

// The law through the engine's own dispatch (kernels/laws.hpp): the oracle
// checks the geometry and the sums, not which law a scene names.
ReferenceResult reference_forces(const ParticleState& s, const EngineParams& p, double gamma) {
  return with_contact_law(p.law, [&](auto law) { return forces_with<decltype(law)>(s, p, gamma); });
}

namespace {

void rates(const ParticleState& s, const EngineParams& p, double gamma, std::vector<double>& vx,
           std::vector<double>& vy, std::vector<double>& w) {
  const ReferenceResult f = reference_forces(s, p, gamma);
  const int n = s.size();
  vx.assign(n, 0);
  vy.assign(n, 0);
  w.assign(n, 0);
  for (int i = 0; i < n; ++i) {
    vx[i] = p.shear_rate * s.y[i] + f.fx[i];
    vy[i] = f.fy[i];
    if (p.rods)
      w[i] = -p.shear_rate * 0.5 * (1 - p.dI_over_I * std::cos(2 * s.theta[i])) +
             f.tau[i] * s.inv_inertia[i];
  }
}

}  // namespace

namespace {

// S + h v for every particle.
ParticleState euler_from(const ParticleState& s, double h, const std::vector<double>& vx,
                         const std::vector<double>& vy, const std::vector<double>& w) {
  ParticleState out = s;
  for (int i = 0; i < s.size(); ++i) {
    out.x[i] = s.x[i] + h * vx[i];
    out.y[i] = s.y[i] + h * vy[i];
    out.theta[i] = s.theta[i] + h * w[i];
  }
  return out;
}

// The unwrapped end of each method's step, through the engine's dispatch
// (with_method): a new method has no reference until it has an overload here.
ParticleState step_with(const ParticleState& s, const EngineParams& p, std::int64_t step, EulerMethod) {
  std::vector<double> vx1, vy1, w1;
  rates(s, p, reference_gamma(p, step), vx1, vy1, w1);
  return euler_from(s, p.dt, vx1, vy1, w1);
}

ParticleState step_with(const ParticleState& s, const EngineParams& p, std::int64_t step, HeunMethod) {
  const int n = s.size();
  std::vector<double> vx1, vy1, w1;
  rates(s, p, reference_gamma(p, step), vx1, vy1, w1);
  const ParticleState pred = euler_from(s, p.dt, vx1, vy1, w1);
  std::vector<double> vx2, vy2, w2;
  rates(pred, p, reference_gamma(p, step + 1), vx2, vy2, w2);
  ParticleState out = s;
  for (int i = 0; i < n; ++i) {
    out.x[i] = s.x[i] + 0.5 * p.dt * (vx1[i] + vx2[i]);
    out.y[i] = s.y[i] + 0.5 * p.dt * (vy1[i] + vy2[i]);
    out.theta[i] = s.theta[i] + 0.5 * p.dt * (w1[i] + w2[i]);
  }
  return out;
}

// An adaptive attempt of size dt is a Heun step (its first one, from step 0).
ParticleState step_with(const ParticleState& s, const EngineParams& p, std::int64_t step, AdaptiveMethod) {
  return step_with(s, p, step, HeunMethod{});
}

}  // namespace

ParticleState reference_step(const ParticleState& s, const EngineParams& p, std::int64_t step) {
  const int n = s.size();
  ParticleState out = with_method(p.method, [&](auto method) { return step_with(s, p, step, method); });
  const double g1 = reference_gamma(p, step + 1);
  // Wrap: periodic in x; crossing y shifts x by the Lees-Edwards offset.
  const double offset = g1 * p.ly;
  for (int i = 0; i < n; ++i) {
    while (out.y[i] >= p.ly) {
      out.y[i] -= p.ly;
      out.x[i] -= offset;
    }
    while (out.y[i] < 0) {
      out.y[i] += p.ly;
      out.x[i] += offset;
    }
    if (out.y[i] >= p.ly) {  // -ulp/2 < y < 0 rounds to y + Ly == Ly
      out.y[i] -= p.ly;
      out.x[i] -= offset;
    }
    out.x[i] = std::fmod(out.x[i], p.lx);
    if (out.x[i] < 0) out.x[i] += p.lx;
    if (p.rods) out.theta[i] = std::remainder(out.theta[i], 2 * M_PI);
    out.ux[i] = std::cos(out.theta[i]);
    out.uy[i] = std::sin(out.theta[i]);
  }
  return out;
}

}  // namespace spheroshear
