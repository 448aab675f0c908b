// Every contact law of kAllContactLaws against its formula in docs/model.md
// (Contacts), through each path that picks a law from a ContactLaw: the
// dispatch itself (with_contact_law), the engine's kernel table (serial and
// threaded launchers, double and mixed precision) and the serial reference.
// A law that ran as another one, or a new law without its formula here,
// fails (model_formula is a switch without default: -Werror=switch).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>

#include "host/engine/engine.hpp"
#include "host/engine/reference.hpp"
#include "host/scene/scene.hpp"
#include "kernels/contact.hpp"

using namespace spheroshear;

namespace {

struct Formula {
  double force;   // |F_ij|
  double energy;  // U_ij
};

// docs/model.md, Contacts: delta = 1 - r/d.
Formula model_formula(ContactLaw law, double delta, double d) {
  switch (law) {
    case ContactLaw::Harmonic: return {delta / d, delta * delta / 2};
    case ContactLaw::Hertz: return {std::pow(delta, 1.5) / d, 2.0 / 5.0 * std::pow(delta, 2.5)};
  }
  ADD_FAILURE() << "no formula for law " << static_cast<int>(law);
  return {NAN, NAN};
}

// Two disks (R = 0.5 and 0.7, d = 1.2) at centre distance 1.0 along x, or
// two parallel rods (A = 2, R = 0.5 and 0.6, d = 1.1) stacked at r = 0.8 in y.
struct Pair {
  ParticleState s;
  EngineParams p;
  double r, d;
};

Pair two_particles(bool rods, ContactLaw law) {
  Pair c;
  c.s.resize(2);
  c.s.radius = rods ? std::vector<double>{0.5, 0.6} : std::vector<double>{0.5, 0.7};
  c.s.half_length = rods ? std::vector<double>{2, 2} : std::vector<double>{0, 0};
  c.s.inv_inertia = {1, 1};
  c.s.x = rods ? std::vector<double>{10, 10.5} : std::vector<double>{10, 11};
  c.s.y = rods ? std::vector<double>{10, 10.8} : std::vector<double>{10, 10};
  c.s.theta = {0, 0};
  c.p.lx = c.p.ly = 40;
  c.p.rods = rods;
  c.p.law = law;
  c.r = rods ? 0.8 : 1.0;
  c.d = c.s.radius[0] + c.s.radius[1];
  return c;
}

// The force on particle 0: along -y (rods, 1 above 0) or -x (disks).
double force_on_0(const std::vector<double>& fx, const std::vector<double>& fy, bool rods) {
  return rods ? -fy[0] : -fx[0];
}

}  // namespace

TEST(Laws, TheListHoldsEveryLawOnceWithItsOwnName) {
  std::set<std::string> names;
  for (const ContactLaw law : kAllContactLaws) {
    EXPECT_TRUE(names.insert(to_string(law)).second) << to_string(law);
    // The dispatch builds the law of that enumerator.
    EXPECT_EQ(with_contact_law(law, [](auto l) { return decltype(l)::kind; }), law);
    // The scene reads the name back.
    const Scene sc = parse_scene(std::string("[physics]\ncontact = \"") + to_string(law) + "\"\n", "laws");
    EXPECT_EQ(sc.physics.contact, law) << to_string(law);
  }
  EXPECT_STREQ(to_string(static_cast<ContactLaw>(kAllContactLaws.size())), "invalid");
  EXPECT_THROW(with_contact_law(static_cast<ContactLaw>(kAllContactLaws.size()), [](auto) { return 0; }),
               std::invalid_argument);
}

TEST(Laws, DispatchedLawGivesTheModelFormula) {
  for (const ContactLaw law : kAllContactLaws) {
    for (const double delta : {0.01, 1.0 / 6, 0.5}) {
      const double d = 1.2;
      const Formula want = model_formula(law, delta, d);
      const PairContact c = with_contact_law(law, [&](auto l) {
        PairContact out;
        EXPECT_TRUE(disk_contact<decltype(l)>((1 - delta) * d, 0.0, 0.5, 0.7, out));
        return out;
      });
      EXPECT_NEAR(c.fx, want.force, 1e-14 * want.force) << to_string(law) << " delta " << delta;
      EXPECT_NEAR(c.energy, want.energy, 1e-14 * want.energy) << to_string(law) << " delta " << delta;
    }
  }
}

