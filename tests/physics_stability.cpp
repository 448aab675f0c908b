// Numerical stability of the contact law and the time loop at the model's
// singular and extreme points (docs/model.md):
//   - parallel and anti-parallel stacked rods, exactly and nearly parallel
//     (the midpoint rule, its switch-over at kParallelTolerance, continuity
//     of the force, the documented torque kink, Newton's third law bitwise);
//   - a row of exactly parallel stacked rods sheared across the y boundary;
//   - crossing spines and coincident centres (r = 0): finite 1/d forces with
//     a defined direction, the exact crossing-event count, separation;
//   - alpha = 0 and alpha = 0.01 against long-double evaluations;
//   - a tip swept into a new contact by rotation alone (list rebuild test);
//   - dense packings (0.95) sheared and relaxed from large overlaps;
//   - mixed precision (float pair kernel) on a dense alpha = 4 system: finite,
//     and its pressure that of the double run;
//   - contacts across the sheared boundary through the strain wrap, and the
//     range and exactness of the strain coordinate over many wraps;
//   - extreme shear rates (1e-7, 1e-2): the strain bookkeeping exact at
//     10^9 steps (engines started there), wrapping, no count or size drift;
//   - a non-finite state stops a run with exit code 3, a message naming
//     integrator.dt and the last checkpoint intact;
//   - known defects, skipped (end of file).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cli_support.hpp"
#include "host/io/checkpoint.hpp"
#include "host/engine/reference.hpp"
#include "kernels/box.hpp"
#include "kernels/contact.hpp"
#include "kernels/geometry.hpp"
#include "test_support.hpp"

using namespace spheroshear;
using namespace spheroshear::test;

namespace {

struct Rod {
  double x, y, theta, radius, alpha;
};

// A hand-made state: sizes, inertia and types as make_layout sets them.
ParticleState make_rods(const std::vector<Rod>& rods) {
  ParticleState s;
  s.resize(static_cast<int>(rods.size()));
  for (std::size_t i = 0; i < rods.size(); ++i) {
    const Rod& r = rods[i];
    const ShapeConstants c = shape_constants(r.radius, r.alpha);
    s.x[i] = r.x;
    s.y[i] = r.y;
    s.theta[i] = r.theta;
    s.radius[i] = c.radius;
    s.half_length[i] = c.half_length;
    s.inv_inertia[i] = 1.0 / c.inertia;
    s.type_id[i] = r.radius > 0.5 ? 1 : 0;
  }
  return s;
}

EngineParams box_params(double lx, double ly, double alpha = 4.0) {
  EngineParams p;
  p.lx = lx;
  p.ly = ly;
  p.rods = alpha > 0;
  p.dI_over_I = shape_constants(0.5, alpha).dI_over_I;
  p.threads = 0;  // serial launcher
  return p;
}

std::string sci(double v) {
  std::ostringstream o;
  o << std::scientific << std::setprecision(3) << v;
  return o.str();
}

bool all_finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double a) { return std::isfinite(a); });
}

// Largest |u - (cos theta, sin theta)|: the two orientation records agree.
double orientation_drift(const ParticleState& s) {
  double m = 0;
  for (int i = 0; i < s.size(); ++i)
    m = std::max({m, std::fabs(s.ux[i] - std::cos(s.theta[i])),
                  std::fabs(s.uy[i] - std::sin(s.theta[i]))});
  return m;
}

bool state_finite(const ParticleState& s) {
  return all_finite(s.x) && all_finite(s.y) && all_finite(s.theta) && all_finite(s.ux) &&
         all_finite(s.uy);
}

// Every centre in [0, Lx) x [0, Ly) and theta in (-pi, pi] (rods).
::testing::AssertionResult inside_box(const ParticleState& s, const EngineParams& p) {
  for (int i = 0; i < s.size(); ++i) {
    if (!(s.x[i] >= 0 && s.x[i] < p.lx && s.y[i] >= 0 && s.y[i] < p.ly))
      return ::testing::AssertionFailure()
             << "particle " << i << " at (" << s.x[i] << ", " << s.y[i] << ") outside [0, " << p.lx
             << ") x [0, " << p.ly << ")";
    if (p.rods && !(s.theta[i] > -M_PI - 1e-15 && s.theta[i] <= M_PI + 1e-15))
      return ::testing::AssertionFailure() << "particle " << i << " theta " << s.theta[i];
  }
  return ::testing::AssertionSuccess();
}

// The natural force scale of a configuration: the largest single contact
// force |F_ij| (net forces nearly cancel in a dense packing, so a tolerance
// relative to them would measure rounding in the cancellation).
double max_pair_force(const ParticleState& s, const EngineParams& p, double gamma) {
  const LeesEdwardsBox box = LeesEdwardsBox::make(p.lx, p.ly, gamma);
  double m = 0;
  for (int i = 0; i < s.size(); ++i)
    for (int j = i + 1; j < s.size(); ++j) {
      double dx = s.x[i] - s.x[j], dy = s.y[i] - s.y[j];
      box.min_image<true>(dx, dy);
      PairContact c;
      const bool hit =
          p.rods ? rod_contact<HarmonicLaw>(dx, dy, std::cos(s.theta[i]), std::sin(s.theta[i]),
                                            s.half_length[i], s.radius[i], std::cos(s.theta[j]),
                                            std::sin(s.theta[j]), s.half_length[j], s.radius[j], c)
                 : disk_contact<HarmonicLaw>(dx, dy, s.radius[i], s.radius[j], c);
      if (hit) m = std::max(m, std::hypot(c.fx, c.fy));
    }
  return m;
}

// Engine forces and torques equal the brute-force reference to `rel` of the
// force scale (the larger of the largest net and the largest contact force;
// torques: that times the largest half-length).
::testing::AssertionResult matches_reference(const Engine& e, double gamma, double rel) {
  const ParticleState& s = e.state();
  const ReferenceResult r = reference_forces(s, e.params(), gamma);
  if (e.params().law != ContactLaw::Harmonic) return ::testing::AssertionFailure() << "harmonic only";
  const double scale = std::max({max_abs(r.fx), max_abs(r.fy), max_pair_force(s, e.params(), gamma)}) + 1e-300;
  const double tscale = scale * std::max(max_abs(s.half_length), 1e-300);
  const double dfx = max_abs_diff(e.forces_x(), r.fx), dfy = max_abs_diff(e.forces_y(), r.fy);
  const double dtau = max_abs_diff(e.torques(), r.tau);
  // Plus an absolute floor of 1e-14 for the rounding of 1 - r/d (about 1e-16
  // per contact whatever the force) where all contacts are nearly released.
  const double ftol = rel * scale + 1e-14, ttol = rel * tscale + 1e-14 * max_abs(s.half_length);
  if (!(dfx <= ftol && dfy <= ftol && (!e.params().rods || dtau <= ttol)))
    return ::testing::AssertionFailure() << "engine vs reference: |dFx| " << dfx << " |dFy| " << dfy
                                         << " |dtau| " << dtau << " (force scale " << scale << ")";
  return ::testing::AssertionSuccess();
}

// Engine step from `before` at step index k against reference_step.
::testing::AssertionResult step_matches_reference(const ParticleState& got, const ParticleState& before,
                                                  const EngineParams& p, std::int64_t k, double tol) {
  const ParticleState ref = reference_step(before, p, k);
  // Compared as Lees-Edwards images: (x, Ly) and (x - gamma Ly, 0) are one point.
  const LeesEdwardsBox box = LeesEdwardsBox::make(p.lx, p.ly, reference_gamma(p, k + 1));
  for (int i = 0; i < got.size(); ++i) {
    double dx = got.x[i] - ref.x[i], dy = got.y[i] - ref.y[i];
    box.min_image<true>(dx, dy);
    const double dth = std::remainder(got.theta[i] - ref.theta[i], 2 * M_PI);
    if (!(std::fabs(dx) <= tol && std::fabs(dy) <= tol && std::fabs(dth) <= tol))
      return ::testing::AssertionFailure() << "step " << k << " particle " << i << ": dx " << dx
                                           << " dy " << dy << " dtheta " << dth;
  }
  return ::testing::AssertionSuccess();
}

