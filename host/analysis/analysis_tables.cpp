// Tables, files and fits of the analysis: tidy CSV output, summary.json,
// strain-window averages of the timeseries, and the correlation lengths of
// correlation cuts: exponential fits to the peak envelope of a cut that
// oscillates (the seed's method), or to the cut itself where it decays
// monotonically, whose local maxima are only noise.
//
// The peak fit is log-linear, ln C = ln A - r / xi, solved from centred
// normal equations; the direct fit is nonlinear in C (near the noise level
// ln C is biased), by Levenberg-Marquardt on two parameters. Both use
// fixed-size Eigen matrices.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "host/analysis/analysis.hpp"
#include "host/base/errors.hpp"
#include "host/base/files.hpp"
#include "host/base/stats.hpp"

namespace spheroshear {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

const Table::Column& Table::col(const std::string& name) const {
  for (const Column& c : columns)
    if (c.name == name) return c;
  throw std::out_of_range("table has no column " + name);
}

std::size_t Table::rows() const {
  if (columns.empty()) return 0;
  return columns[0].is_text ? columns[0].text.size() : columns[0].num.size();
}

std::string Table::to_csv() const {
  std::string out;
  for (std::size_t c = 0; c < columns.size(); ++c) out += (c ? "," : "") + columns[c].name;
  out += '\n';
  char buf[32];
  for (std::size_t r = 0; r < rows(); ++r) {
    for (std::size_t c = 0; c < columns.size(); ++c) {
      if (c) out += ',';
      if (columns[c].is_text) {
        out += columns[c].text[r];
      } else if (std::isnan(columns[c].num[r])) {
        out += "nan";
      } else {
        std::snprintf(buf, sizeof buf, "%.17g", columns[c].num[r]);
        out += buf;
      }
    }
    out += '\n';
  }
  return out;
}

std::vector<std::string> write_results(const AnalysisResults& results, const std::string& dir_s) {
  const std::filesystem::path dir = dir_s;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw IoError("cannot create " + dir.string() + ": " + ec.message());
  std::vector<std::string> files;
  nlohmann::ordered_json summary = results.summary;
  for (const auto& [name, table] : results.tables) {
    const std::filesystem::path p = dir / (name + ".csv");
    write_text_atomic(p, table.to_csv());
    files.push_back(p.string());
    summary["files"][name] = name + ".csv";
  }
  const std::filesystem::path p = dir / "summary.json";
  write_text_atomic(p, summary.dump(2) + "\n");
  files.push_back(p.string());
  return files;
}

Table strain_window_table(const std::vector<std::string>& names, const std::vector<std::vector<double>>& cols,
                          double dgamma, const std::vector<std::string>& wanted) {
  if (!(dgamma > 0)) throw InputError("strain window must be positive");
  auto index = [&](const std::string& n) -> std::ptrdiff_t {
    const auto it = std::find(names.begin(), names.end(), n);
    return it == names.end() ? -1 : it - names.begin();
  };
  const std::ptrdiff_t is = index("strain");
  if (is < 0) throw InputError("timeseries has no strain column");
  const std::vector<double>& strain = cols[is];
  std::vector<std::ptrdiff_t> use;
  for (const std::string& w : wanted)
    if (index(w) >= 0) use.push_back(index(w));
  // Windows [k dgamma, (k+1) dgamma) in order of strain; rows are sampled in
  // increasing strain, so each window is one contiguous run. The run's last
  // sample sits on a window boundary when the run length is a multiple of
  // dgamma: it closes the window before instead of opening one past the end
  // of the run. A last window the run does not fill ends at its last sample.
  Table t;
  std::vector<double> g0, g1, samples;
  std::vector<std::vector<double>> mean(use.size()), err(use.size());
  std::size_t i = 0;
  while (i < strain.size()) {
    const double k = std::floor(strain[i] / dgamma + 1e-9);
    std::size_t j = i;
    while (j < strain.size() && std::floor(strain[j] / dgamma + 1e-9) == k) ++j;
    if (j + 1 == strain.size() && std::floor(strain[j] / dgamma + 1e-9) == k + 1 &&
        std::fabs(strain[j] - (k + 1) * dgamma) <= 1e-9 * std::max(1.0, strain[j]))
      ++j;
    g0.push_back(k * dgamma);
    g1.push_back(std::min((k + 1) * dgamma, j == strain.size() ? strain[j - 1] : (k + 1) * dgamma));
    samples.push_back(static_cast<double>(j - i));
    for (std::size_t u = 0; u < use.size(); ++u) {
      std::vector<double> v;
      for (std::size_t r = i; r < j; ++r)
        if (std::isfinite(cols[use[u]][r])) v.push_back(cols[use[u]][r]);
      const MeanError m = block_average(v);
      mean[u].push_back(m.mean);
      err[u].push_back(m.error);
    }
    i = j;
  }
  auto num = [](std::string n, std::vector<double> v) {
    Table::Column c;
    c.name = std::move(n);
    c.num = std::move(v);
    return c;
  };
  t.columns = {num("gamma0", g0), num("gamma1", g1), num("samples", samples)};
  for (std::size_t u = 0; u < use.size(); ++u) {
    t.columns.push_back(num(names[use[u]], mean[u]));
    t.columns.push_back(num(names[use[u]] + "_err", err[u]));
  }
  return t;
}

ExpFit fit_exponential(const std::vector<double>& r, const std::vector<double>& c, const std::vector<double>& err) {
  ExpFit fit;
  std::vector<double> x, y, s;
  bool weighted = true;
  for (std::size_t k = 0; k < r.size(); ++k) {
    if (!(c[k] > 0) || !std::isfinite(r[k])) continue;
    x.push_back(r[k]);
    y.push_back(std::log(c[k]));
    const double e = k < err.size() ? err[k] / c[k] : kNaN;  // sigma of ln C
    s.push_back(e);
    weighted = weighted && std::isfinite(e) && e > 0;
  }
  const int n = static_cast<int>(x.size());
  fit.points = n;
  if (n < 3) {
    fit.note = "fewer than 3 positive peaks";
    return fit;
  }
  // Normal equations in r - r_c, r_c the weighted mean of r: centring makes
  // them diagonal, so the 2x2 solve is as well conditioned as a QR would be
  // (and fixed-size Eigen types need no heap).
  double sw = 0, swr = 0;
  for (int k = 0; k < n; ++k) {
    const double wk = weighted ? 1.0 / (s[k] * s[k]) : 1.0;
    sw += wk;
    swr += wk * x[k];
  }
  const double rc = swr / sw;
  Eigen::Matrix2d m = Eigen::Matrix2d::Zero();
  Eigen::Vector2d v = Eigen::Vector2d::Zero();
  for (int k = 0; k < n; ++k) {
    const double wk = weighted ? 1.0 / (s[k] * s[k]) : 1.0;
    const Eigen::Vector2d row(1.0, x[k] - rc);
    m += wk * row * row.transpose();
    v += wk * y[k] * row;
  }
  if (!(m(1, 1) > 1e-300)) {
    fit.note = "peaks at a single distance";
    return fit;
  }
  const Eigen::Matrix2d minv = m.inverse();
  const Eigen::Vector2d beta_c = minv * v;
  double chi2 = 0;
  for (int k = 0; k < n; ++k) {
    const double wk = weighted ? 1.0 / (s[k] * s[k]) : 1.0;
    const double d = y[k] - beta_c(0) - beta_c(1) * (x[k] - rc);
    chi2 += wk * d * d;
  }
  fit.chi2_red = chi2 / (n - 2);
  // Unweighted: the residual variance is the only error scale there is.
  // Weighted: trust the errors unless the scatter says they are too small.
  const Eigen::Matrix2d cov_c = minv * (weighted ? std::max(1.0, fit.chi2_red) : fit.chi2_red);
  // Back to ln C = beta0 + beta1 r: beta0 = beta_c0 - beta1 rc.
  const Eigen::Vector2d beta(beta_c(0) - beta_c(1) * rc, beta_c(1));
  Eigen::Matrix2d jac;
  jac << 1, -rc, 0, 1;
  const Eigen::Matrix2d cov = jac * cov_c * jac.transpose();
  if (!(beta(1) < 0)) {
    fit.note = "peak heights do not decay";
    return fit;
  }
  fit.ok = true;
  fit.xi = -1.0 / beta(1);
  fit.xi_err = std::sqrt(cov(1, 1)) / (beta(1) * beta(1));
  fit.amplitude = std::exp(beta(0));
  fit.amplitude_err = fit.amplitude * std::sqrt(cov(0, 0));
  if (!weighted) fit.note = "unweighted";
  return fit;
}

std::vector<std::size_t> envelope_peaks(const std::vector<double>& r, const std::vector<double>& c,
                                        const std::vector<double>& err, double r_min, int neighborhood) {
  const std::size_t n = c.size();
  // Candidates: significant positive local maxima (the first of equal values).
  std::vector<std::size_t> cand;
  for (std::size_t k = 0; k < n; ++k) {
    if (r[k] < r_min - 1e-12 || !(c[k] > 0)) continue;
    if (k < err.size() && std::isfinite(err[k]) && c[k] < 2 * err[k]) continue;
    bool peak = true;
    for (int d = 1; d <= neighborhood && peak; ++d) {
      if (k >= static_cast<std::size_t>(d) && !(c[k] > c[k - d])) peak = false;
      if (k + d < n && !(c[k] >= c[k + d])) peak = false;
    }
    if (peak) cand.push_back(k);
  }
  if (cand.empty()) return {};
  // From the highest candidate outwards keep the upper envelope: a peak
  // counts when it stands above every later candidate, so a small bump
  // between two shells never hides the next shell.
  const std::size_t top =
      std::max_element(cand.begin(), cand.end(), [&](std::size_t p, std::size_t q) { return c[p] < c[q]; }) -
      cand.begin();
  std::vector<std::size_t> out;
  double later_max = -std::numeric_limits<double>::infinity();
  for (std::size_t q = cand.size(); q-- > top;) {
    if (c[cand[q]] > later_max) out.push_back(cand[q]);
    later_max = std::max(later_max, c[cand[q]]);
  }
  std::reverse(out.begin(), out.end());
  return out;
}

Oscillation oscillation_test(const std::vector<double>& r, const std::vector<double>& c, const std::vector<double>& err,
                             double r_min, double z) {
  Oscillation out;
  const std::size_t n = c.size();
  auto sig = [&](std::size_t k) { return k < err.size() && std::isfinite(err[k]) ? err[k] : 0.0; };
  std::size_t k0 = 0;
  while (k0 < n && !(r[k0] >= r_min - 1e-12 && std::isfinite(c[k0]))) ++k0;
  // Beyond the last significant point the curve is noise, whose wiggles
  // must not count as shells.
  std::size_t end = k0;
  for (std::size_t k = k0; k < n; ++k)
    if (std::abs(c[k]) >= z * sig(k)) end = k + 1;
  if (end <= k0 + 1) return out;
  // Zigzag: dir 0 = not yet known, +1 = after a minimum, -1 = after a maximum.
  std::vector<std::size_t> turn;
  std::vector<int> is_max;
  int dir = 0;
  std::size_t hi = k0, lo = k0;
  auto swing = [&](std::size_t a, std::size_t b) { return z * std::hypot(sig(a), sig(b)); };
  for (std::size_t k = k0 + 1; k < end; ++k) {
    if (!std::isfinite(c[k])) continue;
    if (dir >= 0 && c[k] > c[hi]) hi = k;
    if (dir <= 0 && c[k] < c[lo]) lo = k;
    if (dir >= 0 && c[k] < c[hi] - swing(hi, k)) {
      turn.push_back(hi);
      is_max.push_back(1);
      dir = -1;
      lo = k;
    } else if (dir <= 0 && c[k] > c[lo] + swing(lo, k)) {
      turn.push_back(lo);
      is_max.push_back(0);
      dir = 1;
      hi = k;
    }
  }
  // The pending extremum already differs significantly from the last turn.
  if (dir != 0) {
    turn.push_back(dir > 0 ? hi : lo);
    is_max.push_back(dir > 0);
  }
  // A minimum after a significant maximum shows an oscillation when the cut
  // rises again to a significant maximum, or when it lies significantly
  // below zero, where no decay to zero from above can go.
  auto high = [&](std::size_t t) { return is_max[t] && c[turn[t]] > z * sig(turn[t]); };
  for (std::size_t t = 0; t < turn.size(); ++t) {
    const bool below = c[turn[t]] < -z * sig(turn[t]);
    if (t > 0 && !is_max[t] && high(t - 1) && ((t + 1 < turn.size() && high(t + 1)) || below)) ++out.minima;
    if (high(t)) out.r_last_maximum = r[turn[t]];
  }
  out.rises_first = !turn.empty() && !is_max[0];
  return out;
}

ExpFit fit_exponential_direct(const std::vector<double>& r, const std::vector<double>& c,
                              const std::vector<double>& err) {
  const std::size_t n = r.size();
  ExpFit start = fit_exponential(r, c, err);
  if (n < 3 || !start.ok) {
    ExpFit fit;
    fit.points = static_cast<int>(n);
    // With 3 or more points at distinct r the log-linear fit fails only
    // when it does not decay.
    fit.note = n < 3 ? "fewer than 3 points in the fit range" : "the cut does not decay over the fit range";
    return fit;
  }
  bool weighted = err.size() == n;
  for (std::size_t k = 0; k < n && weighted; ++k) weighted = std::isfinite(err[k]) && err[k] > 0;
  std::vector<double> w(n);
  for (std::size_t k = 0; k < n; ++k) w[k] = weighted ? 1.0 / (err[k] * err[k]) : 1.0;
  // C = a exp(-kappa (r - r0)): amplitude at the first point, so that a and
  // kappa are nearly uncorrelated. Levenberg-Marquardt from the log-linear fit.
  const double r0 = r[0];
  Eigen::Vector2d p(start.amplitude * std::exp(-r0 / start.xi), 1.0 / start.xi);
  auto normal = [&](const Eigen::Vector2d& q, Eigen::Matrix2d& m, Eigen::Vector2d& g) {
    m.setZero();
    g.setZero();
    double chi2 = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double e = std::exp(-q(1) * (r[k] - r0));
      const Eigen::Vector2d jrow(e, -q(0) * (r[k] - r0) * e);
      const double d = c[k] - q(0) * e;
      m += w[k] * jrow * jrow.transpose();
      g += w[k] * d * jrow;
      chi2 += w[k] * d * d;
    }
    return chi2;
  };
  Eigen::Matrix2d m;
  Eigen::Vector2d g;
  double chi2 = normal(p, m, g), lambda = 1e-3;
  for (int it = 0; it < 200 && lambda < 1e12; ++it) {
    Eigen::Matrix2d md = m;
    md.diagonal() *= 1 + lambda;
    const Eigen::Vector2d step = md.ldlt().solve(g);
    Eigen::Matrix2d m2;
    Eigen::Vector2d g2;
    const double chi2_new = normal(p + step, m2, g2);
    if (!(chi2_new <= chi2)) {
      lambda *= 10;
      continue;
    }
    const bool done = chi2 - chi2_new <= 1e-14 * chi2 + 1e-300;
    p += step;
    chi2 = chi2_new;
    m = m2;
    g = g2;
    lambda = std::max(lambda / 10, 1e-12);
    if (done) break;
  }
  ExpFit fit;
  fit.points = static_cast<int>(n);
  fit.chi2_red = chi2 / static_cast<double>(n - 2);
  if (!(p(1) > 0)) {
    fit.note = "the fitted curve does not decay";
    return fit;
  }
  const Eigen::Matrix2d cov = m.inverse() * (weighted ? std::max(1.0, fit.chi2_red) : fit.chi2_red);
  const double grow = std::exp(p(1) * r0);
  fit.ok = true;
  fit.xi = 1.0 / p(1);
  fit.xi_err = std::sqrt(cov(1, 1)) * fit.xi * fit.xi;
  fit.amplitude = p(0) * grow;
  // A = a exp(kappa r0): dA/da = exp(kappa r0), dA/dkappa = A r0.
  const Eigen::Vector2d da(grow, fit.amplitude * r0);
  fit.amplitude_err = std::sqrt(std::max(0.0, da.dot(cov * da)));
  if (!weighted) fit.note = "unweighted";
  return fit;
}

