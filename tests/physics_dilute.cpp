// The isolated-particle limit through the whole product: a dilute run
// (N = 64, packing 0.005, alpha = 4, shear_rate 1e-3) must report in
// summary.json the ensemble S2 and omega_over_rate of Jeffery-like rotation,
//   S2 = (1 - sqrt(1 - a^2)) / a,   <dtheta/dt> / rate = -sqrt(1 - a^2) / 2,
// with a = dI/I, within their standard errors (here: within 3 of them).
#include <gtest/gtest.h>

#include <cmath>

#include "cli_support.hpp"
#include "host/engine/model.hpp"

using namespace spheroshear::test;

TEST(Dilute, EnsembleNematicOrderAndRotationMatchIsolatedParticle) {
  const auto d = fresh_dir("dilute");
  const Result r = run_cli(
      "run --out out --quiet --threads 0 --set system.n=64 --set system.packing_fraction=0.005 "
      "--set system.asphericity=4 --set physics.shear_rate=1e-3 --set run.strain=160 "
      "--set run.discard_strain=0 --set run.checkpoint_every_strain=40 "
      "--set output.timeseries_every_strain=0.05 --set output.trajectory_every_strain=0",
      d);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto obs = read_json(d / "out" / "summary.json")["observables"];
  const double a = spheroshear::shape_constants(0.5, 4).dI_over_I;
  const double s2 = (1 - std::sqrt(1 - a * a)) / a, omega = -std::sqrt(1 - a * a) / 2;
  const double s2_mean = obs["S2"]["mean"], s2_err = obs["S2"]["error"];
  const double w_mean = obs["omega_over_rate"]["mean"], w_err = obs["omega_over_rate"]["error"];
  RecordProperty("S2", std::to_string(s2_mean) + " +- " + std::to_string(s2_err));
  RecordProperty("omega_over_rate", std::to_string(w_mean) + " +- " + std::to_string(w_err));
  std::printf("S2 = %.5f +- %.5f (isolated %.5f); omega/rate = %.5f +- %.5f (isolated %.5f)\n", s2_mean,
              s2_err, s2, w_mean, w_err, omega);
  EXPECT_GT(s2_err, 0);
  EXPECT_LT(s2_err, 0.05);
  EXPECT_NEAR(s2_mean, s2, 3 * s2_err);
  EXPECT_NEAR(w_mean, omega, 3 * w_err + 1e-4);
  EXPECT_NEAR(obs["theta2"]["mean"].get<double>(), 0, 3 * obs["theta2"]["error"].get<double>() + 1e-3);
}