struct PairResult {
  double fx0, fy0, fx1, fy1, tau0, tau1;
  std::int64_t contacts, parallel;
};

PairResult pair_forces(const ParticleState& s, const EngineParams& p) {
  Engine e(p, s);
  e.compute_forces();
  PairResult r{e.forces_x()[0], e.forces_y()[0], e.forces_x()[1], e.forces_y()[1],
               e.torques()[0],  e.torques()[1],  0,              0};
  const Measurement m = e.measure();
  r.contacts = m.contacts;
  r.parallel = m.parallel_contacts;
  return r;
}

bool finite(const PairResult& r) {
  return std::isfinite(r.fx0) && std::isfinite(r.fy0) && std::isfinite(r.fx1) &&
         std::isfinite(r.fy1) && std::isfinite(r.tau0) && std::isfinite(r.tau1);
}

}  // namespace

// ---------------------------------------------------------------------------
// 1. Stacked rods at relative angle 0, +-eps, parallel and anti-parallel.
//
// Rod 0 at c0 with spine u; rod 1 at c0 + 1.0 u + 0.8 perp(u), A = 2, R = 0.5:
// projections overlap on [-1, 2] in rod 0's frame (length L = 3, midpoint
// s = 0.5). At exactly parallel: F on 0 = -(1 - 0.8) perp(u), tau_0 =
// 0.5 (-0.2) = -0.1, tau_1 = (0.5 - 1) (0.2) = -0.1 (lever -0.5 u). At a
// relative angle eps the contact moves to an end of the overlap, so the
// torque jumps by |F| L / 2 (the model's kink, docs/model.md) while the
// force changes by O(eps).
TEST(Stability, NearlyParallelStackedRods) {
  const double R = 0.5, alpha = 4.0, A = 2.0, dsum = 1.0, h = 0.8, shift = 1.0;
  const double L = 3.0, s_mid = 0.5;
  const double fmag0 = (1 - h / dsum) / dsum;
  const EngineParams p = box_params(40, 40);
  const double epsilons[] = {1e-15, 1e-13, 1e-11, 1e-9, 1e-7, 1e-6};
  int parallel_branch = 0, endpoint_branch = 0;
  for (double phi : {0.0, 0.7, -2.0}) {
    for (bool anti : {false, true}) {
      SCOPED_TRACE(::testing::Message() << "phi " << phi << (anti ? " anti-parallel" : " parallel"));
      const double ux = std::cos(phi), uy = std::sin(phi), px = -uy, py = ux;
      const double c0x = 10, c0y = 10;
      auto state_at = [&](double eps, bool swap) {
        const double th1 = std::remainder(phi + (anti ? M_PI : 0.0) + eps, 2 * M_PI);
        Rod r0{c0x, c0y, phi, R, alpha};
        Rod r1{c0x + shift * ux + h * px, c0y + shift * uy + h * py, th1, R, alpha};
        return swap ? make_rods({r1, r0}) : make_rods({r0, r1});
      };
      // Relative angle as the engine sees it (sin of the angle between the lines).
      auto rel_angle = [&](const ParticleState& s) {
        return std::fabs(std::cos(s.theta[0]) * std::sin(s.theta[1]) -
                         std::sin(s.theta[0]) * std::cos(s.theta[1]));
      };
      const ParticleState s0 = state_at(0.0, false);
      const double eps0 = rel_angle(s0);
      EXPECT_LE(eps0, 1e-15);
      const PairResult f0 = pair_forces(s0, p);
      ASSERT_TRUE(finite(f0));
      // Exactly parallel: the midpoint rule, by hand (off-centre, so tau != 0).
      EXPECT_EQ(f0.contacts, 1);
      EXPECT_EQ(f0.parallel, 1);
      EXPECT_NEAR(f0.fx0, -fmag0 * px, 2e-14);
      EXPECT_NEAR(f0.fy0, -fmag0 * py, 2e-14);
      EXPECT_NEAR(f0.tau0, s_mid * -fmag0, 2e-14);
      EXPECT_NEAR(f0.tau1, (s_mid - shift) * fmag0, 2e-14);
      EXPECT_EQ(f0.fx1, -f0.fx0);
      EXPECT_EQ(f0.fy1, -f0.fy0);
      const double fabs0 = std::hypot(f0.fx0, f0.fy0);

      for (double e1 : epsilons) {
        for (double eps : {e1, -e1}) {
          SCOPED_TRACE(::testing::Message() << "eps " << eps);
          const ParticleState s = state_at(eps, false);
          const double ea = rel_angle(s);
          const PairResult f = pair_forces(s, p);
          ASSERT_TRUE(finite(f));
          ASSERT_EQ(f.contacts, 1);
          // Newton's third law, bitwise.
          EXPECT_EQ(f.fx1, -f.fx0);
          EXPECT_EQ(f.fy1, -f.fy0);
          // Force continuous through parallel: |F(eps) - F(0)| = O(eps L / d).
          const double bound = 10 * (ea + eps0) * L / dsum;
          const double dF = std::hypot(f.fx0 - f0.fx0, f.fy0 - f0.fy0);
          EXPECT_LE(dF, bound) << "relative angle " << ea;
          // Torques bounded by |F| times the lever arm (at most A).
          const double fabs_e = std::hypot(f.fx0, f.fy0);
          EXPECT_LE(std::fabs(f.tau0), fabs_e * A * (1 + 1e-12));
          EXPECT_LE(std::fabs(f.tau1), fabs_e * A * (1 + 1e-12));
          const double dt0 = std::fabs(f.tau0 - f0.tau0), dt1 = std::fabs(f.tau1 - f0.tau1);
          if (ea <= kParallelTolerance) {
            // Midpoint rule: torque continuous within the parallel branch.
            ++parallel_branch;
            EXPECT_EQ(f.parallel, 1);
            EXPECT_LE(dt0, bound * A + 1e-15);
            EXPECT_LE(dt1, bound * A + 1e-15);
          } else {
            // Endpoint rule: the contact sits at an end of the overlap, L / 2
            // from the midpoint: the torque jumps by |F| L / 2, no more.
            ++endpoint_branch;
            EXPECT_EQ(f.parallel, 0);
            const double jump = fabs0 * L / 2;
            EXPECT_LE(dt0, (jump + bound * A) * (1 + 1e-12));
            EXPECT_LE(dt1, (jump + bound * A) * (1 + 1e-12));
            EXPECT_GE(dt0, jump - bound * A - 1e-12) << "the documented kink at parallel is missing";
            EXPECT_GE(dt1, jump - bound * A - 1e-12) << "the documented kink at parallel is missing";
          }
          // Symmetric in (i, j): swapping the indices gives the same physics.
          const PairResult g = pair_forces(state_at(eps, true), p);
          EXPECT_NEAR(g.fx1, f.fx0, 1e-13);
          EXPECT_NEAR(g.fy1, f.fy0, 1e-13);
          EXPECT_NEAR(g.tau1, f.tau0, 1e-12);
          EXPECT_NEAR(g.tau0, f.tau1, 1e-12);
        }
      }
    }
  }
  EXPECT_GT(parallel_branch, 0);
  EXPECT_GT(endpoint_branch, 0);
}