// Every law on the CPU's pack (kernels/simd.hpp) gives each lane the bits
// of the scalar law on its value: a law written with std::sqrt or ?: instead
// of vsqrt and select would not compile for the pack, one written with a
// different operation order would fail here.
TEST(Laws, PackLanesAreTheScalarLaw) {
  const double deltas[8] = {1e-9, 0.003, 0.01, 1.0 / 6, 0.25, 0.5, 0.75, 1.0};
  const double inv_d[8] = {1.0, 1 / 1.2, 1 / 1.4, 0.5, 1 / 0.7, 1.0, 1 / 1.2, 1 / 3.0};
  for (const ContactLaw law : kAllContactLaws) {
    with_contact_law(law, [&](auto l) {
      Vd8 f, e;
      decltype(l)::eval(Vd8::load(deltas), Vd8::load(inv_d), f, e);
      for (int k = 0; k < 8; ++k) {
        double fs, es;
        decltype(l)::eval(deltas[k], inv_d[k], fs, es);
        EXPECT_EQ(f[k], fs) << to_string(law) << " lane " << k;
        EXPECT_EQ(e[k], es) << to_string(law) << " lane " << k;
      }
      return 0;
    });
  }
}

// The same for the float pack of mixed precision (16 lanes).
TEST(Laws, FloatPackLanesAreTheScalarFloatLaw) {
  const float deltas[16] = {1e-9f, 0.003f, 0.01f, 1.0f / 6, 0.25f, 0.5f, 0.75f, 1.0f,
                            2e-7f, 0.07f,  0.2f,  1.0f / 3, 0.4f,  0.6f, 0.9f,  0.125f};
  float inv_d[16];
  for (int k = 0; k < 16; ++k) inv_d[k] = 1.0f / (0.6f + 0.1f * static_cast<float>(k));
  for (const ContactLaw law : kAllContactLaws) {
    with_contact_law(law, [&](auto l) {
      Vf16 f, e;
      decltype(l)::eval(Vf16::load(deltas), Vf16::load(inv_d), f, e);
      for (int k = 0; k < 16; ++k) {
        float fs, es;
        decltype(l)::eval(deltas[k], inv_d[k], fs, es);
        EXPECT_EQ(f[k], fs) << to_string(law) << " lane " << k;
        EXPECT_EQ(e[k], es) << to_string(law) << " lane " << k;
      }
      return 0;
    });
  }
}

TEST(Laws, EngineAndReferenceGiveTheModelFormula) {
  for (const ContactLaw law : kAllContactLaws) {
    for (const bool rods : {true, false}) {
      const Pair c = two_particles(rods, law);
      const Formula want = model_formula(law, 1 - c.r / c.d, c.d);
      std::string what = std::string(to_string(law)) + (rods ? " rods" : " disks");
      const ReferenceResult ref = reference_forces(c.s, c.p, 0);
      EXPECT_NEAR(force_on_0(ref.fx, ref.fy, rods), want.force, 1e-13) << what << " reference";
      EXPECT_NEAR(ref.energy, want.energy, 1e-13) << what << " reference";
      for (const Precision precision : {Precision::Double, Precision::Mixed}) {
        for (const int threads : {0, 1, 2}) {
          EngineParams p = c.p;
          p.precision = precision;
          p.threads = threads;
          Engine e(p, c.s);
          e.compute_forces();
          const std::string where = what + " " + to_string(precision) + " threads " + std::to_string(threads);
          const double tol = precision == Precision::Mixed ? 1e-6 : 1e-13;
          EXPECT_NEAR(force_on_0(e.forces_x(), e.forces_y(), rods), want.force, tol) << where;
          EXPECT_EQ(e.forces_x()[1], -e.forces_x()[0]) << where;
          EXPECT_EQ(e.forces_y()[1], -e.forces_y()[0]) << where;
          // Sampled energy: the double measurement kernel of the same law.
          EXPECT_NEAR(e.measure().energy, want.energy, 1e-13) << where;
        }
      }
    }
  }
}
