// Tables, files and fits of the analysis: tidy CSV output, summary.json,
// strain-window averages of the timeseries, and the exponential fits to the
// peak envelopes of correlation cuts (the seed's correlation lengths).
//
// The fit is log-linear, ln C = ln A - r / xi: two parameters, solved from
// centred normal equations with fixed-size Eigen matrices.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "host/analysis.hpp"
#include "host/errors.hpp"
#include "host/stats.hpp"

namespace spheroshear {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void write_file(const std::filesystem::path& path, const std::string& text) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw IoError("cannot write " + path.string());
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw IoError("cannot write " + path.string() + ": " + ec.message());
}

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
    write_file(p, table.to_csv());
    files.push_back(p.string());
    summary["files"][name] = name + ".csv";
  }
  const std::filesystem::path p = dir / "summary.json";
  write_file(p, summary.dump(2) + "\n");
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

}  // namespace spheroshear