// ---------------------------------------------------------------------------
// 2. A row of five exactly parallel, staggered stacked rods across the y
// boundary, sheared: the stage-by-stage torques chatter through parallel.
TEST(Stability, ParallelStackShearedMatchesReference) {
  const double lx = 16, ly = 16;  // three cells a side: the cell stencil across the boundary
  std::vector<Rod> rods;
  for (int k = 0; k < 5; ++k) {
    double y = -1.8 + 0.9 * k;
    if (y < 0) y += ly;
    rods.push_back({4.0 + 0.6 * k, y, 0.0, 0.5, 4.0});
  }
  EngineParams p = box_params(lx, ly);
  p.shear_rate = 1e-3;
  p.mono = true;
  Engine e(p, make_rods(rods));
  const Measurement m0 = e.measure();
  ASSERT_EQ(m0.contacts, 4);
  ASSERT_EQ(m0.parallel_contacts, 4);  // the test starts in the midpoint branch
  e.compute_forces();
  ASSERT_TRUE(matches_reference(e, e.gamma(), 1e-12));
  for (double t : e.torques()) EXPECT_NE(t, 0.0);  // off-centre overlaps
  double min_rel = 1, max_rel = 0;
  std::vector<double> prev_rel(4, 0.0);
  int sign_changes = 0;
  std::int64_t parallel_evaluations = 0;
  for (std::int64_t k = 0; k < 400; ++k) {
    const ParticleState before = e.state();
    e.step();
    ASSERT_TRUE(state_finite(e.state())) << "step " << k;
    ASSERT_TRUE(inside_box(e.state(), p)) << "step " << k;
    ASSERT_TRUE(step_matches_reference(e.state(), before, p, k, 1e-12));
    e.compute_forces();
    ASSERT_TRUE(all_finite(e.forces_x()) && all_finite(e.forces_y()) && all_finite(e.torques()));
    ASSERT_TRUE(matches_reference(e, e.gamma(), 1e-12)) << "step " << k + 1;
    parallel_evaluations += e.measure().parallel_contacts;
    for (int i = 0; i + 1 < 5; ++i) {
      const double d = std::remainder(e.state().theta[i + 1] - e.state().theta[i], M_PI);
      min_rel = std::min(min_rel, std::fabs(d));
      max_rel = std::max(max_rel, std::fabs(d));
      sign_changes += d * prev_rel[i] < 0;
      prev_rel[i] = d;
    }
  }
  // The stack stayed a stack (all four contacts) and nearly parallel.
  EXPECT_EQ(e.measure().contacts, 4);
  EXPECT_LT(max_rel, 0.1);
  RecordProperty("relative_angle_min_max_sign_changes_parallel_evals",
                 sci(min_rel) + " " + sci(max_rel) + " " + std::to_string(sign_changes) + " " +
                     std::to_string(parallel_evaluations));
}

// ---------------------------------------------------------------------------
// 3. Crossing spines and coincident centres (r = 0).

namespace {

// Whether the pair (0, 1) of s is a contact with r = 0, evaluated the way the
// reference does (orientation from theta).
bool crossing(const ParticleState& s, const EngineParams& p, double gamma) {
  double dx = s.x[0] - s.x[1], dy = s.y[0] - s.y[1];
  LeesEdwardsBox::make(p.lx, p.ly, gamma).min_image<true>(dx, dy);
  PairContact c;
  bool hit;
  if (p.rods)
    hit = rod_contact<HarmonicLaw>(dx, dy, std::cos(s.theta[0]), std::sin(s.theta[0]), s.half_length[0],
                                   s.radius[0], std::cos(s.theta[1]), std::sin(s.theta[1]),
                                   s.half_length[1], s.radius[1], c);
  else
    hit = disk_contact<HarmonicLaw>(dx, dy, s.radius[0], s.radius[1], c);
  return hit && c.branch == kBranchCrossing;
}

// The Heun predictor S* = S + dt v(S) (reference forces, unsheared).
ParticleState predictor(const ParticleState& s, const EngineParams& p, double gamma) {
  const ReferenceResult f = reference_forces(s, p, gamma);
  ParticleState out = s;
  for (int i = 0; i < s.size(); ++i) {
    out.x[i] += p.dt * (f.fx[i] + p.shear_rate * s.y[i]);
    out.y[i] += p.dt * f.fy[i];
    if (p.rods)
      out.theta[i] += p.dt * (f.tau[i] * s.inv_inertia[i] -
                              p.shear_rate * 0.5 * (1 - p.dI_over_I * std::cos(2 * s.theta[i])));
  }
  return out;
}

double spine_distance(const ParticleState& s, const EngineParams& p) {
  double dx = s.x[0] - s.x[1], dy = s.y[0] - s.y[1];
  LeesEdwardsBox::make(p.lx, p.ly, 0.0).min_image<true>(dx, dy);
  const SpineClosest c = spine_closest(dx, dy, std::cos(s.theta[0]), std::sin(s.theta[0]),
                                       s.half_length[0], std::cos(s.theta[1]), std::sin(s.theta[1]),
                                       s.half_length[1]);
  return std::sqrt(c.r2);
}

}  // namespace

TEST(Stability, CrossingSpinesFiniteCountedAndSeparate) {
  // Rod 0 horizontal at (10, 10), A = 2, R = 0.5; rod 1 vertical through
  // (10.3, 10.2), A = 2.8, R = 0.7: the spines cross at s = 0.3, t = -0.2,
  // d = 1.2. n = sign(perp(u_0) . (c_0 - c_1)) perp(u_0) = -y.
  const ParticleState s = make_rods({{10, 10, 0, 0.5, 4}, {10.3, 10.2, M_PI / 2, 0.7, 4}});
  const double d = 1.2;
  EngineParams p = box_params(40, 40);
  {
    Engine e(p, s);
    e.compute_forces();
    EXPECT_NEAR(e.forces_x()[0], 0, 1e-15);
    EXPECT_NEAR(e.forces_y()[0], -1 / d, 1e-15);
    EXPECT_EQ(e.forces_x()[1], -e.forces_x()[0]);
    EXPECT_EQ(e.forces_y()[1], -e.forces_y()[0]);
    EXPECT_NEAR(e.torques()[0], 0.3 * (-1 / d), 1e-15);  // (0.3 x) x (-y / d)
    EXPECT_NEAR(e.torques()[1], 0, 1e-15);                // force along rod 1's spine
    // Outside the time loop nothing is counted.
    EXPECT_EQ(e.crossing_events(), 0);
    const Measurement m = e.measure();
    EXPECT_EQ(m.contacts, 1);
    EXPECT_EQ(e.crossing_events(), 0);
    // One Heun step evaluates the pair twice (S(t) and S*), both crossing.
    e.step();
    EXPECT_EQ(e.crossing_events(), 2);
    e.compute_forces();
    e.measure();  // folds the per-particle counters, counts nothing
    EXPECT_EQ(e.crossing_events(), 2);
    e.set_crossing_events(0);
    EXPECT_EQ(e.crossing_events(), 0);
  }
  {
    EngineParams pe = p;
    pe.method = Method::Euler;
    Engine e(pe, s);
    e.step();
    EXPECT_EQ(e.crossing_events(), 1);  // one evaluation per Euler step
  }
  // Step until the spines no longer cross, counting every stage evaluation
  // with r = 0 independently; then the pair keeps separating.
  Engine e(p, s);
  std::int64_t expected = 0;
  int crossing_steps = 0;
  double r_prev = 0;
  int uncrossed_at = -1;
  for (int k = 0; k < 600; ++k) {
    const ParticleState before = e.state();
    const bool c1 = crossing(before, p, 0.0);
    const bool c2 = crossing(predictor(before, p, 0.0), p, 0.0);
    expected += c1 + c2;
    crossing_steps += c1;
    e.step();
    ASSERT_TRUE(state_finite(e.state())) << "step " << k;
    ASSERT_EQ(e.crossing_events(), expected) << "step " << k;
    ASSERT_TRUE(step_matches_reference(e.state(), before, p, k, 1e-12));
    const double r = spine_distance(e.state(), p);
    if (uncrossed_at < 0 && !crossing(e.state(), p, 0.0)) uncrossed_at = k;
    if (uncrossed_at >= 0 && k > uncrossed_at) {
      EXPECT_GE(r, r_prev - 1e-12) << "the pair approaches again at step " << k;
    }
    r_prev = r;
  }
  EXPECT_GT(crossing_steps, 5);
  ASSERT_GE(uncrossed_at, 0) << "the spines still cross after 600 steps";
  EXPECT_GT(r_prev, 0.9 * d);  // nearly out of contact
  e.compute_forces();
  EXPECT_LT(std::hypot(e.forces_x()[0], e.forces_y()[0]), 0.1 / d);
  RecordProperty("crossing_steps_uncrossed_at_final_r",
                 std::to_string(crossing_steps) + " " + std::to_string(uncrossed_at) + " " + sci(r_prev));
}

