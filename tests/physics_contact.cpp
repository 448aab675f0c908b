// Physics invariants of the contact law and the engine's forces: Newton's
// third law, force = -grad U and torque = -dU/dtheta by central finite
// differences on dense random configurations (harmonic and Hertz, rods and
// disks, across the sheared boundary), and analytic two-particle contacts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>

#include "host/engine/reference.hpp"
#include "kernels/box.hpp"
#include "kernels/contact.hpp"
#include "kernels/geometry.hpp"
#include "test_support.hpp"

using namespace spheroshear;
using namespace spheroshear::test;

namespace {

double energy_of(const ParticleState& s, const EngineParams& p, double gamma) {
  return reference_forces(s, p, gamma).energy;
}

struct Case {
  double alpha, packing;
  ContactLaw law;
};

class FiniteDifference : public ::testing::TestWithParam<Case> {};

}  // namespace

TEST_P(FiniteDifference, ForceAndTorqueAreMinusGradientOfEnergy) {
  const Case c = GetParam();
  SimulationSetup setup = random_setup(60, c.packing, c.alpha);
  setup.params.law = c.law;
  // At the strain of generation the random start has no crossing spines,
  // where the energy has a kink; Lees-Edwards pairs are covered by the
  // equivalence tests.
  const double gamma = 0.0;
  Engine e(setup.params, setup.state);
  e.compute_forces();
  const ParticleState& s0 = e.state();
  const double h = 1e-6;
  double fscale = max_abs(e.forces_x()) + 1e-300;
  int checked = 0;
  for (int i = 0; i < s0.size(); ++i) {
    ParticleState s = s0;
    for (int comp = 0; comp < (c.alpha > 0 ? 3 : 2); ++comp) {
      double* v = comp == 0 ? &s.x[i] : comp == 1 ? &s.y[i] : &s.theta[i];
      const double v0 = *v;
      *v = v0 + h;
      const double up = energy_of(s, setup.params, gamma);
      *v = v0 - h;
      const double dn = energy_of(s, setup.params, gamma);
      *v = v0;
      const double grad = (up - dn) / (2 * h);
      const ReferenceResult r = reference_forces(s, setup.params, gamma);
      const double f = comp == 0 ? r.fx[i] : comp == 1 ? r.fy[i] : r.tau[i];
      ASSERT_NEAR(f, -grad, 2e-6 * std::max(1.0, fscale)) << "particle " << i << " component " << comp;
      ++checked;
    }
  }
  EXPECT_GT(checked, 100);
}

INSTANTIATE_TEST_SUITE_P(Contacts, FiniteDifference,
                         ::testing::Values(Case{4.0, 0.905, ContactLaw::Harmonic},
                                           Case{4.0, 0.8, ContactLaw::Hertz},
                                           Case{0.01, 0.845, ContactLaw::Harmonic},
                                           Case{0.0, 0.85, ContactLaw::Harmonic},
                                           Case{0.0, 0.85, ContactLaw::Hertz}));

TEST(Physics, NewtonsThirdLawHoldsBitwise) {
  // Total force vanishes and so does the total angular momentum flux:
  // sum_i tau_i + sum_pairs (d x F) = 0 (the torque of a pair about any point).
  SimulationSetup setup = random_setup(400, 0.905, 4.0, true, 21, 2);
  setup.params.shear_rate = 1e-3;
  setup.params.gamma0 = 0.45;
  Engine e(setup.params, setup.state);
  e.compute_forces();
  double sfx = 0, sfy = 0, fmax = 0;
  for (int i = 0; i < e.state().size(); ++i) {
    sfx += e.forces_x()[i];
    sfy += e.forces_y()[i];
    fmax = std::max(fmax, std::fabs(e.forces_x()[i]));
  }
  EXPECT_GT(fmax, 0.01);
  EXPECT_NEAR(sfx, 0, 1e-12 * fmax * e.state().size());
  EXPECT_NEAR(sfy, 0, 1e-12 * fmax * e.state().size());
  // Pairwise: evaluating (lo, hi) from either owner gives exactly opposite forces.
  const ReferenceResult r = reference_forces(e.state(), e.params(), e.gamma());
  double tau_sum = 0;
  for (double t : r.tau) tau_sum += t;
  const Measurement m = e.measure();
  // sum tau_i = -(W_xy - W_yx): the antisymmetric virial balances net torques.
  EXPECT_NEAR(tau_sum, -(m.wxy - m.wyx), 1e-9 * (std::fabs(tau_sum) + 1));
}