CorrelationLength fit_correlation_length(const std::vector<double>& r, const std::vector<double>& c,
                                         const std::vector<double>& err, double r_min, int neighborhood,
                                         double spacing) {
  CorrelationLength out;
  const Oscillation osc = oscillation_test(r, c, err, r_min);
  out.minima = osc.minima;
  // A cut that rises from r_min to its maximum has a core and a shell: its
  // maximum starts no monotone decay.
  const bool monotone = osc.minima == 0 && !osc.rises_first;
  out.method = monotone ? "direct" : "peaks";
  std::vector<double> fr, fc, fe;
  auto take = [&](std::size_t k) {
    out.points.push_back(k);
    fr.push_back(r[k]);
    fc.push_back(c[k]);
    fe.push_back(k < err.size() ? err[k] : kNaN);
  };
  if (out.minima == 1) {
    out.fit.note = "one significant oscillation only: too few shells for a peak envelope and no monotone decay";
  } else if (out.minima == 0 && !monotone) {
    out.fit.note = "a single significant shell beyond a rise from r_min: no peak envelope and no monotone decay";
  } else if (out.minima > 1) {
    // Peaks beyond the last significant maximum are not resolved shells:
    // only their noise would pass the cut of envelope_peaks, biased upwards.
    for (std::size_t k : envelope_peaks(r, c, err, r_min, neighborhood))
      if (r[k] <= osc.r_last_maximum + 1e-9) take(k);
    out.fit = fit_exponential(fr, fc, fe);
  } else {
    std::size_t top = c.size();
    for (std::size_t k = 0; k < c.size(); ++k)
      if (r[k] >= r_min - 1e-12 && std::isfinite(c[k]) && (top == c.size() || c[k] > c[top])) top = k;
    // Samples without pairs (nan) neither end the range nor enter the fit.
    auto below_noise = [&](std::size_t k) {
      const double e = k < err.size() && std::isfinite(err[k]) ? err[k] : 0.0;
      return c[k] <= 2 * e;
    };
    for (std::size_t k = top; k < c.size() && !below_noise(k); ++k)
      if (std::isfinite(c[k]) && (fr.empty() || r[k] >= fr.back() + spacing - 1e-9)) take(k);
    out.fit = fit_exponential_direct(fr, fc, fe);
  }
  out.r_first = fr.empty() ? kNaN : fr.front();
  out.r_last = fr.empty() ? kNaN : fr.back();
  ExpFit& f = out.fit;
  char buf[160];
  if (f.ok && !(f.xi_err <= 0.5 * f.xi)) {
    std::snprintf(buf, sizeof buf, "xi not resolved: %.3g +- %.3g (relative error above 1/2)", f.xi, f.xi_err);
    f.ok = false;
    f.note = buf;
  } else if (f.ok && f.xi > out.r_last - out.r_first) {
    std::snprintf(buf, sizeof buf, "xi = %.3g longer than the fit range %.3g..%.3g", f.xi, out.r_first, out.r_last);
    f.ok = false;
    f.note = buf;
  }
  // Notes are CSV fields: no commas.
  if (!f.ok) f.note = "no length can be fitted: " + f.note;
  return out;
}

}  // namespace spheroshear