// The crossing pair of the test above moved across the periodic y boundary:
// spatial sorting stores id 1 (bottom row of cells) before id 0 (top row), so
// the pair belongs to index 0, id 1, while its canonical lo is id 0. Each
// crossing evaluation still counts once, on every launcher: a per-pair tally
// that followed the owner instead of the pair would count 0 here.
TEST(Stability, CrossingCountedWhenStorageOrderIsNotIdOrder) {
  const ParticleState s = make_rods({{10, 39.9, 0, 0.5, 4}, {10.3, 0.1, M_PI / 2, 0.7, 4}});
  for (const int threads : {0, 1, 2}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    EngineParams p = box_params(40, 40);
    p.threads = threads;
    Engine e(p, s);
    e.step();
    ASSERT_EQ(e.storage_order(), (std::vector<int>{1, 0}));
    EXPECT_EQ(e.crossing_events(), 2);
    EXPECT_EQ(e.forces_y()[0], -e.forces_y()[1]);
    p.method = Method::Euler;
    Engine euler(p, s);
    euler.step();
    EXPECT_EQ(euler.crossing_events(), 1);
  }
}

TEST(Stability, CoincidentCentres) {
  // Centres coincide (d = c_0 - c_1 = 0): crossing, parallel, anti-parallel
  // rods and disks. |F| = 1/d, direction +perp(u_0) (disks: +x), no torque.
  struct Case {
    const char* name;
    double th0, th1, alpha;
    bool crossing_after_step;  // still r = 0 at S* and S(t + dt)
  };
  const Case cases[] = {{"crossing", 0.3, 0.8, 4.0, true},
                        {"parallel", 0.3, 0.3, 4.0, false},
                        {"anti-parallel", 0.3, 0.3 + M_PI, 4.0, false},
                        {"disks", 0.0, 0.0, 0.0, false}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const ParticleState s = make_rods({{10, 10, c.th0, 0.5, c.alpha}, {10, 10, c.th1, 0.7, c.alpha}});
    const EngineParams p = box_params(40, 40, c.alpha);
    const double d = 1.2;
    Engine e(p, s);
    e.compute_forces();
    const double nx = c.alpha > 0 ? -std::sin(c.th0) : 1.0, ny = c.alpha > 0 ? std::cos(c.th0) : 0.0;
    ASSERT_TRUE(all_finite(e.forces_x()) && all_finite(e.forces_y()) && all_finite(e.torques()));
    EXPECT_NEAR(e.forces_x()[0], nx / d, 1e-15);
    EXPECT_NEAR(e.forces_y()[0], ny / d, 1e-15);
    EXPECT_EQ(e.forces_x()[1], -e.forces_x()[0]);
    EXPECT_EQ(e.forces_y()[1], -e.forces_y()[0]);
    EXPECT_EQ(e.torques()[0], 0);
    EXPECT_EQ(e.torques()[1], 0);
    EXPECT_EQ(e.measure().contacts, 1);
    e.step();
    ASSERT_TRUE(state_finite(e.state()));
    EXPECT_EQ(e.crossing_events(), c.crossing_after_step ? 2 : 1);
    double sep_prev = 0;
    for (int k = 0; k < 20; ++k) {
      const double sep = std::hypot(e.state().x[0] - e.state().x[1], e.state().y[0] - e.state().y[1]);
      EXPECT_GT(sep, sep_prev) << "step " << k;
      sep_prev = sep;
      e.step();
      ASSERT_TRUE(state_finite(e.state()));
    }
    // Pushed apart along the chosen normal: particle 0 moved along +n.
    EXPECT_GT((e.state().x[0] - e.state().x[1]) * nx + (e.state().y[0] - e.state().y[1]) * ny, 0.1);
  }
}

// ---------------------------------------------------------------------------
// 4. alpha = 0 and alpha = 0.01.

namespace {

using LD = long double;

struct LDContact {
  LD fx, fy, tau_i, tau_j;
};

// Closest points of two segments by minimising the quadratic |d + s u_i -
// t u_j|^2 over the box in long double: the stationary point when inside,
// else the best of the four edges (each a clamped 1-D minimum). Needs
// non-parallel spines (1 - c^2 > 0).
LDContact ld_contact(LD dx, LD dy, LD uix, LD uiy, LD ai, LD ri, LD ujx, LD ujy, LD aj, LD rj) {
  const LD c = uix * ujx + uiy * ujy;
  const LD du = dx * uix + dy * uiy, dv = dx * ujx + dy * ujy;
  LD best = std::numeric_limits<LD>::infinity(), bs = 0, bt = 0;
  auto consider = [&](LD s, LD t) {
    const LD wx = dx + s * uix - t * ujx, wy = dy + s * uiy - t * ujy;
    const LD r2 = wx * wx + wy * wy;
    if (r2 < best) {
      best = r2;
      bs = s;
      bt = t;
    }
  };
  auto clampl = [](LD v, LD a) { return v < -a ? -a : (v > a ? a : v); };
  const LD det = 1 - c * c;
  const LD s0 = (c * dv - du) / det, t0 = dv + s0 * c;
  if (std::fabs(s0) <= ai && std::fabs(t0) <= aj) consider(s0, t0);
  for (LD s : {-ai, ai}) consider(s, clampl(dv + s * c, aj));
  for (LD t : {-aj, aj}) consider(clampl(t * c - du, ai), t);
  const LD wx = dx + bs * uix - bt * ujx, wy = dy + bs * uiy - bt * ujy;
  const LD r = std::sqrt(wx * wx + wy * wy), dsum = ri + rj;
  const LD fmag = (1 - r / dsum) / dsum;
  LDContact out;
  out.fx = fmag * wx / r;
  out.fy = fmag * wy / r;
  out.tau_i = bs * (uix * out.fy - uiy * out.fx);
  out.tau_j = -bt * (ujx * out.fy - ujy * out.fx);
  return out;
}

}  // namespace

TEST(Stability, SmallAsphericityShapeConstants) {
  const double alpha = 0.01;
  for (double R : {0.5, 0.7}) {
    const ShapeConstants c = shape_constants(R, alpha);
    const LD r = R, a = alpha * static_cast<LD>(R);
    const LD pi = 3.141592653589793238462643383279502884L;
    // S_xx - S_yy without cancellation, and S_xx + S_yy, in long double.
    const LD diff = 4 * a * a * a * r / 3 + pi * a * a * r * r + 4 * a * r * r * r / 3;
    const LD sum = 4 * a * a * a * r / 3 + pi * a * a * r * r + 4 * a * r * r * r + pi * r * r * r * r / 2;
    const double exact = static_cast<double>(diff / sum);
    EXPECT_NEAR(c.dI_over_I, exact, 1e-12 * exact) << "R " << R;
    // Leading order 8 alpha / 3 pi, first correction (3 pi / 4 - 8 / pi) alpha.
    const double series = 8 * alpha / (3 * M_PI) * (1 + (3 * M_PI / 4 - 8 / M_PI) * alpha);
    EXPECT_NEAR(c.dI_over_I, series, 2 * alpha * alpha * series);
    EXPECT_NEAR(c.half_length, alpha * R, 1e-18);
  }
  const SimulationSetup s = random_setup(64, 0.8, alpha);
  EXPECT_TRUE(s.params.rods);
  EXPECT_EQ(s.params.dI_over_I, shape_constants(0.5, alpha).dI_over_I);
  // alpha = 0: disks, no anisotropy at all.
  EXPECT_EQ(shape_constants(0.5, 0.0).dI_over_I, 0.0);
  EXPECT_EQ(shape_constants(0.5, 0.0).half_length, 0.0);
  const SimulationSetup d = random_setup(64, 0.8, 0.0);
  EXPECT_FALSE(d.params.rods);
  EXPECT_EQ(d.params.dI_over_I, 0.0);
}