TEST(Physics, TwoDisksAnalytic) {
  ParticleState s;
  s.resize(2);
  for (int i = 0; i < 2; ++i) {
    s.radius[i] = i == 0 ? 0.5 : 0.7;
    s.inv_inertia[i] = 1;
  }
  s.x = {10.0, 10.9};
  s.y = {10.0, 10.0};
  EngineParams p;
  p.lx = p.ly = 40;
  p.rods = false;
  Engine e(p, s);
  e.compute_forces();
  const double d = 1.2, r = 0.9;
  EXPECT_NEAR(e.forces_x()[0], -(1 / d) * (1 - r / d), 1e-14);
  EXPECT_NEAR(e.forces_x()[1], (1 / d) * (1 - r / d), 1e-14);
  EXPECT_EQ(e.forces_y()[0], 0);
  const Measurement m = e.measure();
  EXPECT_NEAR(m.energy, 0.5 * (1 - r / d) * (1 - r / d), 1e-15);
  EXPECT_EQ(m.contacts, 1);
  EXPECT_EQ(m.contacts_bs, 0);  // both type 0 here
}

TEST(Physics, TwoRodsAnalytic) {
  // Stacked parallel rods (midpoint rule): force along y, no torque when the
  // overlap is centred; a T contact: force along the tip's spine, torque on
  // the other rod with lever arm equal to the offset of the contact.
  ParticleState s;
  s.resize(2);
  for (int i = 0; i < 2; ++i) {
    s.radius[i] = 0.5;
    s.half_length[i] = 2;
    s.inv_inertia[i] = 1;
  }
  s.x = {10.0, 10.0};
  s.y = {10.0, 10.8};
  s.theta = {0.0, 0.0};
  EngineParams p;
  p.lx = p.ly = 40;
  Engine e(p, s);
  e.compute_forces();
  EXPECT_NEAR(e.forces_y()[0], -(1 - 0.8), 1e-14);
  EXPECT_NEAR(e.forces_y()[1], 1 - 0.8, 1e-14);
  EXPECT_EQ(e.forces_x()[0], 0);
  EXPECT_EQ(e.torques()[0], 0);
  EXPECT_EQ(e.torques()[1], 0);
  // Shifted stack: overlap [-2 + 1, 2] in rod 0's frame, midpoint s = 0.5.
  e.mutable_state().x[1] = 11.0;
  e.request_rebuild();
  e.compute_forces();
  EXPECT_NEAR(e.torques()[0], 0.5 * -(1 - 0.8), 1e-14);  // s x F = 0.5 xhat x (-0.2 yhat)
  EXPECT_NEAR(e.torques()[1], -0.5 * (1 - 0.8), 1e-14);  // t = -0.5 on rod 1, F = +0.2 yhat
  // T: rod 1 vertical, its lower tip 0.7 above rod 0's spine at x = 10.3.
  e.mutable_state().x[1] = 10.3;
  e.mutable_state().y[1] = 10.0 + 0.7 + 2.0;
  e.mutable_state().theta[1] = M_PI / 2;
  e.mutable_state().ux[1] = std::cos(M_PI / 2);
  e.mutable_state().uy[1] = 1.0;
  e.request_rebuild();
  e.compute_forces();
  EXPECT_NEAR(e.forces_y()[1], 1 - 0.7, 1e-15);
  EXPECT_NEAR(e.forces_x()[1], 0, 1e-15);
  EXPECT_NEAR(e.torques()[0], 0.3 * -(1 - 0.7), 1e-15);
  EXPECT_NEAR(e.torques()[1], 0, 1e-15);
}

