// The adaptive Heun-Euler integrator (integrator.method = "adaptive",
// host/engine/stepping.cpp adaptive_step): agreement with fixed small-dt Heun within
// its tolerance, rejections where the first step is far too large, growth
// where it is too small, the schedule landed exactly, bitwise resume through
// a checkpoint, and bitwise equality across thread counts and launchers.
#include <gtest/gtest.h>

#include <filesystem>

#include "host/io/checkpoint.hpp"
#include "kernels/box.hpp"
#include "test_support.hpp"

using namespace spheroshear;
using namespace spheroshear::test;

namespace {

SimulationSetup adaptive_setup(int n, double packing, double alpha, double tol, double dt0,
                               int threads = 1, std::uint64_t seed = 21) {
  Scene sc = scene_for(n, packing, alpha, true, seed);
  sc.physics.shear_rate = 1e-2;
  sc.integrator.method = Method::Adaptive;
  sc.integrator.dt = dt0;
  sc.integrator.tolerance = tol;
  sc.integrator.dt_min = 1e-6;
  sc.integrator.dt_max = 0.2;
  return setup_simulation(sc, threads);
}

// Largest distance between the particles of two states of the same box and
// strain (minimum image), and the largest angle difference times (A + R).
double state_distance(const ParticleState& a, const ParticleState& b, const EngineParams& p, double gamma) {
  const LeesEdwardsBox box = LeesEdwardsBox::make(p.lx, p.ly, gamma);
  double m = 0;
  for (int i = 0; i < a.size(); ++i) {
    double dx = a.x[i] - b.x[i], dy = a.y[i] - b.y[i];
    box.min_image(dx, dy);
    m = std::max(m, std::hypot(dx, dy));
    double dth = a.theta[i] - b.theta[i];
    dth -= 2 * M_PI * std::round(dth / (2 * M_PI));
    m = std::max(m, std::fabs(dth) * (a.radius[i] + a.half_length[i]));
  }
  return m;
}

}  // namespace

TEST(Adaptive, AgreesWithSmallStepHeunWithinTolerance) {
  // From a random start at packing 0.85 (large initial overlaps: the hard
  // part), to time 1: adaptive at two tolerances against Heun at dt = 5e-4.
  const SimulationSetup base = adaptive_setup(128, 0.85, 4.0, 1e-4, 0.02);
  EngineParams fixed = base.params;
  fixed.method = Method::Heun;
  fixed.dt = 5e-4;
  Engine ref(fixed, base.state);
  ref.steps(2000);
  ASSERT_EQ(ref.time(), 2000 * 5e-4);
  double last_err = 0;
  std::int64_t last_steps = 0;
  for (double tol : {1e-4, 1e-3}) {
    SCOPED_TRACE("tolerance " + std::to_string(tol));
    EngineParams p = base.params;
    p.tolerance = tol;
    Engine e(p, base.state);
    e.advance_to(50);  // time 50 * 0.02 = 1
    ASSERT_EQ(e.tick(), 50);
    ASSERT_EQ(e.time(), 50 * 0.02);
    const double err = state_distance(e.state(), ref.state(), p, ref.gamma());
    // Each accepted step adds at most about its (Euler-level) local error.
    EXPECT_LE(err, tol * static_cast<double>(e.step_count())) << "steps " << e.step_count();
    EXPECT_GT(err, 0);
    RecordProperty("err_tol" + std::to_string(tol), std::to_string(err) + " in " +
                                                       std::to_string(e.step_count()) + " steps");
    if (last_steps > 0) {
      EXPECT_GT(err, last_err);                 // looser tolerance: larger error
      EXPECT_LT(e.step_count(), last_steps);    // ... and fewer steps
    }
    last_err = err;
    last_steps = e.step_count();
  }
}

TEST(Adaptive, RejectsTooLargeStepsAndGrowsSmallOnes) {
  // Packing 0.95, unsheared relaxation of large overlaps, first step 0.2
  // (beyond the stability limit of the stiffest contacts): rejections, and
  // the state stays finite.
  SimulationSetup s = adaptive_setup(128, 0.95, 4.0, 1e-3, 0.2);
  s.params.shear_rate = 0;
  Engine e(s.params, s.state);
  e.advance_to(5);  // time 1
  EXPECT_GT(e.adaptive_state().rejected, 0);
  EXPECT_EQ(e.adaptive_state().dt_min_accepts, 0);
  EXPECT_EQ(e.time(), 5 * 0.2);
  for (int i = 0; i < e.state().size(); ++i) ASSERT_TRUE(std::isfinite(e.state().x[i]));
  // Force evaluations: two per attempt, accepted or not.
  EXPECT_EQ(e.force_evaluations(), 2 * (e.step_count() + e.adaptive_state().rejected));

  // Dilute and a tiny proposal: the controller grows it (by at most 2x a step).
  SimulationSetup d = adaptive_setup(64, 0.3, 4.0, 1e-3, 0.02);
  Engine g(d.params, d.state);
  g.set_adaptive_state({0, 0, 1e-5, 0, 0});
  g.step();
  EXPECT_LE(g.adaptive_state().dt, 2e-5 * (1 + 1e-12));
  g.advance_to(1);
  EXPECT_GT(g.adaptive_state().dt, 1e-3);
  EXPECT_LT(g.step_count(), 40);  // 1e-5 doubling to 0.02 takes ~11 steps
}

