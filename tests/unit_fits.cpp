// Correlation-length fits on synthetic cuts of known length: a monotone
// exponential decay (fitted directly; the peak envelope of its noise gives no
// length), a decaying oscillation (fitted by its peaks), pure noise and a
// decay longer than the cut (no length, with a note).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <numbers>
#include <random>

#include "host/analysis/analysis.hpp"

using namespace spheroshear;

namespace {

constexpr double kH = 0.1;     // sample spacing, as the analysis' bin width
constexpr double kW = 0.5;     // window width: the noise is correlated over it
constexpr double kRMin = 0.25; // w / 2, clear of the self term
constexpr int kHood = 5;       // +-0.5 in samples, as the analysis uses

struct Cut {
  std::vector<double> r, c, e;
};

// f(r) at r = 0, h, ..., 25 plus noise of standard deviation sigma that is
// the mean of kW / kH independent normals, as the windowed sums of the
// analysis are. Box-Muller on mt19937_64, whose output the standard fixes.
Cut synthetic(const std::function<double(double)>& f, double sigma, std::uint64_t seed) {
  std::mt19937_64 gen(seed);
  auto uniform = [&] { return (static_cast<double>(gen() >> 11) + 0.5) * 0x1.0p-53; };
  auto normal = [&] { return std::sqrt(-2 * std::log(uniform())) * std::cos(2 * std::numbers::pi * uniform()); };
  const int n = 251, m = static_cast<int>(std::lround(kW / kH));
  std::vector<double> z(n + m);
  for (double& v : z) v = normal();
  Cut cut;
  for (int k = 0; k < n; ++k) {
    double s = 0;
    for (int d = 0; d < m; ++d) s += z[k + d];
    cut.r.push_back(k * kH);
    cut.c.push_back(f(k * kH) + sigma * s / std::sqrt(static_cast<double>(m)));
    cut.e.push_back(sigma);
  }
  return cut;
}

CorrelationLength fit(const Cut& cut) { return fit_correlation_length(cut.r, cut.c, cut.e, kRMin, kHood, kW); }

// The method the analysis used before the oscillation test: the peak
// envelope, whatever the curve.
ExpFit old_peak_fit(const Cut& cut) {
  std::vector<double> r, c, e;
  for (std::size_t k : envelope_peaks(cut.r, cut.c, cut.e, kRMin, kHood)) {
    r.push_back(cut.r[k]);
    c.push_back(cut.c[k]);
    e.push_back(cut.e[k]);
  }
  return fit_exponential(r, c, e);
}

// What the fitters must achieve on these cuts: a length, within twice its
// error and within 15% of the truth.
bool recovers(const ExpFit& f, double xi) {
  return f.ok && std::abs(f.xi - xi) < 2 * f.xi_err && std::abs(f.xi - xi) < 0.15 * xi;
}

}  // namespace

// Ten noisy realisations of each curve. A fit within twice its error fails
// by chance about once in twenty, so the fitters must recover xi in at least
// 8 of 10 and be unbiased on average. On the monotone decays the old peak
// method recovers it in at most 2 of 10: for a short xi it finds too few
// peaks or gives an error as large as half the value or more, for a long
// one its noise peaks stand above the curve and the fit comes out too long.
constexpr int kSeeds = 10;