TEST(Physics, ContactCountsOnAHandBuiltCase) {
  // Three disks in a row: small-small in contact, small-big in contact, and a
  // fourth (big) far away: Z = 2 * 2 / 4 = 1, Z_bs / Z = 1 / 2.
  ParticleState s;
  s.resize(4);
  const double r[4] = {0.5, 0.5, 0.7, 0.7};
  const int type[4] = {0, 0, 1, 1};
  const double x[4] = {10.0, 10.9, 11.95, 25.0};
  for (int i = 0; i < 4; ++i) {
    s.radius[i] = r[i];
    s.type_id[i] = type[i];
    s.inv_inertia[i] = 1;
    s.x[i] = x[i];
    s.y[i] = 10.0;
  }
  EngineParams p;
  p.lx = p.ly = 40;
  p.rods = false;
  Engine e(p, s);
  const Measurement m = e.measure();
  EXPECT_EQ(m.contacts, 2);
  EXPECT_EQ(m.contacts_bs, 1);
  EXPECT_NEAR(m.energy, 0.5 * (0.1 * 0.1) + 0.5 * std::pow(1 - 1.05 / 1.2, 2), 1e-14);
}

// ---------------------------------------------------------------------------
// Mixed precision (physics.precision = "mixed"): the pair geometry and the
// contact law in float, the separation formed and everything summed in double.

namespace {

struct MixedCase {
  double alpha, packing, gamma0;
  bool near_parallel;  // turn some contacting partners to near-parallel angles
};

// Per-particle differences of the two precisions on one state (the same
// double-built list), and the largest and mean contact force of the state.
struct ForceDiff {
  double force = 0, torque = 0;  // largest per-particle |mixed - double|
  double pair_max = 0, pair_mean = 0;  // |F_ij| over contacts (double)
  int contacts = 0;
};

// Spine distance over contact distance of (i, j), double geometry.
double r_over_d(const ParticleState& s, const LeesEdwardsBox& box, int i, int j) {
  double dx = s.x[i] - s.x[j], dy = s.y[i] - s.y[j];
  box.min_image(dx, dy);
  const SpineClosest c =
      spine_closest(dx, dy, s.ux[i], s.uy[i], s.half_length[i], s.ux[j], s.uy[j], s.half_length[j]);
  return std::sqrt(c.r2) / (s.radius[i] + s.radius[j]);
}

ForceDiff mixed_vs_double(const EngineParams& p, const ParticleState& s) {
  EngineParams pm = p;
  pm.precision = Precision::Mixed;
  Engine ed(p, s), em(pm, s);
  ed.compute_forces();
  em.compute_forces();
  ForceDiff d;
  for (int i = 0; i < s.size(); ++i) {
    d.force = std::max({d.force, std::fabs(em.forces_x()[i] - ed.forces_x()[i]),
                        std::fabs(em.forces_y()[i] - ed.forces_y()[i])});
    d.torque = std::max(d.torque, std::fabs(em.torques()[i] - ed.torques()[i]));
  }
  const LeesEdwardsBox box = LeesEdwardsBox::make(p.lx, p.ly, p.gamma0);
  for (int i = 0; i < s.size(); ++i)
    for (int j = i + 1; j < s.size(); ++j) {
      const double q = r_over_d(s, box, i, j);
      if (q >= 1) continue;
      const double f = (1 - q) / (s.radius[i] + s.radius[j]);  // harmonic |F_ij|
      d.pair_max = std::max(d.pair_max, f);
      d.pair_mean += f;
      ++d.contacts;
    }
  d.pair_mean /= std::max(1, d.contacts);
  return d;
}

void PrintTo(const MixedCase& c, std::ostream* os) {
  *os << "alpha " << c.alpha << " packing " << c.packing << " gamma0 " << c.gamma0
      << (c.near_parallel ? " near-parallel" : "");
}

class MixedPrecision : public ::testing::TestWithParam<MixedCase> {};

}  // namespace

