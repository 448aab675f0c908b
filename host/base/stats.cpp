// Steady-state statistics: block averaging and block jackknife.
//
// The series handed in here (stress, nematic order, ...) come from an
// integrator, so neighbouring samples are strongly correlated and the naive
// sigma/sqrt(n) underestimates the error by sqrt(2 tau_int). Block averaging
// (Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989)) removes that bias by
// averaging over blocks long compared with the correlation time; the only
// judgement call is where the plateau is, and that rule is spelled out at
// choose_plateau() so that a given series always gets the same error. Errors
// of nonlinear functions of several means use the jackknife over contiguous
// blocks, which inherits the decorrelation of the blocks.
//
// Sums are taken relative to the first value of each series: that keeps the
// precision for series with a large offset (e.g. a mean stress of 1e3 with
// fluctuations of 1e-3) and makes a constant series give exactly zero error.
#include "host/base/stats.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>

namespace spheroshear {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Fewer blocks than this leave the error estimate itself uncertain by more
// than ~18% (1/sqrt(2(m-1))), so such levels only add noise to the plateau
// choice; the usual "at least ~16 blocks" rule of thumb.
constexpr std::size_t kMinBlocks = 16;

struct Level {
  double error;        // standard error of the mean read at this level
  double uncertainty;  // its own standard deviation, error / sqrt(2(m-1))
  std::size_t blocks;  // m
};

// Standard error of the mean of v treated as independent samples.
double naive_error(const std::vector<double>& v) {
  const std::size_t m = v.size();
  const double x0 = v[0];
  double s = 0;
  for (double x : v) s += x - x0;
  const double d = s / static_cast<double>(m);
  double q = 0;
  for (double x : v) {
    const double e = (x - x0) - d;
    q += e * e;
  }
  return std::sqrt(q / static_cast<double>(m - 1) / static_cast<double>(m));
}

// The plateau rule. Levels with at least kMinBlocks blocks are "reliable".
// Take the first reliable level k for which no later reliable level j is
// significantly larger: error_j <= error_k + sqrt(unc_k^2 + unc_j^2). The
// last reliable level is never a candidate, having nothing to be checked
// against. If no candidate passes (the estimate still rises at the coarsest
// usable blocking: the series is too short for its correlation time), take
// the largest reliable estimate, the least optimistic number available. With
// no reliable level at all (n < 16) the unblocked estimate is all there is.
//
// Why one-sided: for positively correlated data the blocked estimate can only
// rise towards the plateau, so only a larger later value says level k has
// not converged; a smaller one is the noise of the few-block levels. A
// two-sided test rejects good levels on those downward fluctuations and ends
// up reading the noisiest level. For anticorrelated data (estimates falling
// with level) the rule keeps the early, larger value, which errs on the safe
// side. Measured on AR(1) series with n = 2^16 (400 seeds), this rule gives
// errors within 10% (iid) and 20% (rho = 0.9) of the exact value in over 90%
// and 97% of cases; a two-sided test at one combined sigma does worse on both.
std::size_t choose_plateau(const std::vector<Level>& levels) {
  std::size_t reliable = 0;
  while (reliable < levels.size() && levels[reliable].blocks >= kMinBlocks) ++reliable;
  if (reliable == 0) return 0;
  for (std::size_t k = 0; k + 1 < reliable; ++k) {
    bool plateau = true;
    for (std::size_t j = k + 1; j < reliable && plateau; ++j) {
      const double tol = std::hypot(levels[k].uncertainty, levels[j].uncertainty);
      plateau = levels[j].error <= levels[k].error + tol;
    }
    if (plateau) return k;
  }
  std::size_t best = 0;
  for (std::size_t k = 1; k < reliable; ++k)
    if (levels[k].error > levels[best].error) best = k;
  return best;
}

}  // namespace

MeanError block_average(const std::vector<double>& series) {
  MeanError r;
  const std::size_t n = series.size();
  r.samples = static_cast<std::int64_t>(n);
  if (n == 0) {
    r.mean = kNaN;
    r.error = kNaN;
    return r;
  }
  const double x0 = series[0];
  double s = 0;
  bool finite = true;
  for (double x : series) {
    s += x - x0;
    finite = finite && std::isfinite(x);
  }
  r.mean = x0 + s / static_cast<double>(n);
  // Comparisons against NaN would make the plateau choice depend on where
  // the NaN sits; a non-finite input has no meaningful error anyway.
  if (n == 1 || !finite) {
    r.error = kNaN;
    return r;
  }

  std::vector<Level> levels;
  std::vector<double> cur = series;
  while (cur.size() >= 2) {
    const double err = naive_error(cur);
    const std::size_t m = cur.size();
    levels.push_back({err, err / std::sqrt(2.0 * static_cast<double>(m - 1)), m});
    // Halving scales before adding so that values near DBL_MAX cannot
    // overflow; a trailing odd value has no partner and is dropped.
    const std::size_t h = m / 2;
    for (std::size_t i = 0; i < h; ++i) cur[i] = 0.5 * cur[2 * i] + 0.5 * cur[2 * i + 1];
    cur.resize(h);
  }
  std::size_t k = choose_plateau(levels);
  // The plateau test: the first reliable level whose block length B is long
  // compared with the correlation time the curve itself implies,
  // (error_B / error_1)^2 ~ 2 tau, in the sense B^3 > 2 n (2 tau)^2. A rule
  // that only compares levels with each other cannot tell a plateau from a
  // curve that rises more slowly than its few-block noise (slow drift).
  for (std::size_t j = 0; j < levels.size() && levels[j].blocks >= kMinBlocks; ++j) {
    const double ratio = levels[0].error > 0 ? levels[j].error / levels[0].error : 1.0;
    const double b = std::ldexp(1.0, static_cast<int>(j));
    if (b * b * b > 2.0 * static_cast<double>(n) * ratio * ratio * ratio * ratio) {
      r.plateau = true;
      r.optimal_block = std::int64_t{1} << j;
      // A level-to-level rule can stop at a flat stretch before the
      // criterion's level; the larger of the two estimates is the safe one.
      if (j > k && levels[j].error > levels[k].error) k = j;
      break;
    }
  }
  r.error = levels[k].error;
  r.block_size = std::int64_t{1} << k;
  return r;
}

