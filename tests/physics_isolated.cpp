// The isolated particle (seed eq. for dtheta/dt with no contacts): rotation
// period 2 pi / (shear_rate sqrt(1 - (dI/I)^2)) for a half turn, affine
// translation, and the derived shape constants.
#include <gtest/gtest.h>

#include <cmath>

#include "host/engine/engine.hpp"
#include "host/engine/model.hpp"

using namespace spheroshear;

TEST(Shape, DerivedConstants) {
  EXPECT_NEAR(shape_constants(0.5, 4).dI_over_I, 0.9201, 5e-5);
  EXPECT_NEAR(shape_constants(0.7, 4).dI_over_I, shape_constants(0.5, 4).dI_over_I, 1e-15);
  const ShapeConstants disk = shape_constants(0.5, 0);
  EXPECT_DOUBLE_EQ(disk.area, M_PI * 0.25);
  EXPECT_DOUBLE_EQ(disk.inertia, 0.25 / 2);  // R^2 / 2 for a disk
  EXPECT_EQ(disk.dI_over_I, 0);
  // alpha = 0.01: dI/I ~ (8/3pi) alpha to first order, no cancellation.
  const double a = 0.01, small = shape_constants(0.5, a).dI_over_I;
  EXPECT_NEAR(small / (8 * a / (3 * M_PI)), 1, 0.02);
  EXPECT_DOUBLE_EQ(shape_constants(0.5, 4).area, 4 * 2 * 0.5 + M_PI * 0.25);
}

namespace {

Engine isolated(double alpha, double rate, double theta0, Method method, double dt) {
  const ShapeConstants c = shape_constants(0.5, alpha);
  ParticleState s;
  s.resize(1);
  s.radius[0] = c.radius;
  s.half_length[0] = c.half_length;
  s.inv_inertia[0] = 1 / c.inertia;
  s.x[0] = 3;
  s.y[0] = 7.25;
  s.theta[0] = theta0;
  EngineParams p;
  p.lx = p.ly = 40;
  p.shear_rate = rate;
  p.dt = dt;
  p.method = method;
  p.dI_over_I = c.dI_over_I;
  p.rods = alpha > 0;
  return Engine(p, s);
}

}  // namespace

TEST(Isolated, HalfTurnPeriodMatchesJefferyLaw) {
  const double rate = 0.01, dt = 0.02, a = shape_constants(0.5, 4).dI_over_I;
  const double period = 2 * M_PI / (rate * std::sqrt(1 - a * a));
  Engine e = isolated(4, rate, M_PI / 2, Method::Heun, dt);
  // theta decreases monotonically; unwrap it and interpolate the time at
  // which it has turned by pi.
  double unwrapped = M_PI / 2, prev = e.state().theta[0];
  for (;;) {
    const double before = unwrapped, t_before = e.time();
    e.step();
    const double th = e.state().theta[0];
    unwrapped += std::remainder(th - prev, 2 * M_PI);
    prev = th;
    if (unwrapped <= -M_PI / 2) {
      const double frac = (before + M_PI / 2) / (before - unwrapped);
      const double t = t_before + frac * (e.time() - t_before);
      EXPECT_NEAR(t / period, 1, 1e-6);
      break;
    }
    ASSERT_LT(e.time(), 2 * period);
  }
}

TEST(Isolated, AffineTranslationAndAngularVelocity) {
  const double rate = 1e-3;
  Engine e = isolated(4, rate, 0.3, Method::Heun, 0.02);
  const double x0 = e.state().x[0], y0 = e.state().y[0];
  e.steps(1000);
  EXPECT_NEAR(e.state().x[0], x0 + rate * y0 * e.time(), 1e-12);
  EXPECT_DOUBLE_EQ(e.state().y[0], y0);
  e.compute_forces();
  std::vector<double> vx, vy, w;
  e.velocities(vx, vy, w);
  const double a = shape_constants(0.5, 4).dI_over_I;
  EXPECT_NEAR(w[0], -rate * 0.5 * (1 - a * std::cos(2 * e.state().theta[0])), 1e-15);
}

TEST(Isolated, DisksDoNotRotateAndEulerEqualsExactFlow) {
  Engine e = isolated(0, 1e-2, 0.7, Method::Euler, 0.05);
  e.steps(500);
  EXPECT_EQ(e.state().theta[0], 0.7);
  EXPECT_NEAR(e.state().x[0], 3 + 1e-2 * 7.25 * e.time(), 1e-12);
}
