// Block averaging and jackknife against series whose true error is known.
//
// iid Gaussian and AR(1) series have closed-form standard errors of the
// mean, so the estimators are checked against the truth rather than against
// themselves. The series are seeded, so each check is deterministic; the
// tolerances are about twice the scatter of the estimators seen over many
// seeds, so a systematic error (wrong plateau, a missing sqrt((B-1)/B), a
// naive error on correlated data) fails while noise does not.
#include "host/base/stats.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

namespace spheroshear {
namespace {

constexpr std::size_t kN = std::size_t{1} << 16;

std::vector<double> gaussian(std::size_t n, double mean, double sigma, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(mean, sigma);
  std::vector<double> v(n);
  for (double& x : v) x = g(rng);
  return v;
}

// Stationary AR(1) with unit marginal variance: x' = rho x + sqrt(1-rho^2) e.
std::vector<double> ar1(std::size_t n, double rho, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> v(n);
  double x = g(rng);
  for (double& out : v) {
    out = x;
    x = rho * x + std::sqrt(1 - rho * rho) * g(rng);
  }
  return v;
}

double ar1_error(std::size_t n, double rho) {
  return std::sqrt((1 + rho) / (1 - rho) / static_cast<double>(n));
}

double plain_mean(const std::vector<double>& v, std::size_t n) {
  double s = 0;
  for (std::size_t i = 0; i < n; ++i) s += v[i];
  return s / static_cast<double>(n);
}

double naive_error(const std::vector<double>& v) {
  const double m = plain_mean(v, v.size());
  double q = 0;
  for (double x : v) q += (x - m) * (x - m);
  const double n = static_cast<double>(v.size());
  return std::sqrt(q / (n - 1) / n);
}

bool is_power_of_two(std::int64_t b) { return b > 0 && (b & (b - 1)) == 0; }

TEST(BlockAverage, EmptySeries) {
  const MeanError r = block_average({});
  EXPECT_TRUE(std::isnan(r.mean));
  EXPECT_TRUE(std::isnan(r.error));
  EXPECT_EQ(r.samples, 0);
}

TEST(BlockAverage, OneSample) {
  const MeanError r = block_average({2.5});
  EXPECT_EQ(r.mean, 2.5);
  EXPECT_TRUE(std::isnan(r.error));
  EXPECT_EQ(r.samples, 1);
}

TEST(BlockAverage, TwoSamples) {
  const MeanError r = block_average({1.0, 4.0});
  EXPECT_DOUBLE_EQ(r.mean, 2.5);
  EXPECT_DOUBLE_EQ(r.error, 1.5);  // sd |a-b|/sqrt2 over sqrt2
  EXPECT_EQ(r.block_size, 1);
}

TEST(BlockAverage, ConstantSeriesHasExactlyZeroError) {
  for (std::size_t n : {2u, 3u, 17u, 1000u, 4097u}) {
    SCOPED_TRACE(n);
    const MeanError r = block_average(std::vector<double>(n, 0.1));
    EXPECT_EQ(r.mean, 0.1);
    EXPECT_EQ(r.error, 0.0);
    EXPECT_EQ(r.samples, static_cast<std::int64_t>(n));
  }
}

TEST(BlockAverage, ShortSeriesFallsBackToNaiveError) {
  const std::vector<double> v = gaussian(10, 0, 1, 3);
  const MeanError r = block_average(v);
  EXPECT_NEAR(r.error, naive_error(v), 1e-14);
  EXPECT_EQ(r.block_size, 1);
}

TEST(BlockAverage, MeanUsesEverySampleOfAnOddSeries) {
  std::vector<double> v = gaussian(1001, 0, 1, 4);
  v.back() = 1000.0;  // dropped by the first halving, but not from the mean
  const MeanError r = block_average(v);
  EXPECT_NEAR(r.mean, plain_mean(v, v.size()), 1e-12);
  EXPECT_EQ(r.samples, 1001);
}

TEST(BlockAverage, IidGaussianMatchesSigmaOverSqrtN) {
  const double sigma = 2.0;
  const std::vector<double> v = gaussian(kN, 5.0, sigma, 20240601);
  const MeanError r = block_average(v);
  const double expect = sigma / std::sqrt(static_cast<double>(kN));
  EXPECT_NEAR(r.error / expect, 1.0, 0.10) << "error " << r.error << " block " << r.block_size;
  EXPECT_NEAR(r.mean, 5.0, 5 * expect);
  EXPECT_EQ(r.samples, static_cast<std::int64_t>(kN));
  EXPECT_TRUE(is_power_of_two(r.block_size));
}

TEST(BlockAverage, Ar1MatchesAnalyticErrorAndBeatsNaive) {
  const double rho = 0.9;
  const std::vector<double> v = ar1(kN, rho, 777);
  const MeanError r = block_average(v);
  const double expect = ar1_error(kN, rho);  // sigma = 1
  EXPECT_NEAR(r.error / expect, 1.0, 0.20) << "error " << r.error << " block " << r.block_size;
  // The naive error is low by sqrt((1+rho)/(1-rho)) = 4.4 here.
  EXPECT_GT(r.error, 3.0 * naive_error(v));
  // tau ~ 10 steps: the plateau cannot be read before blocks of ~64.
  EXPECT_GE(r.block_size, 64);
  EXPECT_TRUE(is_power_of_two(r.block_size));
}

TEST(BlockAverage, StronglyCorrelatedSeriesStillCloseToAnalytic) {
  const double rho = 0.99;
  const std::vector<double> v = ar1(kN, rho, 4242);
  const MeanError r = block_average(v);
  EXPECT_NEAR(r.error / ar1_error(kN, rho), 1.0, 0.30) << "block " << r.block_size;
}

TEST(BlockAverage, LargeOffsetDoesNotCostPrecision) {
  std::vector<double> v = ar1(kN, 0.5, 9);
  const MeanError base = block_average(v);
  for (double& x : v) x = x * 1e-3 + 1e6;
  const MeanError shifted = block_average(v);
  EXPECT_NEAR(shifted.error / (base.error * 1e-3), 1.0, 1e-6);
  EXPECT_EQ(shifted.block_size, base.block_size);
}

TEST(BlockAverage, NonFiniteInputGivesNaNError) {
  std::vector<double> v = gaussian(1000, 0, 1, 5);
  v[500] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(block_average(v).error));
  v[500] = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(std::isnan(block_average(v).error));
}

TEST(BlockAverage, Deterministic) {
  const std::vector<double> v = ar1(kN, 0.9, 31);
  const MeanError a = block_average(v), b = block_average(v);
  EXPECT_EQ(a.error, b.error);
  EXPECT_EQ(a.block_size, b.block_size);
}

const auto identity = [](const std::vector<double>& m) { return m[0]; };

TEST(Jackknife, OfTheMeanIsTheErrorOfTheBlockMeans) {
  const std::vector<double> v = ar1(kN, 0.9, 101);
  const int B = 32;
  const MeanError r = jackknife({v}, identity, B);
  const std::size_t bs = kN / B;
  EXPECT_EQ(r.samples, static_cast<std::int64_t>(kN));
  EXPECT_EQ(r.block_size, static_cast<std::int64_t>(bs));
  std::vector<double> block_means(B);
  for (int b = 0; b < B; ++b) {
    double s = 0;
    for (std::size_t i = 0; i < bs; ++i) s += v[static_cast<std::size_t>(b) * bs + i];
    block_means[static_cast<std::size_t>(b)] = s / static_cast<double>(bs);
  }
  EXPECT_NEAR(r.error / naive_error(block_means), 1.0, 1e-9);
  EXPECT_NEAR(r.mean, plain_mean(v, kN), 1e-12);
  // Both see blocks far longer than tau, so they measure the same thing; 32
  // blocks leave the jackknife ~13% uncertain, hence the wide margin.
  EXPECT_NEAR(r.error / block_average(v).error, 1.0, 0.35);
  EXPECT_NEAR(r.error / ar1_error(kN, 0.9), 1.0, 0.35);
}

TEST(Jackknife, LeftoverSamplesAreDroppedFromMeanToo) {
  const std::vector<double> v = gaussian(1000, 0, 1, 6);
  const MeanError r = jackknife({v}, identity, 32);  // 31 per block, 992 used
  EXPECT_EQ(r.samples, 992);
  EXPECT_EQ(r.block_size, 31);
  EXPECT_NEAR(r.mean, plain_mean(v, 992), 1e-12);
}

TEST(Jackknife, NormOfTwoMeansMatchesDeltaMethod) {
  // f = |(<a>, <b>)| at (3, 4): gradient (0.6, 0.8), so with independent
  // unit-variance series the delta method gives 1/sqrt(n).
  const std::vector<double> a = gaussian(kN, 3, 1, 11), b = gaussian(kN, 4, 1, 12);
  const auto norm = [](const std::vector<double>& m) { return std::hypot(m[0], m[1]); };
  const double delta = 1 / std::sqrt(static_cast<double>(kN));
  const MeanError r = jackknife({a, b}, norm, 256);
  EXPECT_NEAR(r.error / delta, 1.0, 0.15);
  EXPECT_NEAR(r.mean, 5.0, 4 * delta);
  EXPECT_NEAR(r.mean, std::hypot(plain_mean(a, kN), plain_mean(b, kN)), 1e-12);
}

TEST(Jackknife, NormOfCorrelatedSeriesSeesTheCorrelation) {
  // Same f on AR(1) fluctuations: the delta-method error grows by
  // sqrt((1+rho)/(1-rho)); 32 blocks of 2048 are far longer than tau.
  const double rho = 0.9;
  std::vector<double> a = ar1(kN, rho, 13), b = ar1(kN, rho, 14);
  for (double& x : a) x += 3;
  for (double& x : b) x += 4;
  const auto norm = [](const std::vector<double>& m) { return std::hypot(m[0], m[1]); };
  const MeanError r = jackknife({a, b}, norm);
  EXPECT_NEAR(r.error / ar1_error(kN, rho), 1.0, 0.35);
}

TEST(Jackknife, EdgeCases) {
  const MeanError empty = jackknife({std::vector<double>{}}, identity);
  EXPECT_TRUE(std::isnan(empty.mean));
  EXPECT_TRUE(std::isnan(empty.error));
  EXPECT_EQ(empty.samples, 0);

  const MeanError one = jackknife({{7.0}}, identity);
  EXPECT_EQ(one.mean, 7.0);
  EXPECT_TRUE(std::isnan(one.error));

  // Fewer samples than blocks: one sample per block, i.e. the naive error.
  const std::vector<double> five = {1, 2, 4, 8, 16};
  const MeanError r = jackknife({five}, identity, 32);
  EXPECT_EQ(r.samples, 5);
  EXPECT_EQ(r.block_size, 1);
  EXPECT_NEAR(r.error, naive_error(five), 1e-12);

  EXPECT_EQ(jackknife({std::vector<double>(100, 0.3)}, identity).error, 0.0);

  EXPECT_THROW(jackknife({{1.0, 2.0}, {1.0}}, identity), std::invalid_argument);
  EXPECT_THROW(jackknife({}, identity), std::invalid_argument);
  EXPECT_THROW(jackknife({{1.0, 2.0}}, identity, 0), std::invalid_argument);
}

// The exact variance of the mean of n samples of the unit AR(1) process,
// finite-n terms included (they matter when n is only a few tau).
double ar1_error_exact(std::size_t n, double rho) {
  const double m = static_cast<double>(n);
  const double v = (1 + rho) / (1 - rho) - 2 * rho * (1 - std::pow(rho, m)) / (m * (1 - rho) * (1 - rho));
  return std::sqrt(v / m);
}

TEST(BlockAverage, PlateauIsFoundWhereTheSeriesIsLongEnough) {
  // tau_int ~ 10 (rho 0.9) and ~ 100 (rho 0.99) against n = 65,536: the
  // criterion B^3 > 2 n (2 tau)^2 is met at B = 512 and 2048.
  const MeanError a = block_average(ar1(kN, 0.9, 777));
  EXPECT_TRUE(a.plateau);
  EXPECT_EQ(a.optimal_block, 512);
  const MeanError b = block_average(ar1(kN, 0.99, 4242));
  EXPECT_TRUE(b.plateau);
  EXPECT_EQ(b.optimal_block, 2048);
  // Uncorrelated data: (2 tau)^2 = 1, B^3 > 2 n at B = 64.
  EXPECT_EQ(block_average(gaussian(kN, 0, 1, 5)).optimal_block, 64);
}

// Slow drift: a correlation time of ~2,000 samples in a series of 16,384 (an
// orientation that wanders over strains of ~10 in a run of ~80). The
// level-to-level rule reads its error at the coarsest level with 16 blocks
// and finds it flat within the noise of so few blocks: it quotes an error
// well below the truth as if it were converged. The plateau test says that
// no plateau is reached, for every seed.
TEST(BlockAverage, SlowDriftIsReportedAsNoPlateau) {
  const std::size_t n = std::size_t{1} << 14;
  const double rho = 0.999;
  const double truth = ar1_error_exact(n, rho);
  int low = 0;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    const MeanError r = block_average(ar1(n, rho, seed));
    EXPECT_FALSE(r.plateau) << "seed " << seed << ": error " << r.error << " block " << r.block_size;
    EXPECT_EQ(r.optimal_block, 0);
    if (r.error < 0.75 * truth) ++low;
  }
  // What the flag protects against: the error that would have been quoted.
  EXPECT_GE(low, 6) << "truth " << truth;
}