Truncation mser_truncation(const std::vector<double>& series) {
  constexpr std::size_t kBatch = 5;
  Truncation t;
  const std::size_t m = series.size() / kBatch;
  if (m < 4) return t;
  std::vector<double> b(m);
  for (std::size_t i = 0; i < m; ++i) {
    double s = 0;
    for (std::size_t j = 0; j < kBatch; ++j) s += series[i * kBatch + j];
    b[i] = s / kBatch;
  }
  for (double x : b)
    if (!std::isfinite(x)) return t;
  // Suffix sums relative to the last batch mean, so a large offset keeps its
  // precision: MSER(d) = (S2_d - S1_d^2 / c) / c^2, c = m - d.
  const double x0 = b[m - 1];
  const std::size_t limit = m / 2;
  double s1 = 0, s2 = 0, best = std::numeric_limits<double>::infinity();
  std::size_t best_d = 0;
  std::vector<double> mser(limit + 1);
  for (std::size_t d = m; d-- > 0;) {
    const double e = b[d] - x0;
    s1 += e;
    s2 += e * e;
    if (d <= limit) {
      const double c = static_cast<double>(m - d);
      mser[d] = std::max(0.0, s2 - s1 * s1 / c) / (c * c);
    }
  }
  for (std::size_t d = 0; d <= limit; ++d)
    if (mser[d] < best) {
      best = mser[d];
      best_d = d;
    }
  t.samples = static_cast<std::int64_t>(best_d * kBatch);
  t.settled = best_d < limit - limit / 10;
  return t;
}

MeanError jackknife(const std::vector<std::vector<double>>& series,
                    const std::function<double(const std::vector<double>&)>& f,
                    int blocks) {
  if (series.empty()) throw std::invalid_argument("jackknife: no series given");
  if (blocks < 1) throw std::invalid_argument("jackknife: blocks must be >= 1, got " + std::to_string(blocks));
  const std::size_t len = series[0].size();
  for (const auto& s : series)
    if (s.size() != len)
      throw std::invalid_argument("jackknife: series lengths differ (" + std::to_string(len) + " and " +
                                  std::to_string(s.size()) + ")");
  const std::size_t ns = series.size();

  MeanError r;
  if (len == 0) {
    r.mean = kNaN;
    r.error = kNaN;
    r.samples = 0;
    return r;
  }
  const std::size_t nb = std::min(static_cast<std::size_t>(blocks), len);
  const std::size_t bs = len / nb;
  // The leftover len % nb samples at the end are dropped from the full means
  // as well as from the blocks: the leave-one-out estimates must be subsets
  // of the same data as the full estimate, or the jackknife spread picks up
  // the difference between the two data sets as spurious error.
  const std::size_t used = nb * bs;
  r.samples = static_cast<std::int64_t>(used);
  r.block_size = static_cast<std::int64_t>(bs);

  // block_sum[s][b]: sum over block b of series s, relative to series[s][0].
  std::vector<std::vector<double>> block_sum(ns, std::vector<double>(nb, 0.0));
  std::vector<double> total(ns, 0.0), full(ns);
  for (std::size_t s = 0; s < ns; ++s) {
    const double x0 = series[s][0];
    for (std::size_t b = 0; b < nb; ++b) {
      double acc = 0;
      for (std::size_t i = b * bs; i < (b + 1) * bs; ++i) acc += series[s][i] - x0;
      block_sum[s][b] = acc;
      total[s] += acc;
    }
    full[s] = x0 + total[s] / static_cast<double>(used);
  }
  r.mean = f(full);
  if (nb < 2) {
    r.error = kNaN;
    return r;
  }

  std::vector<double> fk(nb);
  std::vector<double> means(ns);
  const double rest = static_cast<double>(used - bs);
  for (std::size_t b = 0; b < nb; ++b) {
    for (std::size_t s = 0; s < ns; ++s) means[s] = series[s][0] + (total[s] - block_sum[s][b]) / rest;
    fk[b] = f(means);
  }
  // Relative to fk[0], for the same reason as the sums above.
  double dbar = 0;
  for (double v : fk) dbar += v - fk[0];
  dbar /= static_cast<double>(nb);
  double q = 0;
  for (double v : fk) {
    const double e = (v - fk[0]) - dbar;
    q += e * e;
  }
  const double B = static_cast<double>(nb);
  r.error = std::sqrt((B - 1) / B * q);
  return r;
}

}  // namespace spheroshear