TEST(Stability, SmallAsphericityContactsMatchLongDouble) {
  std::mt19937_64 rng(2024);
  const EngineParams p = box_params(40, 40, 0.01);
  double max_ferr = 0, max_terr = 0;
  int checked = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const double ri = 0.5, rj = trial % 2 ? 0.7 : 0.5, alpha = 0.01;
    const double dsum = ri + rj;
    const double th0 = (uniform01(rng) * 2 - 1) * M_PI, th1 = (uniform01(rng) * 2 - 1) * M_PI;
    const double phi = uniform01(rng) * 2 * M_PI, dist = (0.3 + 0.69 * uniform01(rng)) * dsum;
    const ParticleState s = make_rods(
        {{10, 10, th0, ri, alpha}, {10 + dist * std::cos(phi), 10 + dist * std::sin(phi), th1, rj, alpha}});
    const double u0x = std::cos(th0), u0y = std::sin(th0), u1x = std::cos(th1), u1y = std::sin(th1);
    if (std::fabs(u0x * u1y - u0y * u1x) < 1e-3) continue;  // argmin ill-posed near parallel
    const PairResult f = pair_forces(s, p);
    ASSERT_TRUE(finite(f));
    if (f.contacts == 0) continue;
    const LDContact ref = ld_contact(static_cast<LD>(s.x[0]) - s.x[1], static_cast<LD>(s.y[0]) - s.y[1],
                                     u0x, u0y, s.half_length[0], ri, u1x, u1y, s.half_length[1], rj);
    const double fref = static_cast<double>(std::sqrt(ref.fx * ref.fx + ref.fy * ref.fy));
    const double ferr = std::max(std::fabs(f.fx0 - static_cast<double>(ref.fx)),
                                 std::fabs(f.fy0 - static_cast<double>(ref.fy))) / fref;
    // Torques relative to their natural scale |F| A.
    const double tscale = fref * s.half_length[0];
    const double terr = std::max(std::fabs(f.tau0 - static_cast<double>(ref.tau_i)),
                                 std::fabs(f.tau1 - static_cast<double>(ref.tau_j))) / tscale;
    max_ferr = std::max(max_ferr, ferr);
    max_terr = std::max(max_terr, terr);
    ASSERT_LE(ferr, 1e-13) << "trial " << trial;
    ASSERT_LE(terr, 1e-12) << "trial " << trial << ": tau " << f.tau0 << " " << f.tau1 << " vs "
                           << static_cast<double>(ref.tau_i) << " " << static_cast<double>(ref.tau_j);
    EXPECT_EQ(f.fx1, -f.fx0);
    EXPECT_EQ(f.fy1, -f.fy0);
    ++checked;
  }
  EXPECT_GT(checked, 1000);
  RecordProperty("max_force_rel_err", sci(max_ferr));
  RecordProperty("max_torque_rel_err", sci(max_terr));
}

TEST(Stability, DisksHaveExactlyZeroTorque) {
  SimulationSetup setup = random_setup(256, 0.85, 0.0, true, 11);
  setup.params.shear_rate = 1e-2;
  ASSERT_FALSE(setup.params.rods);
  Engine e(setup.params, setup.state);
  const std::vector<double> theta0 = e.state().theta;
  e.steps(50);
  e.request_rebuild();  // the same list order as the fresh engine below
  e.compute_forces();
  EXPECT_GT(max_abs(e.forces_x()), 1e-3);
  for (double t : e.torques()) ASSERT_EQ(t, 0.0);
  EXPECT_EQ(e.state().theta, theta0);  // disks never rotate
  EXPECT_EQ(e.measure().mean_omega, 0.0);
  EXPECT_TRUE(matches_reference(e, e.gamma(), 1e-12));
  // The rod kernels at A = 0 reduce to the disk law: bitwise equal forces,
  // exactly zero torques.
  EngineParams rp = e.params();
  rp.rods = true;
  Engine r(rp, e.state(), e.step_count());
  r.compute_forces();
  EXPECT_EQ(r.forces_x(), e.forces_x());
  EXPECT_EQ(r.forces_y(), e.forces_y());
  for (double t : r.torques()) ASSERT_EQ(t, 0.0);
}

// ---------------------------------------------------------------------------
// 5. Dense packings far above jamming, sheared.

namespace {

struct DenseCase {
  bool bidisperse;
  int n;
};

class DenseShear : public ::testing::TestWithParam<DenseCase> {};

}  // namespace

TEST_P(DenseShear, BoundedEnergyPressureInsideBoxMatchesReference) {
  const DenseCase c = GetParam();
  SimulationSetup setup = random_setup(c.n, 0.95, 4.0, c.bidisperse, 3, 1);
  setup.params.shear_rate = 1e-2;
  const EngineParams& p = setup.params;
  Engine e(p, setup.state);
  const double area = p.lx * p.ly;
  const double e_initial = e.measure().energy;
  const double strain_total = 3.0;
  const std::int64_t total = std::llround(strain_total / (p.shear_rate * p.dt));
  const std::int64_t every = std::llround(0.05 / (p.shear_rate * p.dt));
  // About ten check times, drawn once from a fixed seed.
  std::mt19937_64 rng(99);
  std::vector<std::int64_t> checks;
  for (int k = 0; k < 10; ++k) checks.push_back(static_cast<std::int64_t>(uniform01(rng) * total));
  std::sort(checks.begin(), checks.end());
  std::size_t next_check = 0;
  // Reference window: strain [0.5, 1) after the initial relaxation.
  double e_win = 0, p_win = 0, e_max = 0, p_max = 0, p_min = 1e300;
  int n_win = 0;
  for (std::int64_t k = 1; k <= total; ++k) {
    e.step();
    ASSERT_TRUE(inside_box(e.state(), p)) << "step " << k;
    while (next_check < checks.size() && checks[next_check] <= k) {
      ++next_check;
      e.compute_forces();
      ASSERT_TRUE(state_finite(e.state())) << "step " << k;
      ASSERT_TRUE(matches_reference(e, e.gamma(), 1e-12)) << "step " << k << " gamma " << e.gamma();
    }
    if (k % every) continue;
    const Measurement m = e.measure();
    const double pressure = (m.wxx + m.wyy) / (2 * area);
    ASSERT_TRUE(std::isfinite(m.energy) && std::isfinite(pressure)) << "step " << k;
    const double strain = e.strain();
    if (strain >= 0.5 && strain < 1.0) {
      e_win += m.energy;
      p_win += pressure;
      ++n_win;
    } else if (strain >= 1.0) {
      e_max = std::max(e_max, m.energy);
      p_max = std::max(p_max, pressure);
      p_min = std::min(p_min, pressure);
    }
  }
  // u and theta advance together; their rounding drift stays negligible.
  EXPECT_LT(orientation_drift(e.state()), 1e-12);
  ASSERT_GT(n_win, 0);
  e_win /= n_win;
  p_win /= n_win;
  EXPECT_LT(e_win, e_initial);  // the random start relaxed
  EXPECT_GT(e_win, 0);          // and stays jammed
  EXPECT_LE(e_max, 3 * e_win) << "energy grows under shear";
  EXPECT_LE(p_max, 3 * p_win) << "pressure grows under shear";
  EXPECT_GT(p_min, 0);
  EXPECT_EQ(next_check, checks.size());
  RecordProperty("energy_initial_window_max",
                 sci(e_initial) + " " + sci(e_win) + " " + sci(e_max) + " p " + sci(p_win) + " " + sci(p_max));
}