TEST(BlockAverage, TooShortForAnyPlateauTest) {
  const MeanError r = block_average(gaussian(12, 0, 1, 9));  // fewer than 16 blocks at every level
  EXPECT_FALSE(r.plateau);
  EXPECT_TRUE(std::isfinite(r.error));
}

TEST(Mser, FindsTheEndOfAnExponentialTransient) {
  // A transient of 5 sigma decaying over 300 samples, on AR(1) noise.
  std::vector<double> v = ar1(10000, 0.5, 31);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] += 5.0 * std::exp(-static_cast<double>(i) / 300.0);
  const Truncation t = mser_truncation(v);
  EXPECT_TRUE(t.settled);
  EXPECT_EQ(t.samples % 5, 0);
  // What is left of the transient biases the mean of the rest by
  // 1500 exp(-d/300) / (n - d): below two of its standard errors
  // (sqrt(3 / (n - d)) for rho = 0.5), while no more than needed is lost.
  const double d = static_cast<double>(t.samples), rest = 10000.0 - d;
  EXPECT_LT(1500.0 * std::exp(-d / 300.0) / rest, 2.0 * std::sqrt(3.0 / rest)) << "d " << d;
  EXPECT_LE(t.samples, 2000);
  // Without truncation the bias would be 15 standard errors.
  EXPECT_GT(1500.0 / 10000.0, 8.0 * std::sqrt(3.0 / 10000.0));
}

TEST(Mser, StationarySeriesKeepsAlmostEverything) {
  const Truncation t = mser_truncation(ar1(10000, 0.9, 32));
  EXPECT_TRUE(t.settled);
  EXPECT_LE(t.samples, 2500);
}

TEST(Mser, DriftToTheEndIsNotSettled) {
  // A steady rise throughout: every later start has a smaller spread.
  std::vector<double> v = gaussian(10000, 0, 0.1, 33);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] += 1e-4 * static_cast<double>(i);
  const Truncation t = mser_truncation(v);
  EXPECT_FALSE(t.settled);
  EXPECT_GE(t.samples, 4500);
}

TEST(Mser, LargeOffsetAndEdgeCases) {
  std::vector<double> v = ar1(10000, 0.5, 34);
  std::vector<double> shifted = v;
  for (double& x : shifted) x += 1e6;
  EXPECT_EQ(mser_truncation(v).samples, mser_truncation(shifted).samples);
  EXPECT_EQ(mser_truncation({1, 2, 3}).samples, 0);
  EXPECT_FALSE(mser_truncation({1, 2, 3}).settled);
  v[100] = std::nan("");
  EXPECT_FALSE(mser_truncation(v).settled);
}

}  // namespace
}  // namespace spheroshear
