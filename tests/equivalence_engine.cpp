// The fast path (cell + Verlet lists, owner-computes kernels, serial and
// OpenMP launchers) against the serial brute-force reference: forces,
// torques, stress, neighbor lists as sets, one Euler and one Heun step, for
// both contact laws and both precisions;
// bitwise agreement between thread counts over many steps; a sample's sums
// bitwise those of a loop over each particle's row; N = 0, 1, 2;
// pairs straddling the sheared boundary at strains around the wrap.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <set>
#include <sstream>

#include "host/engine/device_array.hpp"
#include "host/engine/reference.hpp"
#include "kernels/box.hpp"
#include "kernels/neighbor.hpp"
#include "test_support.hpp"

using namespace spheroshear;
using namespace spheroshear::test;

namespace {

struct Config {
  int n;
  double packing, alpha;
  bool bidisperse;
  double gamma0;
  int threads;  // 0 = serial launcher
  ContactLaw law = ContactLaw::Harmonic;
  Precision precision = Precision::Double;
};

std::string name_of(const ::testing::TestParamInfo<Config>& info) {
  const Config& c = info.param;
  std::string s = "n" + std::to_string(c.n) + "_a" + std::to_string(static_cast<int>(c.alpha * 100)) +
                  (c.bidisperse ? "_bi" : "_mono") + "_g" + std::to_string(static_cast<int>(c.gamma0 * 1000)) +
                  "_t" + std::to_string(c.threads);
  if (c.law != ContactLaw::Harmonic) s += std::string("_") + to_string(c.law);
  if (c.precision != Precision::Double) s += std::string("_") + to_string(c.precision);
  std::replace(s.begin(), s.end(), '-', 'm');
  return s;
}

class Equivalence : public ::testing::TestWithParam<Config> {
 protected:
  SimulationSetup make() const {
    const Config& c = GetParam();
    SimulationSetup s = random_setup(c.n, c.packing, c.alpha, c.bidisperse, 13, c.threads);
    s.params.gamma0 = c.gamma0;
    s.params.law = c.law;
    if (c.precision == Precision::Mixed) {
      // Relaxed first (double, unsheared, so gamma stays gamma0), so that
      // most particles have no deep contact (deep_contacts below).
      EngineParams rp = s.params;
      rp.shear_rate = 0;
      Engine relax(rp, s.state);
      relax.steps(300);
      s.state = relax.state();
    }
    s.params.precision = c.precision;
    s.params.shear_rate = 1e-3;
    return s;
  }
  bool mixed() const { return GetParam().precision == Precision::Mixed; }
};

// Particles with a contact of r < d/2. There float's normal w / r is off by
// ~eps_f |d| / r (a random start's crossing spines reach r ~ 1e-3), so the
// mixed comparisons with double leave them out (tests/physics_contact.cpp,
// MixedPrecision, states the tolerance for r = O(d)).
std::vector<bool> deep_contacts(const ParticleState& s, const EngineParams& p, double gamma) {
  const LeesEdwardsBox box = LeesEdwardsBox::make(p.lx, p.ly, gamma);
  std::vector<bool> deep(s.size(), false);
  for (int i = 0; i < s.size(); ++i)
    for (int j = i + 1; j < s.size(); ++j) {
      double dx = s.x[i] - s.x[j], dy = s.y[i] - s.y[j];
      box.min_image(dx, dy);
      const SpineClosest c = spine_closest(dx, dy, std::cos(s.theta[i]), std::sin(s.theta[i]), s.half_length[i],
                                           std::cos(s.theta[j]), std::sin(s.theta[j]), s.half_length[j]);
      const double half = 0.5 * (s.radius[i] + s.radius[j]);
      if (c.r2 < half * half) deep[i] = deep[j] = true;
    }
  return deep;
}

// max_i |a_i - b_i| over the particles not in `skip`, and how many were compared.
double max_abs_diff_except(const std::vector<double>& a, const std::vector<double>& b,
                           const std::vector<bool>& skip, int& compared) {
  double m = 0;
  compared = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (skip[i]) continue;
    m = std::max(m, std::fabs(a[i] - b[i]));
    ++compared;
  }
  return m;
}

// Brute-force list: every pair with spine distance below R_i + R_j + skin.
std::set<int> brute_neighbors(const Engine& e, int i) {
  const ParticleState& s = e.state();
  const EngineParams& p = e.params();
  const LeesEdwardsBox box = LeesEdwardsBox::make(p.lx, p.ly, e.gamma());
  std::set<int> out;
  for (int j = 0; j < s.size(); ++j) {
    if (j == i) continue;
    const int lo = std::min(i, j), hi = std::max(i, j);
    double dx = s.x[lo] - s.x[hi], dy = s.y[lo] - s.y[hi];
    box.min_image(dx, dy);
    const SpineClosest c = spine_closest(dx, dy, s.ux[lo], s.uy[lo], s.half_length[lo], s.ux[hi], s.uy[hi],
                                         s.half_length[hi]);
    const double cut = s.radius[lo] + s.radius[hi] + p.skin;
    if (c.r2 < cut * cut) out.insert(j);
  }
  return out;
}

}  // namespace