INSTANTIATE_TEST_SUITE_P(Packing095, DenseShear,
                         ::testing::Values(DenseCase{true, 256}, DenseCase{false, 256}),
                         [](const ::testing::TestParamInfo<DenseCase>& i) {
                           return std::string(i.param.bidisperse ? "bidisperse" : "monodisperse") +
                                  "_n" + std::to_string(i.param.n);
                         });

// Mixed precision through the time loop: alpha = 4 at packing 0.905 (the
// densest case of the paper's Sec. III), from one relaxed sheared state, a
// double and a mixed run side by side over a strain of 0.5 at rate 1e-2
// (2500 Heun steps). The two start within float's rounding of the forces
// (~1e-7 k_e) and stay there while the dynamics is smooth (a double run
// perturbed by 1e-7 does not grow either); at alpha = 4 the torque jumps when
// a contacting pair passes through parallel (docs/accuracy.md), and where
// float cannot resolve which endpoint is closer (|angle| below ~1e-7) it
// moves that jump by a step now and then: positions differ by up to 1e-3
// after 2500 steps (measured). With the float parallel band of 4.8e-7 rad
// tried first (kernels/geometry.hpp) it was 4e-3, and 2e-3 of the pressure
// within 250 steps. Asserted: the mixed run stays finite and in the box; its
// pressure after 25 steps within 1e-5 of the double one's (measured 6e-8),
// within 1e-4 over the first 250 steps (measured 1.4e-7), and the mean over
// the run within 1e-2 (measured 8e-5).
TEST(Stability, MixedPrecisionDenseRunMatchesDoublePressure) {
  SimulationSetup setup = random_setup(256, 0.905, 4.0, true, 29, 1);
  setup.params.shear_rate = 1e-2;
  {
    Engine relax(setup.params, setup.state);
    relax.steps(5000);  // strain 1: past the random start's deep overlaps
    setup.state = relax.state();
    setup.params.gamma0 = relax.gamma();
  }
  EngineParams pm = setup.params;
  pm.precision = Precision::Mixed;
  Engine ed(setup.params, setup.state), em(pm, setup.state);
  const double area = setup.params.lx * setup.params.ly;
  const auto pressure = [area](Engine& e) {
    const Measurement m = e.measure();
    return (m.wxx + m.wyy) / (2 * area);
  };
  double sum_d = 0, sum_m = 0, early = 0, first = -1;
  int samples = 0;
  for (int k = 1; k <= 2500; ++k) {
    ed.step();
    em.step();
    if (k % 25) continue;
    ASSERT_TRUE(state_finite(em.state())) << "step " << k;
    ASSERT_TRUE(inside_box(em.state(), pm)) << "step " << k;
    const double p_d = pressure(ed), p_m = pressure(em);
    ASSERT_TRUE(std::isfinite(p_m)) << "step " << k;
    if (first < 0) first = std::fabs(p_m - p_d) / p_d;
    if (k <= 250) early = std::max(early, std::fabs(p_m - p_d) / p_d);
    sum_d += p_d;
    sum_m += p_m;
    ++samples;
  }
  const double mean_d = sum_d / samples, mean_m = sum_m / samples;
  const double rel = (mean_m - mean_d) / mean_d;
  std::printf("pressure double %.6g mixed %.6g (relative %+.2e); after 25 steps %.2e, first 250 "
              "steps max %.2e; positions differ by up to %.2e\n",
              mean_d, mean_m, rel, first, early, max_abs_diff(em.state().x, ed.state().x));
  RecordProperty("mixed_pressure_relative", std::to_string(rel));
  EXPECT_GT(mean_d, 0);
  EXPECT_LT(first, 1e-5);
  EXPECT_LT(early, 1e-4);
  EXPECT_LT(std::fabs(rel), 1e-2);
}

// A rod turned by a couple (no net force, so its centre stays put) sweeps its
// tip into a rod that was outside the list range: the rebuild test must see
// the tip motion A |du|, not only centre displacements. The turning rod's
// inverse inertia is raised fivefold so that its tip outruns the pushers
// (whose displacement alone would trigger a rebuild in time).
TEST(Stability, RotatingTipFindsNewContact) {
  // A horizontal at (20, 20); B pushes its right end down, D its left end up
  // (torque -1.08, net force 0); C lies parallel above A's left end at spine
  // distance 1.32 > R + R + skin = 1.3, reached once A has turned ~0.16 rad.
  ParticleState s = make_rods({{20, 20, 0, 0.5, 4},
                               {21.8, 22.7, M_PI / 2, 0.5, 4},
                               {18.2, 17.3, M_PI / 2, 0.5, 4},
                               {16.5, 21.32, 0, 0.5, 4}});
  s.inv_inertia[0] *= 5;
  const EngineParams p = box_params(40, 40);
  Engine e(p, s);
  e.prepare();
  const std::vector<int> nb = e.neighbors(0);
  ASSERT_EQ(std::count(nb.begin(), nb.end(), 3), 0) << "C must start outside A's list";
  int first_ac = -1;
  for (int k = 1; k <= 200 && first_ac < 0; ++k) {
    e.step();
    e.compute_forces();
    ASSERT_TRUE(matches_reference(e, e.gamma(), 1e-12)) << "step " << k;
    const ReferenceResult r = reference_forces(e.state(), p, e.gamma());
    if (r.fx[3] != 0 || r.fy[3] != 0) first_ac = k;
  }
  ASSERT_GT(first_ac, 0) << "A's tip never reached C";
  // The centres moved less than the skin while A's tip swept more than it.
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::hypot(e.state().x[i] - s.x[i], e.state().y[i] - s.y[i]), 0.5 * p.skin) << i;
  }
  RecordProperty("first_contact_step_and_angle",
                 std::to_string(first_ac) + " " + sci(e.state().theta[0]));
}

// ---------------------------------------------------------------------------
// 6. Large initial overlaps relax at the default dt.
TEST(Stability, RandomStartAtHighPackingRelaxes) {
  for (bool bidisperse : {true, false}) {
    SCOPED_TRACE(bidisperse ? "bidisperse" : "monodisperse");
    SimulationSetup setup = random_setup(256, 0.95, 4.0, bidisperse, 17, 1);
    setup.params.shear_rate = 0;  // pure relaxation
    ASSERT_EQ(setup.params.dt, 0.02);
    Engine e(setup.params, setup.state);
    const double e0 = e.measure().energy;
    ASSERT_GT(e0, 0);
    double e_prev = e0;
    for (int k = 1; k <= 2000; ++k) {
      e.step();
      ASSERT_TRUE(state_finite(e.state())) << "step " << k;
      // Early on the tips sweep fastest (large torques): no contact is missed.
      if (k <= 50 || k % 100 == 0) {
        e.compute_forces();
        ASSERT_TRUE(matches_reference(e, e.gamma(), 1e-12)) << "step " << k;
      }
      if (k % 100) continue;
      ASSERT_TRUE(inside_box(e.state(), setup.params));
      const double en = e.measure().energy;
      ASSERT_TRUE(std::isfinite(en));
      EXPECT_LE(en, e_prev * (1 + 1e-9)) << "energy rose before step " << k;  // gradient flow
      e_prev = en;
    }
    EXPECT_LT(e_prev, 0.5 * e0);
    RecordProperty(bidisperse ? "energy_bi" : "energy_mono", sci(e0) + " -> " + sci(e_prev));
    e.compute_forces();
    EXPECT_TRUE(all_finite(e.forces_x()) && all_finite(e.forces_y()) && all_finite(e.torques()));
    EXPECT_TRUE(matches_reference(e, e.gamma(), 1e-12));
  }
}