TEST(Adaptive, ScheduleTicksAreLandedExactly) {
  SimulationSetup s = adaptive_setup(128, 0.85, 4.0, 1e-3, 0.02);
  s.params.dt = 0.03;  // an awkward unit: 0.03 is not a binary fraction
  Engine e(s.params, s.state);
  std::int64_t prev_steps = 0;
  for (std::int64_t k : {1, 2, 3, 7, 8, 20, 33, 100}) {
    e.advance_to(k);
    ASSERT_EQ(e.tick(), k);
    ASSERT_EQ(e.time(), static_cast<double>(k) * 0.03) << "tick " << k;
    ASSERT_EQ(e.strain(), s.params.shear_rate * (static_cast<double>(k) * 0.03));
    ASSERT_GT(e.step_count(), prev_steps);
    prev_steps = e.step_count();
  }
  // step() never passes the next tick either.
  for (int k = 0; k < 50; ++k) {
    e.step();
    ASSERT_LE(e.time(), static_cast<double>(e.tick() + 1) * 0.03);
  }
}

TEST(Adaptive, ResumeThroughCheckpointIsBitwise) {
  const SimulationSetup s = adaptive_setup(128, 0.88, 4.0, 1e-3, 0.02);
  Scene sc = scene_for(128, 0.88, 4.0, true, 21);
  sc.physics.shear_rate = 1e-2;
  sc.integrator.method = Method::Adaptive;
  sc.integrator.dt = 0.02;
  sc.integrator.tolerance = 1e-3;
  sc.integrator.dt_min = 1e-6;
  sc.integrator.dt_max = 0.2;
  // The uninterrupted run passes tick 17 too: checkpoints sit on the schedule.
  Engine full(s.params, s.state);
  full.advance_to(17);
  full.advance_to(40);
  // Checkpoint halfway (mid-controller: a proposal other than dt, a list
  // built at a non-tick time), through the file format.
  Engine a(s.params, s.state);
  a.advance_to(17);
  const std::filesystem::path f =
      std::filesystem::temp_directory_path() / ("spheroshear_adaptive_" + std::to_string(getpid()) + ".bin");
  write_checkpoint(f.string(), make_checkpoint(a, to_toml(sc)));
  const Checkpoint cp = read_checkpoint(f.string());
  std::filesystem::remove(f);
  ASSERT_TRUE(cp.has_adaptive);
  EXPECT_EQ(cp.adaptive_dt, a.adaptive_state().dt);
  Engine b = engine_from_checkpoint(sc, cp, 2);
  EXPECT_EQ(b.tick(), 17);
  EXPECT_EQ(b.time(), a.time());
  b.advance_to(40);
  EXPECT_EQ(b.state().x, full.state().x);
  EXPECT_EQ(b.state().y, full.state().y);
  EXPECT_EQ(b.state().theta, full.state().theta);
  EXPECT_EQ(b.state().ux, full.state().ux);
  EXPECT_EQ(b.step_count(), full.step_count());
  EXPECT_EQ(b.adaptive_state().rejected, full.adaptive_state().rejected);
  EXPECT_EQ(b.adaptive_state().dt, full.adaptive_state().dt);
  EXPECT_EQ(b.time(), full.time());
}

TEST(Adaptive, BitwiseAcrossThreadCountsAndLaunchers) {
  std::vector<ParticleState> finals;
  std::vector<AdaptiveState> ctl;
  for (int threads : {0, 1, 2, 3}) {
    SimulationSetup s = adaptive_setup(200, 0.905, 4.0, 1e-3, 0.05, threads, 9);
    Engine e(s.params, s.state);
    e.advance_to(8);
    finals.push_back(e.state());
    ctl.push_back(e.adaptive_state());
  }
  EXPECT_GT(ctl[0].rejected, 0);  // the comparison covers rejections too
  for (std::size_t k = 1; k < finals.size(); ++k) {
    EXPECT_EQ(finals[k].x, finals[0].x) << k;
    EXPECT_EQ(finals[k].y, finals[0].y) << k;
    EXPECT_EQ(finals[k].theta, finals[0].theta) << k;
    EXPECT_EQ(ctl[k].dt, ctl[0].dt) << k;
    EXPECT_EQ(ctl[k].rejected, ctl[0].rejected) << k;
  }
}

TEST(Adaptive, SceneKeysAreValidated) {
  auto parse = [](const std::string& extra) {
    return parse_scene("[integrator]\n" + extra, "test.toml");
  };
  EXPECT_NO_THROW(parse("method = \"adaptive\"\ntolerance = 1e-4\ndt_min = 1e-5\ndt_max = 0.1\n"));
  auto message = [&](const std::string& extra) {
    try {
      parse(extra);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message("method = \"heun\"\ntolerance = 1e-4\n").find("integrator.tolerance"), std::string::npos);
  EXPECT_NE(message("method = \"adaptive\"\ntolerance = 0\n").find("integrator.tolerance"), std::string::npos);
  EXPECT_NE(message("method = \"adaptive\"\ndt_min = 0.5\ndt_max = 0.1\n").find("dt_min"), std::string::npos);
  EXPECT_NE(message("method = \"adaptive\"\ndt = 0.5\ndt_max = 0.1\n").find("integrator.dt"), std::string::npos);
  // The resolved scene carries the adaptive keys and parses back.
  const Scene s = parse("method = \"adaptive\"\ntolerance = 2e-4\n");
  const Scene back = parse_scene(to_toml(s), "resolved");
  EXPECT_EQ(back.integrator.method, Method::Adaptive);
  EXPECT_EQ(back.integrator.tolerance, 2e-4);
}