TEST_P(Equivalence, ForcesTorquesStressMatchReference) {
  SimulationSetup s = make();
  Engine e(s.params, s.state);
  e.compute_forces();
  const ReferenceResult r = reference_forces(e.state(), e.params(), e.gamma());
  const double scale = std::max(max_abs(r.fx), max_abs(r.fy)) + 1e-300;
  EXPECT_GT(r.contacts, 0);
  if (mixed()) {
    // Against double: 1e-6 in the force unit, 1e-6 (A + R) for torques
    // (the mixed tolerance of tests/physics_contact.cpp), the deep contacts
    // left out.
    const std::vector<bool> deep = deep_contacts(e.state(), e.params(), e.gamma());
    const double extent = *std::max_element(s.state.half_length.begin(), s.state.half_length.end()) +
                          *std::max_element(s.state.radius.begin(), s.state.radius.end());
    int compared = 0;
    EXPECT_LE(max_abs_diff_except(e.forces_x(), r.fx, deep, compared), 1e-6);
    EXPECT_LE(max_abs_diff_except(e.forces_y(), r.fy, deep, compared), 1e-6);
    if (s.params.rods) EXPECT_LE(max_abs_diff_except(e.torques(), r.tau, deep, compared), 1e-6 * extent);
    EXPECT_GT(compared, e.state().size() / 2);
  } else {
    EXPECT_LE(max_abs_diff(e.forces_x(), r.fx), 1e-12 * scale);
    EXPECT_LE(max_abs_diff(e.forces_y(), r.fy), 1e-12 * scale);
    if (s.params.rods) {
      EXPECT_LE(max_abs_diff(e.torques(), r.tau), 1e-12 * (max_abs(r.tau) + scale));
    }
  }
  if (s.params.threads != 0) {
    // The threaded launcher against the serial one of the same precision
    // and law: the same bits.
    EngineParams sp = s.params;
    sp.threads = 0;
    Engine serial(sp, s.state);
    serial.compute_forces();
    EXPECT_EQ(e.forces_x(), serial.forces_x());
    EXPECT_EQ(e.forces_y(), serial.forces_y());
    EXPECT_EQ(e.torques(), serial.torques());
  }
  // The measurements are double in either precision (kernels/forces.hpp).
  const Measurement m = e.measure();
  EXPECT_EQ(m.contacts, r.contacts);
  const double wscale = std::fabs(r.wxx) + std::fabs(r.wyy);
  EXPECT_NEAR(m.energy, r.energy, 1e-12 * r.energy);
  EXPECT_NEAR(m.wxx, r.wxx, 1e-12 * wscale);
  EXPECT_NEAR(m.wxy, r.wxy, 1e-12 * wscale);
  EXPECT_NEAR(m.wyx, r.wyx, 1e-12 * wscale);
  EXPECT_NEAR(m.wyy, r.wyy, 1e-12 * wscale);
}

TEST_P(Equivalence, NeighborListsEqualBruteForceAsSets) {
  SimulationSetup s = make();
  Engine e(s.params, s.state);
  e.prepare();
  int straddling = 0;
  for (int i = 0; i < e.state().size(); ++i) {
    const std::vector<int> nb = e.neighbors(i);
    const std::set<int> got(nb.begin(), nb.end());
    ASSERT_EQ(got.size(), nb.size()) << "duplicate neighbor of " << i;
    ASSERT_EQ(got, brute_neighbors(e, i)) << "particle " << i;
    for (int j : nb) straddling += std::fabs(e.state().y[i] - e.state().y[j]) > 0.5 * e.params().ly;
  }
  EXPECT_GT(straddling, 0) << "no pair across the sheared boundary was exercised";
}