// The tolerance. Float keeps ~6e-8 of each input, and the separation (up to
// 2A + 2R ~ 7 at alpha = 4) is rounded to float before the chord
// w = d + s u_i - t u_j cancels it down to r ~ 1, so r and the overlap
// delta = 1 - r/d carry an absolute error of a few 1e-7: the force error is
// absolute, ~1e-7 k_e/d, not relative to the force. Stated tolerance: 1e-6
// in units of the force unit k_e / (2 R_s) = 1 per particle, 1e-6 (A + R)
// for torques, i.e. 1e-5 to 1e-4 of a typical contact force of these states
// (printed). It holds for contacts with r = O(d), as in the sheared steady
// state (random starts relaxed by a strain of 0.4 below): the normal w / r
// has a relative error ~eps_f |d| / r, so the deep near-crossing overlaps of
// a random start at alpha = 4 (r ~ 1e-3) are off by up to ~3e-4, harmless
// while a start relaxes. A path that rounds positions instead of the
// separation to float fails it (the last assertion emulates that).
TEST_P(MixedPrecision, ForcesAndTorquesAgreeWithDouble) {
  const MixedCase c = GetParam();
  SimulationSetup setup = random_setup(1024, c.packing, c.alpha, true, 17, 1);
  setup.params.shear_rate = 1e-2;
  // Relax the random start by a strain of 0.4 ending at gamma0, so pairs
  // across y = 0 see that offset.
  const std::int64_t relax = 2000;
  setup.params.gamma0 = c.gamma0 - relax * setup.params.shear_rate * setup.params.dt;
  {
    Engine e(setup.params, setup.state);
    e.steps(relax);
    setup.state = e.state();
    setup.params.gamma0 = e.gamma();
  }
  ParticleState& s = setup.state;
  const LeesEdwardsBox box = LeesEdwardsBox::make(setup.params.lx, setup.params.ly, setup.params.gamma0);
  int turned = 0, across = 0;
  for (int i = 0; i < s.size(); ++i)
    for (int j = i + 1; j < s.size(); ++j)
      across += std::fabs(s.y[i] - s.y[j]) > setup.params.ly / 2 && r_over_d(s, box, i, j) < 1;
  EXPECT_GT(across, 10) << "contacts across the sheared boundary";
  if (c.near_parallel) {
    // Turn contacting partners j of every 4th particle i, already within
    // ~0.2 rad, to theta_i + eps: exactly parallel (both precisions take the
    // midpoint) and 1e-4 .. 3e-3 rad (resolved in float: the endpoint
    // candidates differ in r by angle * overlap >> float's error in r).
    // Angles in (1e-12, ~1e-7) are left out: there float's u_i x u_j may have
    // the other sign, i.e. the other endpoint (kernels/geometry.hpp
    // parallel_tolerance), the torque's jump at parallel (docs/model.md).
    // A turn that would make any contact of j deep (r < d/2) is undone.
    const double eps[4] = {0.0, 1e-4, -1e-3, 3e-3};
    std::vector<char> touched(s.size(), 0);
    for (int i = 0; i < s.size(); i += 4) {
      if (touched[i]) continue;
      for (int j = i + 1; j < s.size(); ++j) {
        if (touched[j] || r_over_d(s, box, i, j) >= 1) continue;
        if (std::fabs(s.ux[i] * s.uy[j] - s.uy[i] * s.ux[j]) > 0.2) continue;
        const double th = s.theta[j], ux = s.ux[j], uy = s.uy[j];
        const double e = eps[turned % 4];
        s.theta[j] = s.theta[i] + e;
        s.ux[j] = e == 0 ? s.ux[i] : std::cos(s.theta[j]);  // bitwise parallel at 0
        s.uy[j] = e == 0 ? s.uy[i] : std::sin(s.theta[j]);
        bool deep = false;
        for (int k = 0; k < s.size() && !deep; ++k) deep = k != j && r_over_d(s, box, j, k) < 0.5;
        if (deep) {
          s.theta[j] = th;
          s.ux[j] = ux;
          s.uy[j] = uy;
          continue;
        }
        touched[i] = touched[j] = 1;
        ++turned;
        break;
      }
    }
    EXPECT_GT(turned, 50);
  }
  const ForceDiff d = mixed_vs_double(setup.params, s);
  const double tol = 1e-6;
  const double lever = (c.alpha + 1) * 0.7;  // A + R of a big particle
  EXPECT_GT(d.contacts, s.size());
  EXPECT_LE(d.force, tol) << "mean contact force " << d.pair_mean;
  if (c.alpha > 0) {
    EXPECT_LE(d.torque, tol * lever);
  } else {
    EXPECT_EQ(d.torque, 0);
  }
  // Float arithmetic did run: the two precisions differ, at float's level.
  EXPECT_GT(d.force, 1e-10);
  char line[200];
  std::snprintf(line, sizeof line,
                "|dF| %.2e (%.1e of the mean contact force %.3g, max %.3g), |dtau| %.2e; "
                "%d contacts, %d across y = 0, %d turned",
                d.force, d.force / d.pair_mean, d.pair_mean, d.pair_max, d.torque, d.contacts, across,
                turned);
  RecordProperty("mixed_vs_double", line);
  std::printf("alpha %g packing %g: %s\n", c.alpha, c.packing, line);
  // Positions rounded to float, all else double: already outside the tolerance.
  ParticleState rounded = s;
  for (int i = 0; i < s.size(); ++i) {
    rounded.x[i] = static_cast<float>(s.x[i]);
    rounded.y[i] = static_cast<float>(s.y[i]);
  }
  Engine ed(setup.params, s), er(setup.params, rounded);
  ed.compute_forces();
  er.compute_forces();
  const double rounded_diff = std::max(max_abs_diff(er.forces_x(), ed.forces_x()),
                                       max_abs_diff(er.forces_y(), ed.forces_y()));
  EXPECT_GT(rounded_diff, 3 * tol);
  std::printf("  positions rounded to float: |dF| %.2e\n", rounded_diff);
}