TEST(Fits, MonotoneDecayIsFittedDirectly) {
  for (const double xi : {1.3, 5.0}) {
    int recovered = 0, old_recovered = 0, old_failed = 0, old_fits = 0;
    double mean = 0, old_mean = 0;
    for (int s = 0; s < kSeeds; ++s) {
      const std::uint64_t seed = 100 * static_cast<std::uint64_t>(xi * 10) + s;
      const Cut cut = synthetic([xi](double r) { return std::exp(-r / xi); }, 0.01, seed);
      const CorrelationLength len = fit(cut);
      const ExpFit old = old_peak_fit(cut);
      std::printf("xi %.1f seed %d: direct %.3f +- %.3f chi2_red %.2f points %zu range %.1f..%.1f | "
                  "old peaks: %s %.3g +- %.3g (%d peaks)\n",
                  xi, static_cast<int>(seed), len.fit.xi, len.fit.xi_err, len.fit.chi2_red, len.points.size(),
                  len.r_first, len.r_last, old.ok ? "ok" : "no fit", old.xi, old.xi_err, old.points);
      EXPECT_EQ(len.minima, 0) << "seed " << seed;
      EXPECT_EQ(len.method, "direct");
      ASSERT_TRUE(len.fit.ok) << len.fit.note;
      recovered += recovers(len.fit, xi);
      old_recovered += recovers(old, xi);
      old_failed += !old.ok;
      if (old.ok) {
        ++old_fits;
        old_mean += old.xi;
      }
      if (xi < 2) {
        EXPECT_TRUE(!old.ok || old.xi_err > 0.5 * old.xi) << old.xi << " +- " << old.xi_err;
      }
      mean += len.fit.xi / kSeeds;
      EXPECT_LT(len.fit.xi_err, 0.1 * xi);
      EXPECT_LT(len.fit.chi2_red, 3.0);
      // The range: from the first sample clear of the self term, samples one
      // window apart, all above twice their error, up to the first sample
      // below it; the truth reaches it at ln(1 / 0.02) xi.
      EXPECT_NEAR(len.r_first, 0.3, 1e-9);
      for (std::size_t q = 1; q < len.points.size(); ++q)
        EXPECT_NEAR(cut.r[len.points[q]] - cut.r[len.points[q - 1]], kW, 1e-9);
      std::size_t k = len.points.front();
      while (k < cut.c.size() && cut.c[k] > 2 * cut.e[k]) ++k;
      ASSERT_LT(k, cut.c.size());
      EXPECT_GT(cut.r[k], len.r_last);
      EXPECT_LE(cut.r[k], len.r_last + kW + 1e-9);
      EXPECT_NEAR(len.r_last, xi * std::log(50.0), xi);
    }
    if (old_fits) old_mean /= old_fits;
    std::printf("xi %.1f: direct mean %.3f, recovered %d/%d; old peaks recovered %d/%d, no fit %d/%d, mean of "
                "its fits %.3g\n",
                xi, mean, recovered, kSeeds, old_recovered, kSeeds, old_failed, kSeeds, old_mean);
    EXPECT_GE(recovered, 8);
    EXPECT_NEAR(mean, xi, 0.05 * xi);
    EXPECT_LE(old_recovered, 2);
    if (xi > 2) {
      EXPECT_GT(old_mean, 1.15 * xi);
    }
  }
}

TEST(Fits, OscillationIsFittedByItsPeaks) {
  const double xi = 4.0, lambda = 1.0;
  int recovered = 0;
  double mean = 0;
  for (int s = 0; s < kSeeds; ++s) {
    const std::uint64_t seed = 400 + s;
    const Cut cut = synthetic(
        [&](double r) { return std::exp(-r / xi) * std::cos(2 * std::numbers::pi * r / lambda); }, 0.01, seed);
    const CorrelationLength len = fit(cut);
    std::printf("oscillation xi %.1f seed %d: %s %.3f +- %.3f chi2_red %.2f minima %d points %zu range %.1f..%.1f\n",
                xi, static_cast<int>(seed), len.method.c_str(), len.fit.xi, len.fit.xi_err, len.fit.chi2_red,
                len.minima, len.points.size(), len.r_first, len.r_last);
    EXPECT_GE(len.minima, 2);
    EXPECT_EQ(len.method, "peaks");
    ASSERT_TRUE(len.fit.ok) << len.fit.note;
    recovered += recovers(len.fit, xi);
    mean += len.fit.xi / kSeeds;
    // The peaks sit at the maxima of the cosine, one per period.
    for (std::size_t p : len.points) EXPECT_NEAR(cut.r[p] / lambda, std::round(cut.r[p] / lambda), 0.15);
    EXPECT_NEAR(len.r_first, lambda, 0.15);
    EXPECT_GE(len.points.size(), 8u);
  }
  std::printf("oscillation: peaks mean %.3f, recovered %d/%d\n", mean, recovered, kSeeds);
  EXPECT_GE(recovered, 8);
  EXPECT_NEAR(mean, xi, 0.05 * xi);
}