TEST_P(Equivalence, OneStepMatchesReference) {
  for (Method method : {Method::Euler, Method::Heun}) {
    SimulationSetup s = make();
    s.params.method = method;
    Engine e(s.params, s.state);
    const ParticleState before = e.state();
    e.step();
    const ParticleState ref = reference_step(before, s.params, 0);
    const ParticleState& got = e.state();
    // Mixed: one step moves by dt times the float error of the two stages'
    // forces, which grows as a contact nears r = d/2; the particles with a
    // deep contact at the start are left out.
    const double tol = mixed() ? 1e-6 : 1e-12;
    const std::vector<bool> deep = mixed() ? deep_contacts(before, s.params, s.params.gamma0)
                                           : std::vector<bool>(got.size(), false);
    for (int i = 0; i < got.size(); ++i) {
      if (deep[i]) continue;
      double dx = got.x[i] - ref.x[i];
      dx -= s.params.lx * std::round(dx / s.params.lx);  // x wraps at the box edge
      ASSERT_NEAR(dx, 0, tol) << "particle " << i;
      ASSERT_NEAR(got.y[i], ref.y[i], tol) << "particle " << i;
      ASSERT_NEAR(std::remainder(got.theta[i] - ref.theta[i], 2 * M_PI), 0, tol) << "particle " << i;
      ASSERT_NEAR(got.ux[i], std::cos(got.theta[i]), 1e-13);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Configurations, Equivalence,
    ::testing::Values(Config{512, 0.905, 4.0, true, 0.4999, 0}, Config{512, 0.905, 4.0, true, -0.4999, 1},
                      Config{2048, 0.905, 4.0, true, 0.2, 2}, Config{1024, 0.845, 0.01, true, 0.5, 2},
                      Config{1024, 0.85, 0.0, true, 0.49, 2}, Config{1024, 0.85, 0.0, true, 0.0, 1},
                      Config{600, 0.9, 4.0, false, 0.3, 2}, Config{300, 0.5, 4.0, true, -0.1, 2},
                      // Hertz and mixed precision: rods and disks, bi- and
                      // monodisperse, serial, one and two threads.
                      Config{512, 0.905, 4.0, true, 0.4999, 2, ContactLaw::Hertz},
                      Config{1024, 0.85, 0.0, true, 0.49, 2, ContactLaw::Hertz},
                      Config{600, 0.9, 4.0, false, 0.3, 0, ContactLaw::Hertz},
                      Config{1024, 0.845, 0.01, true, 0.5, 1, ContactLaw::Hertz},
                      Config{512, 0.905, 4.0, true, -0.4999, 2, ContactLaw::Harmonic, Precision::Mixed},
                      Config{1024, 0.85, 0.0, true, 0.49, 1, ContactLaw::Harmonic, Precision::Mixed},
                      Config{600, 0.9, 4.0, false, 0.3, 0, ContactLaw::Harmonic, Precision::Mixed},
                      Config{512, 0.905, 4.0, true, 0.2, 2, ContactLaw::Hertz, Precision::Mixed},
                      Config{1024, 0.85, 0.0, true, 0.0, 2, ContactLaw::Hertz, Precision::Mixed}),
    name_of);

TEST(Equivalence, ThreadCountsAgreeBitwiseOverManySteps) {
  std::vector<ParticleState> finals;
  std::vector<std::int64_t> rebuilds;
  for (int threads : {0, 1, 2}) {
    SimulationSetup s = random_setup(800, 0.905, 4.0, true, 5, threads);
    s.params.shear_rate = 0.01;  // several strain wraps within the run
    s.params.gamma0 = 0.45;
    Engine e(s.params, s.state);
    e.steps(3000);
    finals.push_back(e.state());
    rebuilds.push_back(e.rebuilds());
  }
  for (std::size_t k = 1; k < finals.size(); ++k) {
    EXPECT_EQ(finals[k].x, finals[0].x);
    EXPECT_EQ(finals[k].y, finals[0].y);
    EXPECT_EQ(finals[k].theta, finals[0].theta);
    EXPECT_EQ(rebuilds[k], rebuilds[0]);
  }
}

// The OpenMP backend splits the particles into one band per thread (whole
// blocks of 64 indices) and lists a pair across two bands once in each
// (kernels/launch.hpp Bands). Any band count gives the serial bits: 2, 3 and
// 5 threads (5 bands of 3 blocks at N = 900; a partial last block at
// N = 130), Heun, Euler (its barrier) and adaptive, rods and disks, with
// strain wraps and rebuilds; the list reports each pair once.
TEST(Equivalence, BandsOfAnyCountAgreeBitwise) {
  for (const double alpha : {4.0, 0.0}) {
    for (const int n : {900, 130}) {
      for (const Method method : {Method::Heun, Method::Euler, Method::Adaptive}) {
        std::vector<ParticleState> finals;
        std::vector<std::vector<double>> forces;
        std::vector<std::int64_t> pairs, crossings;
        // Threads on the engine's team, and (team false) in an OpenMP region
        // per launch.
        for (const auto& [threads, team] : {std::pair{0, true}, {2, true}, {3, true}, {5, true}, {2, false}, {3, false}}) {
          SimulationSetup s = random_setup(n, alpha > 0 ? 0.905 : 0.85, alpha, true, 9, threads);
          s.params.thread_team = team;
          s.params.shear_rate = 0.01;
          s.params.gamma0 = 0.45;
          s.params.method = method;
          s.params.tolerance = 1e-2;
          Engine e(s.params, s.state);
          e.advance_to(method == Method::Adaptive ? 150 : 600);
          e.compute_forces();
          finals.push_back(e.state());
          forces.push_back(e.torques());
          forces.back().insert(forces.back().end(), e.forces_x().begin(), e.forces_x().end());
          forces.back().insert(forces.back().end(), e.forces_y().begin(), e.forces_y().end());
          pairs.push_back(e.list_pairs());
          crossings.push_back(e.crossing_events());
          EXPECT_GT(e.rebuilds(), 2);
        }
        std::ostringstream what;
        what << "alpha " << alpha << " n " << n << " method " << static_cast<int>(method);
        // Random placement crosses spines: the per-pair tallies (one copy of
        // a pair listed in two bands counts it) are compared, not zeros.
        if (alpha > 0) EXPECT_GT(crossings[0], 0) << what.str();
        RecordProperty("crossings_alpha" + std::to_string(static_cast<int>(alpha)) + "_n" + std::to_string(n) + "_method" +
                           std::to_string(static_cast<int>(method)),
                       std::to_string(crossings[0]));
        for (std::size_t k = 1; k < finals.size(); ++k) {
          EXPECT_EQ(finals[k].x, finals[0].x) << what.str() << " run " << k;
          EXPECT_EQ(finals[k].y, finals[0].y) << what.str() << " run " << k;
          EXPECT_EQ(finals[k].theta, finals[0].theta) << what.str() << " run " << k;
          EXPECT_EQ(forces[k], forces[0]) << what.str() << " run " << k;
          EXPECT_EQ(pairs[k], pairs[0]) << what.str() << " run " << k;
          EXPECT_EQ(crossings[k], crossings[0]) << what.str() << " run " << k;
        }
      }
    }
  }
}

// The thread tuner (host/app/tuning.hpp) changes the thread count between
// chunks of steps: the bands and the pair buffer are laid out again from the
// same rows, so the run stays bitwise that of the serial launcher, crossing
// counts included (a relayout that dropped the per-pair counters, or left
// the per-pair sizes of the old layout, fails here).
TEST(Equivalence, SetThreadsMidRunKeepsTheTrajectory) {
  for (const double alpha : {4.0, 0.0}) {
    for (const Method method : {Method::Heun, Method::Euler}) {
      std::ostringstream what;
      what << "alpha " << alpha << " method " << static_cast<int>(method);
      auto make = [&](int threads) {
        SimulationSetup s = random_setup(900, alpha > 0 ? 0.905 : 0.85, alpha, true, 9, threads);
        s.params.shear_rate = 0.01;
        s.params.gamma0 = 0.45;
        s.params.method = method;
        s.params.backend = Backend::OpenMP;
        return Engine(s.params, s.state);
      };
      Engine ref = make(0);
      ref.advance_to(600);
      Engine e = make(2);
      const int cycle[] = {1, 3, 2, 1, 2};
      for (int k = 0; e.step_count() < 600; ++k) {
        e.set_threads(cycle[k % 5]);
        e.advance_to(std::min<std::int64_t>(600, e.step_count() + 37));
      }
      EXPECT_GT(e.rebuilds(), 2) << what.str();
      EXPECT_EQ(e.state().x, ref.state().x) << what.str();
      EXPECT_EQ(e.state().y, ref.state().y) << what.str();
      EXPECT_EQ(e.state().theta, ref.state().theta) << what.str();
      EXPECT_EQ(e.crossing_events(), ref.crossing_events()) << what.str();
      if (alpha > 0) EXPECT_GT(ref.crossing_events(), 0) << what.str();
      EXPECT_EQ(e.list_pairs(), ref.list_pairs()) << what.str();
      EXPECT_EQ(e.rebuilds(), ref.rebuilds()) << what.str();
    }
  }
  SimulationSetup s = random_setup(130, 0.85, 0.0, true, 9, 0);
  Engine serial(s.params, s.state);
  EXPECT_THROW(serial.set_threads(2), std::invalid_argument);  // the serial launcher's table
  s.params.threads = 2;
  s.params.backend = Backend::OpenMP;
  Engine omp(s.params, s.state);
  EXPECT_THROW(omp.set_threads(0), std::invalid_argument);
  omp.set_threads(1);  // before the first list: only the count changes
  omp.advance_to(10);
  EXPECT_EQ(omp.params().threads, 1);
}

// Mixed precision (float pair kernel, packs of 16 float lanes) is as
// deterministic as double: serial, 1 and 2 threads give the same bits, and
// differ from the double run (the float path did run), for every law.
TEST(Equivalence, MixedPrecisionThreadCountsAgreeBitwise) {
  for (const ContactLaw law : kAllContactLaws) {
    for (const double alpha : {4.0, 0.0}) {
      std::ostringstream what;
      what << to_string(law) << " alpha " << alpha;
      std::vector<ParticleState> finals;
      for (int threads : {0, 1, 2}) {
        SimulationSetup s = random_setup(800, alpha > 0 ? 0.905 : 0.85, alpha, true, 5, threads);
        s.params.shear_rate = 0.01;  // strain wraps within the run
        s.params.gamma0 = 0.45;
        s.params.law = law;
        s.params.precision = Precision::Mixed;
        Engine e(s.params, s.state);
        e.steps(1500);
        finals.push_back(e.state());
      }
      for (std::size_t k = 1; k < finals.size(); ++k) {
        EXPECT_EQ(finals[k].x, finals[0].x) << what.str();
        EXPECT_EQ(finals[k].y, finals[0].y) << what.str();
        EXPECT_EQ(finals[k].theta, finals[0].theta) << what.str();
      }
      SimulationSetup s = random_setup(800, alpha > 0 ? 0.905 : 0.85, alpha, true, 5, 1);
      s.params.shear_rate = 0.01;
      s.params.gamma0 = 0.45;
      s.params.law = law;
      Engine d(s.params, s.state);
      d.steps(1500);
      EXPECT_NE(d.state().x, finals[0].x) << what.str();
    }
  }
}

TEST(Equivalence, SpatialSortingChangesNoBit) {
  // The engine stores particles in cell order, re-sorted at rebuilds; pairs
  // are evaluated and summed in particle-id order, so the trajectory,
  // forces, samples and list are bitwise those of scene-order storage:
  // rods and disks, Heun and adaptive,
  // strain wraps, 1 and 2 threads, and an edit through mutable_state().
  for (double alpha : {4.0, 0.0}) {
    for (Method method : {Method::Heun, Method::Adaptive}) {
      for (int threads : {1, 2}) {
        std::vector<ParticleState> finals;
        std::vector<std::vector<double>> forces;
        std::vector<Measurement> samples;
        std::vector<std::vector<int>> rows;
        for (bool sort : {false, true}) {
          SimulationSetup s = random_setup(900, alpha > 0 ? 0.905 : 0.85, alpha, true, 21, threads);
          s.params.shear_rate = 0.01;  // wraps and about 20 rebuilds in the run
          s.params.gamma0 = 0.45;
          s.params.method = method;
          s.params.tolerance = 1e-2;
          s.params.spatial_sort = sort;
          const std::int64_t half = method == Method::Adaptive ? 150 : 700;
          Engine e(s.params, s.state);
          e.advance_to(half);
          e.mutable_state().theta[5] += 1e-3;  // an edit, stored back in index order
          e.mutable_state().ux[5] = std::cos(e.state().theta[5]);
          e.mutable_state().uy[5] = std::sin(e.state().theta[5]);
          e.advance_to(2 * half);
          samples.push_back(e.measure());
          e.compute_forces();
          finals.push_back(e.state());
          forces.push_back(e.torques());
          forces.back().insert(forces.back().end(), e.forces_x().begin(), e.forces_x().end());
          std::vector<int> r = e.neighbors(17);
          std::sort(r.begin(), r.end());
          rows.push_back(r);
          EXPECT_GT(e.rebuilds(), 5);
        }
        std::ostringstream what;
        what << "alpha " << alpha << " method " << static_cast<int>(method) << " threads " << threads;
        EXPECT_EQ(finals[1].x, finals[0].x) << what.str();
        EXPECT_EQ(finals[1].y, finals[0].y) << what.str();
        EXPECT_EQ(finals[1].theta, finals[0].theta) << what.str();
        EXPECT_EQ(finals[1].ux, finals[0].ux) << what.str();
        EXPECT_EQ(finals[1].type_id, finals[0].type_id) << what.str();
        EXPECT_EQ(forces[1], forces[0]) << what.str();
        EXPECT_EQ(samples[1].energy, samples[0].energy) << what.str();
        EXPECT_EQ(samples[1].wxy, samples[0].wxy) << what.str();
        EXPECT_EQ(samples[1].mean_omega, samples[0].mean_omega) << what.str();
        EXPECT_EQ(samples[1].contacts, samples[0].contacts) << what.str();
        EXPECT_EQ(rows[1], rows[0]) << what.str();
      }
    }
  }
}

TEST(Equivalence, SpatialSortingPutsNeighborsNearInMemory) {
  // After a sorted build a particle's listed neighbours are stored near it:
  // the median index distance of listed pairs is a small fraction of N
  // (scene order, i.e. random placement, gives about N/3). A restore from
  // the checkpoint reference (particle order) rebuilds the same rows.
  for (bool sort : {false, true}) {
    SimulationSetup s = random_setup(4096, 0.905, 4.0, true, 3, 2);
    s.params.shear_rate = 1e-3;
    s.params.spatial_sort = sort;
    Engine e(s.params, s.state);
    e.steps(10);
    const std::vector<int>& order = e.storage_order();
    std::vector<int> at(order.size());
    for (std::size_t k = 0; k < order.size(); ++k) at[order[k]] = static_cast<int>(k);
    std::vector<int> dist;
    for (int i = 0; i < 4096; ++i)
      for (int j : e.neighbors(i)) dist.push_back(std::abs(at[i] - at[j]));
    ASSERT_FALSE(dist.empty());
    std::nth_element(dist.begin(), dist.begin() + dist.size() / 2, dist.end());
    const int median = dist[dist.size() / 2];
    if (sort) {
      EXPECT_LT(median, 4096 / 20) << "sorted storage: neighbours far apart in memory";
    } else {
      EXPECT_GT(median, 4096 / 5);
      for (std::size_t k = 0; k < order.size(); ++k) ASSERT_EQ(order[k], static_cast<int>(k));
    }
    const NeighborReference ref = e.reference();
    Engine restored(s.params, e.state(), e.step_count());
    restored.mutable_state().ux = e.state().ux;  // as a resume does: u is state, not cos theta
    restored.mutable_state().uy = e.state().uy;
    restored.restore_reference(ref);
    for (int i = 0; i < 4096; i += 97) EXPECT_EQ(restored.neighbors(i), e.neighbors(i)) << "particle " << i;
    restored.compute_forces();
    e.compute_forces();
    EXPECT_EQ(restored.forces_x(), e.forces_x());
    EXPECT_EQ(restored.torques(), e.torques());
  }
}

TEST(Equivalence, BackendsAgreeBitwise) {
  // Every launcher of this build runs the same kernel bodies in the same
  // summation order: identical trajectories, for each integrator (the
  // adaptive one also rejects and restores steps). Offload in a clang
  // host-offload build runs the kernels in separate device memory, so a
  // missing copy between host and device shows up here as a difference.
  for (Method method : {Method::Heun, Method::Euler, Method::Adaptive}) {
    std::vector<ParticleState> finals;
    std::vector<std::array<std::int64_t, 3>> counters;  // rebuilds, crossing events, rejections
    for (Backend b : {Backend::Serial, Backend::OpenMP, Backend::Kokkos, Backend::Offload}) {
      if (!backend_available(b)) continue;
      SimulationSetup s = random_setup(600, 0.905, 4.0, true, 9, 2);
      s.params.backend = b;
      s.params.method = method;
      s.params.shear_rate = 0.01;
      s.params.tolerance = 1e-4;  // adaptive: rejections within the run
      Engine e(s.params, s.state);
      e.steps(method == Method::Adaptive ? 200 : 500);
      finals.push_back(e.state());
      counters.push_back({e.rebuilds(), e.crossing_events(), e.adaptive_state().rejected});
    }
    ASSERT_GE(finals.size(), 2u);
    for (std::size_t k = 1; k < finals.size(); ++k) {
      EXPECT_EQ(finals[k].x, finals[0].x) << to_string(method) << " backend " << k;
      EXPECT_EQ(finals[k].ux, finals[0].ux) << to_string(method) << " backend " << k;
      EXPECT_EQ(finals[k].theta, finals[0].theta) << to_string(method) << " backend " << k;
      EXPECT_EQ(counters[k], counters[0]) << to_string(method) << " backend " << k;
    }
  }
}

namespace {

// A view of an engine's state in particle order (ids = indices), and its box.
struct ParticleOrder {
  std::vector<int> ids;
  ParticleView view;
  LeesEdwardsBox box;
  explicit ParticleOrder(const Engine& e) : ids(e.state().size()) {
    const ParticleState& s = e.state();
    const int n = s.size();
    for (int i = 0; i < n; ++i) ids[i] = i;
    view = {s.x.data(),           s.y.data(),        s.ux.data(), s.uy.data(), s.radius.data(),
            s.half_length.data(), s.type_id.data(), ids.data(),  s.radius[0], s.half_length[0], n};
    box = LeesEdwardsBox::make(e.params().lx, e.params().ly, e.gamma());
  }
};

// A sample's sums as a loop over each particle's full row that evaluates
// every neighbour itself (lower id first), the halves added in row order and
// the particles' sums totalled in particle order.
template <class T>
Measurement row_order_sums_of(const Engine& e) {
  const ParticleState& s = e.state();
  const int n = s.size();
  const ParticleOrder po(e);
  const ParticleView& v = po.view;
  const LeesEdwardsBox box = po.box;
  Measurement m;
  for (int i = 0; i < n; ++i) {
    double en = 0, xx = 0, xy = 0, yx = 0, yy = 0;
    int z = 0, zbs = 0, par = 0;
    for (const int j : e.neighbors(i)) {
      double dx, dy;
      PairContact c;
      if (!pair_contact<T>(v, box, std::min(i, j), std::max(i, j), dx, dy, c)) continue;
      en += 0.5 * c.energy;
      xx += 0.5 * dx * c.fx;
      xy += 0.5 * dx * c.fy;
      yx += 0.5 * dy * c.fx;
      yy += 0.5 * dy * c.fy;
      ++z;
      zbs += s.type_id[i] != s.type_id[j];
      par += c.branch == kBranchParallel;
    }
    m.energy += en;
    m.wxx += xx;
    m.wxy += xy;
    m.wyx += yx;
    m.wyy += yy;
    m.contacts += z;
    m.contacts_bs += zbs;
    m.parallel_contacts += par;
  }
  m.contacts /= 2;
  m.contacts_bs /= 2;
  m.parallel_contacts /= 2;
  return m;
}

Measurement row_order_sums(const Engine& e) {
  const bool rods = e.params().rods, mono = e.params().mono;
  auto with = [&](auto r, auto mo) {
    return row_order_sums_of<ModelTraits<HarmonicLaw, decltype(r)::value, true, decltype(mo)::value>>(e);
  };
  if (rods) return mono ? with(std::true_type{}, std::true_type{}) : with(std::true_type{}, std::false_type{});
  return mono ? with(std::false_type{}, std::true_type{}) : with(std::false_type{}, std::false_type{});
}

}  // namespace

namespace {

// Forces and torques as the pair buffer's convention defines them: each row
// in row order, every neighbour evaluated in canonical order (lower id as
// lo), i taking F on lo's side and -F on hi's, lo's or hi's torque.
template <class T>
std::array<std::vector<double>, 3> row_order_forces_of(const Engine& e) {
  const ParticleState& s = e.state();
  const int n = s.size();
  const ParticleOrder po(e);
  const ParticleView& v = po.view;
  const LeesEdwardsBox box = po.box;
  std::array<std::vector<double>, 3> f{std::vector<double>(n), std::vector<double>(n), std::vector<double>(n)};
  for (int i = 0; i < n; ++i) {
    double fx = 0, fy = 0, tau = 0;
    for (const int j : e.neighbors(i)) {
      double dx, dy;
      PairContactT<typename T::Real> c;  // float in mixed precision, widened as the slots are
      if (!pair_contact<T>(v, box, std::min(i, j), std::max(i, j), dx, dy, c)) continue;
      const double cfx = c.fx, cfy = c.fy, ti = c.tau_i, tj = c.tau_j;
      fx += i < j ? cfx : -cfx;
      fy += i < j ? cfy : -cfy;
      tau += i < j ? ti : tj;
    }
    f[0][i] = fx;
    f[1][i] = fy;
    f[2][i] = tau;
  }
  return f;
}

}  // namespace

// The CPU launchers evaluate the pair buffer by packs of pairs
// (kernels/forces.hpp PairForceKernel::pack, over kernels/simd.hpp: 8 in
// double, 16 in mixed precision), the device ones pair by pair: both give
// the row-order sums above, bit for bit, for rods and disks, one size and
// two, both precisions, a sheared box across the boundary, and thread counts
// whose bands end inside a pack (N not a multiple of 16: a scalar remainder).
TEST(Equivalence, PackedForcesAreRowOrderSums) {
  for (const Precision precision : {Precision::Double, Precision::Mixed}) {
    for (const double alpha : {4.0, 0.0}) {
      for (const bool bidisperse : {true, false}) {
        for (const int threads : {0, 1, 3}) {
          SimulationSetup s = random_setup(901, alpha > 0 ? 0.905 : 0.85, alpha, bidisperse, 21, threads);
          s.params.shear_rate = 0.01;
          s.params.gamma0 = 0.45;
          s.params.precision = precision;
          Engine e(s.params, s.state);
          e.steps(50);
          e.compute_forces();
          const bool rods = alpha > 0;
          auto with = [&](auto r, auto mo) {
            using Double = ModelTraits<HarmonicLaw, decltype(r)::value, true, decltype(mo)::value>;
            using Mixed = ModelTraits<HarmonicLaw, decltype(r)::value, true, decltype(mo)::value, float>;
            return precision == Precision::Mixed ? row_order_forces_of<Mixed>(e) : row_order_forces_of<Double>(e);
          };
          const auto want = rods ? (bidisperse ? with(std::true_type{}, std::false_type{})
                                               : with(std::true_type{}, std::true_type{}))
                                 : (bidisperse ? with(std::false_type{}, std::false_type{})
                                               : with(std::false_type{}, std::true_type{}));
          std::ostringstream what;
          what << to_string(precision) << " alpha " << alpha << " bidisperse " << bidisperse << " threads "
               << threads;
          int touching = 0;
          for (double v : want[0]) touching += v != 0;
          EXPECT_GT(touching, 100) << what.str();
          EXPECT_EQ(e.forces_x(), want[0]) << what.str();
          EXPECT_EQ(e.forces_y(), want[1]) << what.str();
          if (rods) {
            EXPECT_EQ(e.torques(), want[2]) << what.str();
          }
        }
      }
    }
  }
}

// The sample's kernels evaluate each pair of the pair buffer once and add
// the per-pair values in row order (kernels/forces.hpp MeasurePairKernel,
// MeasureGatherKernel): bitwise the row-order sums above, for every backend
// of the build and for 2 and 3 bands, rods and disks, one size and two.
TEST(Equivalence, MeasurementsAreRowOrderSums) {
  for (const double alpha : {4.0, 0.0}) {
    for (const bool bidisperse : {true, false}) {
      for (const Backend b : {Backend::Serial, Backend::OpenMP, Backend::Kokkos, Backend::Offload}) {
        if (!backend_available(b)) continue;
        for (const int threads : {2, 3}) {
          if (threads == 3 && b != Backend::OpenMP) continue;
          SimulationSetup s = random_setup(900, alpha > 0 ? 0.905 : 0.85, alpha, bidisperse, 9, threads);
          s.params.backend = b;
          s.params.shear_rate = 0.01;
          s.params.gamma0 = 0.45;
          Engine e(s.params, s.state);
          e.steps(300);
          const Measurement m = e.measure();
          const Measurement want = row_order_sums(e);
          std::ostringstream what;
          what << "alpha " << alpha << " bidisperse " << bidisperse << " backend " << to_string(b) << " threads "
               << threads;
          EXPECT_GT(m.contacts, 0) << what.str();
          if (alpha > 0 && bidisperse) EXPECT_GT(m.contacts_bs, 0) << what.str();
          EXPECT_EQ(m.energy, want.energy) << what.str();
          EXPECT_EQ(m.wxx, want.wxx) << what.str();
          EXPECT_EQ(m.wxy, want.wxy) << what.str();
          EXPECT_EQ(m.wyx, want.wyx) << what.str();
          EXPECT_EQ(m.wyy, want.wyy) << what.str();
          EXPECT_EQ(m.contacts, want.contacts) << what.str();
          EXPECT_EQ(m.contacts_bs, want.contacts_bs) << what.str();
          EXPECT_EQ(m.parallel_contacts, want.parallel_contacts) << what.str();
        }
      }
    }
  }
}

TEST(Equivalence, ResumedEngineContinuesBitwise) {
  // What a resume does (host/setup/simulation.cpp engine_from_checkpoint): a new
  // engine from the state, u and counters set afterwards, the list rebuilt
  // from the saved reference. Both then take the same steps, bit for bit,
  // across an orientation resync (every 1024 steps) and strain wraps.
  SimulationSetup s = random_setup(500, 0.905, 4.0, true, 21, 2);
  s.params.shear_rate = 0.01;
  s.params.gamma0 = 0.4;
  Engine a(s.params, s.state);
  a.steps(900);
  Engine b(s.params, a.state(), a.step_count());
  b.mutable_state().ux = a.state().ux;
  b.mutable_state().uy = a.state().uy;
  b.set_crossing_events(a.crossing_events());
  b.restore_reference(a.reference());
  b.set_rebuilds(a.rebuilds());
  a.steps(400);
  b.steps(400);
  EXPECT_EQ(b.state().x, a.state().x);
  EXPECT_EQ(b.state().y, a.state().y);
  EXPECT_EQ(b.state().uy, a.state().uy);
  EXPECT_EQ(b.state().theta, a.state().theta);
  EXPECT_EQ(b.rebuilds(), a.rebuilds());
  EXPECT_EQ(b.crossing_events(), a.crossing_events());
  const Measurement ma = a.measure(), mb = b.measure();
  EXPECT_EQ(mb.energy, ma.energy);
  EXPECT_EQ(mb.wxy, ma.wxy);
  EXPECT_EQ(mb.contacts, ma.contacts);
  EXPECT_EQ(mb.mean_omega, ma.mean_omega);
}

TEST(Equivalence, OffloadSelfCheck) {
  if (!backend_available(Backend::Offload)) GTEST_SKIP() << "no offload backend in this build";
  // Throws (exit code 2 for the command line) when OMP_TARGET_OFFLOAD=MANDATORY
  // and no device works, so a device run cannot pass on the host by accident.
  const OffloadReport& r = offload_self_check();
  EXPECT_EQ(r.ok, r.on_device && r.round_trip) << r.message;
  if (r.mandatory) {
    EXPECT_TRUE(r.ok) << r.message;
    EXPECT_GT(r.devices, 0);
  }
  EXPECT_FALSE(r.message.empty());
}

TEST(Equivalence, LongRunStaysEqualToReferenceListFree) {
  // Over many steps (list reused and rebuilt, strain wrapping), the engine's
  // forces at random times equal the brute-force ones: no pair is ever missed.
  SimulationSetup s = random_setup(400, 0.905, 4.0, true, 17, 2);
  s.params.shear_rate = 0.02;
  Engine e(s.params, s.state);
  for (int k = 0; k < 20; ++k) {
    e.steps(97);
    e.compute_forces();
    const ReferenceResult r = reference_forces(e.state(), e.params(), e.gamma());
    ASSERT_LE(max_abs_diff(e.forces_x(), r.fx), 1e-12 * (max_abs(r.fx) + 1e-300)) << "at step " << e.step_count();
    ASSERT_LE(max_abs_diff(e.torques(), r.tau), 1e-12 * (max_abs(r.tau) + 1e-300)) << "at step " << e.step_count();
  }
  EXPECT_GT(e.rebuilds(), 3);
}

TEST(Equivalence, TinySystems) {
  for (int n : {0, 1, 2}) {
    ParticleState st;
    st.resize(n);
    for (int i = 0; i < n; ++i) {
      st.radius[i] = 0.5;
      st.half_length[i] = 2;
      st.inv_inertia[i] = 1.0 / shape_constants(0.5, 4).inertia;
      st.x[i] = 5 + 0.9 * i;
      st.y[i] = 5 + 0.3 * i;
      st.theta[i] = 0.2 * i;
    }
    EngineParams p;
    p.lx = p.ly = 30;
    p.shear_rate = 1e-2;
    p.dI_over_I = shape_constants(0.5, 4).dI_over_I;
    for (int threads : {0, 2}) {
      p.threads = threads;
      Engine e(p, st);
      const ParticleState before = e.state();
      e.step();
      const ParticleState ref = reference_step(before, p, 0);
      for (int i = 0; i < n; ++i) {
        EXPECT_NEAR(e.state().x[i], ref.x[i], 1e-13);
        EXPECT_NEAR(e.state().y[i], ref.y[i], 1e-13);
        EXPECT_NEAR(e.state().theta[i], ref.theta[i], 1e-13);
      }
      const Measurement m = e.measure();
      EXPECT_EQ(m.contacts, n == 2 ? 1 : 0);
    }
  }
}