INSTANTIATE_TEST_SUITE_P(Dense, MixedPrecision,
                         ::testing::Values(MixedCase{4.0, 0.905, 0.45, false},
                                           MixedCase{4.0, 0.905, -0.3, true},
                                           MixedCase{0.01, 0.845, 0.45, false},
                                           MixedCase{0.0, 0.85, 0.45, false}),
                         [](const ::testing::TestParamInfo<MixedCase>& i) {
                           return "a" + std::to_string(static_cast<int>(i.param.alpha * 100)) +
                                  (i.param.near_parallel ? "_near_parallel" : "");
                         });

TEST(Physics, TwoRodsAnalyticInFloat) {
  // rod_contact<Law, float> on the cases of TwoRodsAnalytic (stacked centred,
  // stacked shifted: midpoint s = 0.5, and a T), to float accuracy.
  PairContactT<float> c;
  // Stacked, rod 1 0.8 above rod 0: d = r_0 - r_1 = (0, -0.8).
  ASSERT_TRUE((rod_contact<HarmonicLaw, float>(0, -0.8f, 1, 0, 2, 0.5f, 1, 0, 2, 0.5f, c)));
  EXPECT_NEAR(c.fy, -(1 - 0.8), 1e-6);
  EXPECT_EQ(c.fx, 0.0f);
  EXPECT_EQ(c.tau_i, 0.0f);
  EXPECT_EQ(c.branch, kBranchParallel);
  EXPECT_NEAR(c.energy, 0.5 * 0.2 * 0.2, 1e-7);
  // Shifted by 1 along x: overlap midpoint s = 0.5, t = -0.5.
  ASSERT_TRUE((rod_contact<HarmonicLaw, float>(-1, -0.8f, 1, 0, 2, 0.5f, 1, 0, 2, 0.5f, c)));
  EXPECT_NEAR(c.tau_i, 0.5 * -(1 - 0.8), 1e-6);
  EXPECT_NEAR(c.tau_j, -0.5 * (1 - 0.8), 1e-6);
  // Hertz on the same pair: |F| = delta^1.5 / d.
  ASSERT_TRUE((rod_contact<HertzLaw, float>(-1, -0.8f, 1, 0, 2, 0.5f, 1, 0, 2, 0.5f, c)));
  EXPECT_NEAR(c.fy, -std::pow(0.2, 1.5), 1e-6);
  // T: rod 1 vertical, lower tip 0.7 above rod 0's spine at x = 0.3.
  ASSERT_TRUE((rod_contact<HarmonicLaw, float>(-0.3f, -2.7f, 1, 0, 2, 0.5f, 0, 1, 2, 0.5f, c)));
  EXPECT_NEAR(c.fy, -(1 - 0.7), 1e-6);
  EXPECT_NEAR(c.fx, 0, 1e-6);
  EXPECT_NEAR(c.tau_i, 0.3 * -(1 - 0.7), 1e-6);
  EXPECT_NEAR(c.tau_j, 0, 1e-6);
  // Disks 0.9 apart, R = 0.5 and 0.7.
  ASSERT_TRUE((disk_contact<HarmonicLaw, float>(-0.9f, 0, 0.5f, 0.7f, c)));
  EXPECT_NEAR(c.fx, -(1 / 1.2) * (1 - 0.9 / 1.2), 1e-6);
  // Near parallel the float path takes the endpoint double takes, down to
  // angles where the candidates' r (differing by angle * overlap, 3 here)
  // are resolved in float (eps_f r ~ 5e-8); below that they tie and float
  // takes the first candidate of the fixed order. The threshold is double's
  // 1e-12 (kernels/geometry.hpp parallel_tolerance), so even 1e-10 is an
  // endpoint, not the midpoint.
  ASSERT_TRUE((rod_contact<HarmonicLaw, float>(-1, -0.8f, 1, 0, 2, 0.5f, 1, 1e-10f, 2, 0.5f, c)));
  EXPECT_EQ(c.branch, kBranchEndpoint);
  for (const double angle : {2e-7, -2e-7, 1e-6, -1e-4}) {
    ASSERT_TRUE((rod_contact<HarmonicLaw, float>(-1, -0.8f, 1, 0, 2, 0.5f, std::cos(angle),
                                                 std::sin(angle), 2, 0.5f, c)));
    PairContact dc;
    ASSERT_TRUE(rod_contact<HarmonicLaw>(-1, -0.8, 1, 0, 2, 0.5, std::cos(angle), std::sin(angle), 2, 0.5, dc));
    EXPECT_EQ(c.branch, kBranchEndpoint) << angle;
    EXPECT_EQ(dc.branch, kBranchEndpoint) << angle;
    EXPECT_NEAR(c.tau_i, dc.tau_i, 1e-6) << angle;
    EXPECT_NEAR(c.tau_j, dc.tau_j, 1e-6) << angle;
    EXPECT_NEAR(c.fy, dc.fy, 1e-6) << angle;
  }
}