// ---------------------------------------------------------------------------
// 7. A contact across the sheared boundary through the strain wrap.
TEST(Stability, ContactAcrossBoundaryThroughStrainWrap) {
  // Square box: the wrap point is gamma = Lx / 2Ly = 0.5. Powers of two make
  // the strain exact: gamma(k) = 0.5 - 4 / 4096 + k / 4096, so gamma(4) = 0.5
  // exactly and step 5 resets it to -0.5 + 1 / 4096.
  const double lx = 16, ly = 16;
  EngineParams p = box_params(lx, ly);
  p.shear_rate = 0x1p-6;
  p.dt = 0x1p-6;
  p.gamma0 = 0.5 - 4 * 0x1p-12;
  struct Case {
    const char* name;
    ParticleState s;
    bool crosses;  // rod 0 is pushed through y = 0 within the run
  };
  const Case cases[] = {
      // Rod 1 near the top: its image at y - Ly sits at x - gamma Ly, next to rod 0.
      {"straddling", make_rods({{6.0, 0.3, 0.1, 0.5, 4}, {14.4, 15.6, 0.4, 0.7, 4}}), false},
      // Rod 1 stacked on rod 0, which sits just above y = 0 and is pushed through it.
      {"pushed across", make_rods({{8.0, 0.004, 0.0, 0.5, 4}, {8.3, 0.8, 0.05, 0.5, 4}}), true}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    Engine e(p, c.s);
    if (!c.crosses) {
      ASSERT_GT(std::fabs(c.s.y[0] - c.s.y[1]), 0.5 * ly);  // straddles the boundary
    }
    std::vector<double> fx, fy, tau0, en;
    for (std::int64_t k = 0; k <= 10; ++k) {
      ASSERT_EQ(e.step_count(), k);
      EXPECT_EQ(e.strain(), static_cast<double>(k) * p.shear_rate * p.dt);
      const double unwrapped = p.gamma0 + e.strain();
      EXPECT_EQ(e.gamma(), k <= 4 ? unwrapped : unwrapped - lx / ly) << "step " << k;
      EXPECT_GT(e.gamma(), -0.5 * lx / ly);
      EXPECT_LE(e.gamma(), 0.5 * lx / ly);
      ASSERT_TRUE(inside_box(e.state(), p)) << "step " << k;
      e.compute_forces();
      // Equal to the reference at the wrapped and at the unwrapped strain.
      ASSERT_TRUE(matches_reference(e, e.gamma(), 1e-12)) << "step " << k;
      ASSERT_TRUE(matches_reference(e, unwrapped, 1e-12)) << "step " << k;
      const Measurement m = e.measure();
      ASSERT_EQ(m.contacts, 1) << "step " << k;
      fx.push_back(e.forces_x()[0]);
      fy.push_back(e.forces_y()[0]);
      tau0.push_back(e.torques()[0]);
      en.push_back(m.energy);
      const ParticleState before = e.state();
      e.step();
      ASSERT_TRUE(step_matches_reference(e.state(), before, p, k, 1e-12));
    }
    if (c.crosses) {
      EXPECT_GT(e.state().y[0], 0.5 * ly) << "rod 0 never crossed y = 0";
    }
    EXPECT_EQ(e.gamma_at(4), 0.5);
    EXPECT_EQ(e.gamma_at(5), -0.5 + 0x1p-12);
    // Continuity: the change across the reset (4 -> 5) is like its neighbours'.
    auto change = [&](const std::vector<double>& v, int k) { return std::fabs(v[k + 1] - v[k]); };
    for (const std::vector<double>* v : {&fx, &fy, &tau0, &en}) {
      const double neighbours = std::max(change(*v, 3), change(*v, 5));
      EXPECT_LE(change(*v, 4), 2 * neighbours + 1e-14);
    }
    EXPECT_GT(std::hypot(fx[4], fy[4]), 1e-3);
  }
}

TEST(Stability, StrainCoordinateStaysInRangeOverManyWraps) {
  // Boundary convention: gamma0 = -Lx/2Ly maps to +Lx/2Ly.
  for (double g0 : {-0.75, 0.75}) {
    EngineParams p = box_params(18, 12);
    p.gamma0 = g0;
    Engine e(p, make_rods({{5, 5, 0, 0.5, 4}, {5, 5.8, 0, 0.5, 4}}));
    EXPECT_EQ(e.gamma(), 0.75) << "gamma0 " << g0;
  }
  EngineParams p = box_params(18, 12);
  p.shear_rate = 0.37;
  p.gamma0 = 0.1;
  const double h = 0.5 * p.lx / p.ly;
  Engine e(p, make_rods({{5, 5, 0, 0.5, 4}, {5.4, 5.8, 0.2, 0.5, 4}, {9, 11.7, -0.5, 0.5, 4}}));
  int wraps = 0;
  double g_prev = e.gamma();
  for (std::int64_t k = 1; k <= 5000; ++k) {
    e.step();
    ASSERT_EQ(e.strain(), static_cast<double>(k) * p.shear_rate * p.dt);
    const double g = e.gamma();
    ASSERT_GT(g, -h) << "step " << k;
    ASSERT_LE(g, h) << "step " << k;
    ASSERT_NEAR(g, reference_gamma(p, k), 1e-12) << "step " << k;
    const double periods = (p.gamma0 + e.strain() - g) / (p.lx / p.ly);
    ASSERT_NEAR(periods, std::round(periods), 1e-12);
    wraps += g < g_prev;
    g_prev = g;
    ASSERT_TRUE(inside_box(e.state(), p)) << "step " << k;
  }
  EXPECT_GE(wraps, 20);
  e.compute_forces();
  EXPECT_TRUE(matches_reference(e, e.gamma(), 1e-12));
}

// ---------------------------------------------------------------------------
// Orientation bookkeeping and the reference's own wrapping.

TEST(Stability, OrientationVectorAndAngleStayTogether) {
  // u and theta advance by the same increments; the engine resets u from
  // theta every 1024 steps (host/engine/stepping.cpp kResyncEvery), so their drift
  // stays at the level of a few dozen roundings and is gone after a reset.
  SimulationSetup setup = random_setup(256, 0.95, 4.0, true, 3, 1);
  setup.params.shear_rate = 1e-2;
  Engine e(setup.params, setup.state);
  double worst = 0;
  for (std::int64_t k = 1; k <= 5000; ++k) {
    e.step();
    const double drift = orientation_drift(e.state());
    worst = std::max(worst, drift);
    if ((k - 1) % 1024 == 0) {
      ASSERT_LE(drift, 1e-15) << "step " << k << " right after a reset";
    }
  }
  EXPECT_LE(worst, 5e-14);
  EXPECT_GT(worst, 0);  // the test can see a drift at all
}

TEST(Stability, ReferenceStepWrapsIntoTheBox) {
  // -ulp(Ly)/2 < y < 0 rounds to y + Ly == Ly; both paths must map it to y = 0.
  // Disk 0 at y = 0 is pushed down by 4e-16 in one Euler step (F = 2e-14).
  ParticleState s = make_rods({{5, 0, 0, 0.5, 0}, {5, 1 - 2e-14, 0, 0.5, 0}});
  EngineParams p = box_params(16, 16, 0.0);
  p.method = Method::Euler;
  p.shear_rate = 1e-3;
  const ParticleState ref = reference_step(s, p, 0);
  EXPECT_TRUE(inside_box(ref, p));
  Engine e(p, s);
  e.step();
  EXPECT_TRUE(inside_box(e.state(), p));
}