TEST(Fits, NoiseAndUnresolvedDecaysGiveNoLength) {
  for (std::uint64_t seed : {31u, 32u, 33u, 34u, 35u}) {
    const CorrelationLength len = fit(synthetic([](double) { return 0.0; }, 0.01, seed));
    std::printf("noise seed %d: %s minima %d points %zu: %s\n", static_cast<int>(seed), len.method.c_str(),
                len.minima, len.points.size(), len.fit.note.c_str());
    EXPECT_FALSE(len.fit.ok) << len.fit.xi << " +- " << len.fit.xi_err;
    EXPECT_EQ(len.fit.note.rfind("no length can be fitted: ", 0), 0u) << len.fit.note;
  }
  // A decay much longer than the cut: the curve never reaches the noise, and
  // the fit would extrapolate beyond its range.
  const CorrelationLength far = fit(synthetic([](double r) { return std::exp(-r / 200.0); }, 0.01, 41));
  std::printf("xi 200: %s points %zu: %s\n", far.method.c_str(), far.points.size(), far.fit.note.c_str());
  EXPECT_EQ(far.method, "direct");
  EXPECT_FALSE(far.fit.ok);
  EXPECT_EQ(far.fit.note.rfind("no length can be fitted: ", 0), 0u) << far.fit.note;
}

TEST(Fits, OscillationTestCountsMinimaBeyondTheirErrors) {
  // Two shells and a dip between them, 100 errors deep: one minimum; the same
  // dip within its errors: none.
  std::vector<double> r, deep, shallow, e;
  for (int k = 0; k <= 40; ++k) {
    const double x = 0.1 * k;
    r.push_back(x);
    const double bump = std::exp(-std::pow((x - 1) / 0.3, 2)) + std::exp(-std::pow((x - 3) / 0.3, 2));
    deep.push_back(0.1 + bump);
    shallow.push_back(0.1 + 0.01 * bump);
    e.push_back(0.01);
  }
  EXPECT_EQ(oscillation_test(r, deep, e, 0.25).minima, 1);
  EXPECT_EQ(oscillation_test(r, shallow, e, 0.25).minima, 0);
  // Without errors every turn counts.
  EXPECT_EQ(oscillation_test(r, shallow, {}, 0.25).minima, 1);
  // A contact shell, a dip below zero and the decay back to zero: one
  // oscillation, by its sign; a monotone decay has none.
  std::vector<double> dip, decay;
  for (double x : r) {
    const double shell = 2 * std::exp(-std::pow((x - 1) / 0.2, 2));
    const double hole = 0.5 * std::exp(-std::pow((x - 1.6) / 0.3, 2));
    dip.push_back(x < 0.8 ? -1.0 : shell - hole);
    decay.push_back(std::exp(-x));
  }
  EXPECT_EQ(oscillation_test(r, dip, e, 0.25).minima, 1);
  EXPECT_EQ(oscillation_test(r, decay, e, 0.25).minima, 0);
  EXPECT_EQ(oscillation_test(r, decay, {}, 0.25).minima, 0);
  // A core, one shell and a plain decay behind it: no minimum, but no
  // monotone decay from r_min either.
  std::vector<double> core;
  for (double x : r) core.push_back(x < 0.8 ? -1.0 : 2 * std::exp(-std::pow((x - 1) / 0.2, 2)));
  const Oscillation cs = oscillation_test(r, core, e, 0.25);
  EXPECT_EQ(cs.minima, 0);
  EXPECT_TRUE(cs.rises_first);
  EXPECT_FALSE(oscillation_test(r, decay, e, 0.25).rises_first);
  const CorrelationLength shell = fit_correlation_length(r, core, e, 0.25, 5, 0.1);
  EXPECT_EQ(shell.method, "peaks");
  EXPECT_FALSE(shell.fit.ok);
  EXPECT_NE(shell.fit.note.find("single significant shell"), std::string::npos) << shell.fit.note;
  const CorrelationLength one = fit_correlation_length(r, deep, e, 0.25, 5, 0.1);
  EXPECT_EQ(one.method, "peaks");
  EXPECT_FALSE(one.fit.ok);
  EXPECT_NE(one.fit.note.find("one significant oscillation"), std::string::npos) << one.fit.note;
}