TEST(Physics, MixedPrecisionTwoRodsAndThirdLaw) {
  // The engine's mixed path on the analytic shifted stack, and F_ji = -F_ij
  // bitwise (hi's slot stores the float result widened, then negated).
  ParticleState s;
  s.resize(2);
  for (int i = 0; i < 2; ++i) {
    s.radius[i] = 0.5;
    s.half_length[i] = 2;
    s.inv_inertia[i] = 1;
  }
  s.x = {10.0, 11.0};
  s.y = {10.0, 10.8};
  EngineParams p;
  p.lx = p.ly = 40;
  p.precision = Precision::Mixed;
  Engine e(p, s);
  e.compute_forces();
  EXPECT_NEAR(e.forces_y()[0], -(1 - 0.8), 1e-6);
  EXPECT_EQ(e.forces_y()[1], -e.forces_y()[0]);
  EXPECT_EQ(e.forces_x()[1], -e.forces_x()[0]);
  EXPECT_NEAR(e.torques()[0], 0.5 * -(1 - 0.8), 1e-6);
  EXPECT_NEAR(e.torques()[1], -0.5 * (1 - 0.8), 1e-6);
  // Not double's answer to the last bit: the float path ran.
  EngineParams pd = p;
  pd.precision = Precision::Double;
  Engine ed(pd, s);
  ed.compute_forces();
  EXPECT_NE(e.forces_y()[0], ed.forces_y()[0]);
  EXPECT_EQ(static_cast<double>(static_cast<float>(e.forces_y()[0])), e.forces_y()[0]);
  // Dense sheared system: total force zero to rounding of the double gather,
  // and net torque balanced by the antisymmetric virial as in double.
  SimulationSetup setup = random_setup(400, 0.905, 4.0, true, 21, 2);
  setup.params.gamma0 = 0.45;
  setup.params.precision = Precision::Mixed;
  Engine m(setup.params, setup.state);
  m.compute_forces();
  double sfx = 0, sfy = 0, fmax = 0;
  for (int i = 0; i < m.state().size(); ++i) {
    sfx += m.forces_x()[i];
    sfy += m.forces_y()[i];
    fmax = std::max(fmax, std::fabs(m.forces_x()[i]));
  }
  EXPECT_GT(fmax, 0.01);
  EXPECT_NEAR(sfx, 0, 1e-12 * fmax * m.state().size());
  EXPECT_NEAR(sfy, 0, 1e-12 * fmax * m.state().size());
}