// ---------------------------------------------------------------------------
// 8. Extreme shear rates and very long runs. The engine's strain is
// step * rate * dt from the integer step (never a sum), so an engine started
// at step 10^9 - 500 is in the state a run would have after 10^9 steps:
// simulating those steps adds nothing to the bookkeeping being tested.
TEST(Stability, ExtremeShearRatesBookkeepingAt1e9Steps) {
  const std::int64_t k0 = 1000000000 - 500;
  for (double rate : {1e-7, 1e-2}) {
    SCOPED_TRACE("shear rate " + sci(rate));
    SimulationSetup setup = random_setup(128, 0.9, 4.0, true, 5, 0);
    setup.params.shear_rate = rate;
    const EngineParams& p = setup.params;
    const double h = 0.5 * p.lx / p.ly;
    Engine e(p, setup.state, k0);
    const ParticleState start = e.state();
    for (std::int64_t k = k0; k <= k0 + 1000; ++k) {
      ASSERT_EQ(e.step_count(), k);
      // The strain is the product of the step count, the rate and dt, to
      // rounding (long double reference: at most 2 ulp of the double).
      const double strain = e.strain();
      ASSERT_EQ(strain, static_cast<double>(k) * rate * p.dt);
      const long double exact = static_cast<long double>(k) * rate * p.dt;
      ASSERT_LE(std::fabs(static_cast<long double>(strain) - exact),
                2 * std::numeric_limits<double>::epsilon() * exact);
      ASSERT_EQ(e.time(), static_cast<double>(k) * p.dt);
      // gamma in range and equal to wrap(gamma0 + strain) to the rounding of
      // a strain of up to 2e5 (ulp 3e-11).
      const double g = e.gamma();
      ASSERT_GT(g, -h);
      ASSERT_LE(g, h);
      const long double unwrapped = p.gamma0 + exact;
      const long double periods = (unwrapped - g) / (2 * h);
      ASSERT_NEAR(static_cast<double>(periods - std::round(periods)), 0.0, 1e-9);
      if (k % 250 == 0) {
        ASSERT_TRUE(inside_box(e.state(), p)) << "step " << k;
        ASSERT_TRUE(state_finite(e.state()));
      }
      if (k < k0 + 1000) e.step();
    }
    // No particle count or size drift; theta and x stay wrapped.
    ASSERT_EQ(e.state().size(), start.size());
    EXPECT_EQ(e.state().radius, start.radius);
    EXPECT_EQ(e.state().half_length, start.half_length);
    EXPECT_EQ(e.state().inv_inertia, start.inv_inertia);
    EXPECT_EQ(e.state().type_id, start.type_id);
    EXPECT_TRUE(inside_box(e.state(), p));
    e.compute_forces();
    EXPECT_TRUE(matches_reference(e, e.gamma(), 1e-12));
    // At exactly 10^9 steps: one rounding of a strain of up to 2e5 (ulp
    // 2.9e-11); reference_gamma's repeated subtraction would add one per wrap.
    const long double x = p.gamma0 + 1e9L * rate * p.dt;
    const long double g9 = x - 2 * h * std::ceil((x - h) / (2 * h));
    EXPECT_NEAR(e.gamma_at(1000000000), static_cast<double>(g9), 3e-11);
  }
}

TEST(Stability, ExtremeShearRatesLongRunStaysWrappedWithoutDrift) {
  // 20000 steps from step 0 at each extreme rate (strain 4 at 1e-2: four
  // wraps of the square box); everything wrapped, sizes untouched.
  for (double rate : {1e-7, 1e-2}) {
    SCOPED_TRACE("shear rate " + sci(rate));
    SimulationSetup setup = random_setup(128, 0.85, 4.0, true, 8, 0);
    setup.params.shear_rate = rate;
    Engine e(setup.params, setup.state);
    const ParticleState start = e.state();
    int wraps = 0;
    double g_prev = e.gamma();
    for (int chunk = 0; chunk < 40; ++chunk) {
      e.steps(500);
      ASSERT_TRUE(inside_box(e.state(), setup.params)) << "step " << e.step_count();
      ASSERT_TRUE(state_finite(e.state()));
      ASSERT_EQ(e.strain(), static_cast<double>(e.step_count()) * rate * setup.params.dt);
      wraps += e.gamma() < g_prev;
      g_prev = e.gamma();
    }
    if (rate == 1e-2) {
      EXPECT_GE(wraps, 3);
    }
    EXPECT_EQ(e.state().radius, start.radius);
    EXPECT_EQ(e.state().half_length, start.half_length);
    EXPECT_EQ(e.state().type_id, start.type_id);
    EXPECT_LE(orientation_drift(e.state()), 5e-14);
  }
}

// ---------------------------------------------------------------------------
// 9. A non-finite state stops the run: exit code 3, a message naming
// integrator.dt, and the checkpoint on disk is the last good one.
// dt = 1e300 overflows the first step (bounded contact forces keep any
// merely too large dt finite: UnstableFiniteDtIsDetected below covers those).
TEST(Stability, NonFiniteStateStopsRunWithLastCheckpointIntact) {
  const std::filesystem::path d = fresh_dir("nan_stop");
  const Result r = run_cli(
      "run --out out --quiet --threads 1 --set system.n=64 --set system.packing_fraction=0.85 "
      "--set integrator.dt=1e300 --set physics.shear_rate=1e-3 --set run.strain=0.1 "
      "--set run.discard_strain=0 --set output.timeseries_every_strain=0.01 "
      "--set output.trajectory_every_strain=0",
      d);
  ASSERT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("integrator.dt = 1e+300"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("checkpoint is intact"), std::string::npos) << r.output;
  const Checkpoint cp = read_checkpoint((d / "out" / "checkpoint.bin").string());
  EXPECT_EQ(cp.step, 0);
  for (std::size_t i = 0; i < cp.x.size(); ++i)
    ASSERT_TRUE(std::isfinite(cp.x[i]) && std::isfinite(cp.y[i]) && std::isfinite(cp.theta[i]));
  const nlohmann::json run = read_json(d / "out" / "run.json");
  EXPECT_EQ(run["exit_code"], 3);
  EXPECT_EQ(run["status"], "numerical failure");
}

// ---------------------------------------------------------------------------
// 10. A finite but unstable dt.

// A dt beyond the stability limit never overflows (the contact forces are
// bounded), so the run loop probes lambda_max of the linearised dynamics
// (host/app/run.cpp, stiffest_rate) and stops with exit code 3 naming dt. Here
// lambda_max ~ 5.5 at packing 0.85 (limit dt ~ 0.35): dt = 1 must stop, and
// dt = 0.2, stable and well inside the limit, must run to the end.
TEST(Stability, UnstableFiniteDtIsDetected) {
  const std::string common =
      "--quiet --threads 1 --set system.n=128 --set system.packing_fraction=0.85 "
      "--set physics.shear_rate=2e-3 --set run.strain=0.4 --set run.discard_strain=0.1 "
      "--set output.timeseries_every_strain=0.02 --set output.trajectory_every_strain=0 ";
  const std::filesystem::path d = fresh_dir("unstable_dt");
  const Result bad = run_cli("run --out bad " + common + "--set integrator.dt=1.0", d);
  ASSERT_EQ(bad.code, 3) << bad.output;
  EXPECT_NE(bad.output.find("integrator.dt = 1 is beyond the stability limit"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("dt * lambda_max = "), std::string::npos) << bad.output;
  EXPECT_EQ(read_json(d / "bad" / "run.json")["status"], "numerical failure");
  EXPECT_NO_THROW(read_checkpoint((d / "bad" / "checkpoint.bin").string()));
  const Result good = run_cli("run --out good " + common + "--set integrator.dt=0.2", d);
  EXPECT_EQ(good.code, 0) << good.output;
  // Euler has the same limit.
  const Result euler = run_cli("run --out euler " + common + "--set integrator.dt=1.0 --set integrator.method=\"euler\"", d);
  EXPECT_EQ(euler.code, 3) << euler.output;
}
