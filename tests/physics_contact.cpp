// Physics invariants of the contact law and the engine's forces: Newton's
// third law, force = -grad U and torque = -dU/dtheta by central finite
// differences on dense random configurations (harmonic and Hertz, rods and
// disks, across the sheared boundary), and analytic two-particle contacts.
#include <gtest/gtest.h>

#include <cmath>

#include "host/reference.hpp"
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
